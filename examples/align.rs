//! Camera–IMU alignment in space and time (thesis §3.3.2–3.3.3 and the
//! online variant of §3.4): the delay of the IMU behind the camera and the
//! rotation `q_CB`, from an IMU log and either the pattern poses of a
//! calibrated camera or the horizons of a camera of known intrinsics.
//!
//! ```text
//! cargo run --release --example align -- --imu imu.csv --camera-poses poses.csv
//! cargo run --release --example align -- --imu imu.csv --horizons horizons.csv --intrinsics K.json [--height-m 20]
//! cargo run --release --example align                       # a simulated rig (prints the truth on stderr)
//! cargo run --release --example align -- --write-sim DIR    # …and writes its logs, to try the commands above
//! ```
//!
//! It prints `{"q_cb": [w, x, y, z], "angle_deg": .., "axis": [..],
//! "delay_ms": .., "residual_deg": ..}`: `delay_ms` is the time by which
//! the IMU's stamps lag the camera's for the same motion, `residual_deg`
//! the RMS angle between the aligned verticals.
//!
//! Logs: `imu.csv` is `t,gx,gy,gz,ax,ay,az[,mx,my,mz]` (the simulator's and
//! `rhvm-sensors`' format); `poses.csv` is `t,qw,qx,qy,qz[,tx,ty,tz]`, the
//! pattern's rotation `R_CP` in the camera frame, for a pattern hanging with
//! its y axis pointing down (`--pattern-down` otherwise); `horizons.csv` is
//! `t,y_left,y_right` (pixels at x = 0 and x = width − 1); `K.json` is the
//! output of the `calibrate` example (`image_size`, `fx`, `fy`, `cx`, `cy`).

use clap::Parser;
use rhvm::calib::horn::{angle_axis_deg, vertical_from_accel};
use rhvm::calib::online::{OnlineParams, PinholeParams, spatio_temporal_from_verticals, spatio_temporal_online};
use rhvm::calib::temporal::logs::{read_horizon_csv, read_imu_csv, read_pose_csv};
use rhvm::calib::temporal::{OrientationStream, TemporalParams, estimate_delays, orientations_from_gyro};
use rhvm::core::nalgebra::{UnitQuaternion, Vector3};
use rhvm::core::{CameraIntrinsics, Horizon};
use rhvm::sim::geometry::{EarthModel, horizon_geometry};
use rhvm::sim::imu::{ImuConfig, ImuSimulator, write_imu_csv};
use rhvm::sim::motion::{Channel, MotionConfig, MountConfig, Sinusoid, camera_state};
use rhvm::sim::noise::SplitMix64;
use std::io::Write;
use std::path::{Path, PathBuf};

type BoxError = Box<dyn std::error::Error>;

#[derive(Parser, Debug)]
#[command(about = "Camera–IMU spatial and temporal alignment")]
struct Args {
    /// IMU CSV log.
    #[arg(long)]
    imu: Option<PathBuf>,
    /// Camera pattern poses (`t,qw,qx,qy,qz[,tx,ty,tz]`, R_CP).
    #[arg(long, conflicts_with = "horizons")]
    camera_poses: Option<PathBuf>,
    /// Horizons (`t,y_left,y_right`).
    #[arg(long, requires = "intrinsics")]
    horizons: Option<PathBuf>,
    /// Intrinsics JSON (the `calibrate` output) for `--horizons`.
    #[arg(long)]
    intrinsics: Option<PathBuf>,
    /// Camera height above the sea, metres, for the horizon's dip (0: the
    /// horizon is taken as the vanishing line).
    #[arg(long, default_value_t = 0.0)]
    height_m: f64,
    /// The pattern's down direction in pattern coordinates.
    #[arg(long, value_delimiter = ',', num_args = 3, default_values_t = [0.0, 1.0, 0.0])]
    pattern_down: Vec<f64>,
    /// Largest delay searched, seconds.
    #[arg(long, default_value_t = 1.0)]
    max_lag_s: f64,
    /// With no logs: write the simulated logs into this directory.
    #[arg(long)]
    write_sim: Option<PathBuf>,
}

fn open(p: &Path) -> Result<std::io::BufReader<std::fs::File>, BoxError> {
    Ok(std::io::BufReader::new(std::fs::File::open(p).map_err(|e| format!("{}: {e}", p.display()))?))
}

fn intrinsics_from_json(p: &Path) -> Result<CameraIntrinsics, BoxError> {
    let v: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(p)?)?;
    let num = |k: &str| v[k].as_f64().ok_or_else(|| format!("{}: no number `{k}`", p.display()));
    let size = v["image_size"].as_array().ok_or_else(|| format!("{}: no `image_size`", p.display()))?;
    let dim = |i: usize| size.get(i).and_then(serde_json::Value::as_u64).and_then(|x| u32::try_from(x).ok());
    let (Some(w), Some(h)) = (dim(0), dim(1)) else { return Err(format!("{}: bad `image_size`", p.display()).into()) };
    Ok(CameraIntrinsics::new(num("fx")?, num("fy")?, num("cx")?, num("cy")?, w, h)?)
}

struct Imu {
    times: Vec<f64>,
    verticals: Vec<Vector3<f64>>,
    gyro: Vec<[f64; 3]>,
}

fn read_imu(p: &Path) -> Result<Imu, BoxError> {
    let log = read_imu_csv(open(p)?)?;
    let verticals = log
        .accel
        .iter()
        .zip(&log.lines)
        .map(|(a, l)| vertical_from_accel(*a).map_err(|e| format!("imu line {l}: {e}")))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Imu { times: log.times, verticals, gyro: log.gyro })
}

fn report(r: &rhvm::calib::online::SpatioTemporal) -> serde_json::Value {
    let (angle, axis) = angle_axis_deg(&r.q_cb);
    serde_json::json!({
        "q_cb": [r.q_cb.w, r.q_cb.i, r.q_cb.j, r.q_cb.k],
        "angle_deg": angle,
        "axis": [axis.x, axis.y, axis.z],
        "delay_ms": r.delay_s * 1e3,
        "residual_deg": r.residual_rad.to_degrees(),
    })
}

fn params(args: &Args, dip: f64) -> OnlineParams {
    OnlineParams {
        dip_rad: dip,
        temporal: TemporalParams { max_lag_s: args.max_lag_s, ..TemporalParams::default() },
        ..OnlineParams::default()
    }
}

fn from_poses(args: &Args, imu: &Imu, poses: &Path) -> Result<rhvm::calib::online::SpatioTemporal, BoxError> {
    let log = read_pose_csv(open(poses)?)?;
    let down = Vector3::new(args.pattern_down[0], args.pattern_down[1], args.pattern_down[2]);
    if down.norm().is_nan() || down.norm() <= 0.0 {
        return Err("--pattern-down must be a non-zero vector".into());
    }
    let down = down.normalize();
    // Time: full rotations (pattern poses vs the integrated gyro), after
    // repairing the IMU stamps for the integration.
    let rep = rhvm::sensors::repair_timestamps(&imu.times, None, &rhvm::sensors::RepairParams::default())?;
    let gyro: Vec<[f64; 3]> = rep.kept.iter().map(|&i| imu.gyro[i]).collect();
    let q_imu = orientations_from_gyro(&rep.times, &gyro)?;
    let cam = OrientationStream {
        name: "camera".into(),
        times: log.times.clone(),
        orientations: log.r_cp.clone(),
        seq: None,
    };
    let imu_s = OrientationStream { name: "imu".into(), times: rep.times, orientations: q_imu, seq: None };
    let p = params(args, 0.0);
    let d = estimate_delays(&[cam, imu_s], &p.temporal)?.delay_between(0, 1);
    // Space: verticals, refined jointly with the delay.
    let cam_v: Vec<Vector3<f64>> = log.r_cp.iter().map(|q| q * down).collect();
    Ok(spatio_temporal_from_verticals(&log.times, &cam_v, &imu.times, &imu.verticals, Some(d), &p)?)
}

fn from_horizons(
    args: &Args,
    imu: &Imu,
    horizons: &Path,
    k: &CameraIntrinsics,
) -> Result<rhvm::calib::online::SpatioTemporal, BoxError> {
    let log = read_horizon_csv(open(horizons)?, k.width)?;
    let dip = if args.height_m > 0.0 { EarthModel::default().dip(args.height_m)? } else { 0.0 };
    Ok(spatio_temporal_online(
        &PinholeParams::from_intrinsics(k),
        &log.times,
        &log.horizons,
        &imu.times,
        &imu.verticals,
        &params(args, dip),
    )?)
}

fn sine(amp_deg: f64, hz: f64, phase: f64) -> Channel {
    Channel {
        sinusoids: vec![Sinusoid { amplitude: amp_deg.to_radians(), period_s: 1.0 / hz, phase_rad: phase }],
        ..Channel::default()
    }
}

/// A simulated rig: 30 s at sea (thesis motion plus a little yaw), camera
/// 20 m up at 25 fps with 1280×720, K = [2000, 2000, 640, 360], IMU at
/// 50 Hz with the default q_CB (122°) and retrieval delay (92.795 ms),
/// jitter, jams and lost packets; horizons with 2 px noise and pattern
/// poses with 0.05° noise.
fn simulate(args: &Args) -> Result<(), BoxError> {
    let dir = args.write_sim.clone().unwrap_or_else(|| std::env::temp_dir().join("rhvm_align_sim"));
    std::fs::create_dir_all(&dir)?;
    let k = CameraIntrinsics::new(2000.0, 2000.0, 640.0, 360.0, 1280, 720)?;
    let mount = MountConfig::default();
    let motion = MotionConfig {
        roll: sine(15.0, 0.2, 0.0),
        pitch: sine(5.0, 0.5, 0.0),
        yaw: sine(4.0, 0.13, 1.0),
        ..MotionConfig::default()
    };
    let earth = EarthModel::default();
    let cfg = ImuConfig::default();
    let truth_q = UnitQuaternion::from_rotation_matrix(&cfg.r_cb());
    let true_delay = cfg.retrieval.delay_s;
    let mut sim = ImuSimulator::new(cfg, mount, motion.clone())?;
    let samples = sim.samples(30.0)?;
    write_imu_csv(std::fs::File::create(dir.join("imu.csv"))?, &samples)?;
    let mut rng = SplitMix64::new(5);
    let mut hz = std::fs::File::create(dir.join("horizons.csv"))?;
    let mut po = std::fs::File::create(dir.join("poses.csv"))?;
    writeln!(hz, "t,y_left,y_right")?;
    writeln!(po, "t,qw,qx,qy,qz")?;
    // A pattern hanging in the level frame, y down, facing the camera.
    for i in 0..750 {
        let t = f64::from(i) / 25.0;
        let st = camera_state(&mount, &motion, t);
        if let Some(g) = horizon_geometry(&k, &st.attitude, &earth, st.height_m)? {
            let h = Horizon::new(g.line.y_left + 2.0 * rng.gauss(), g.line.y_right + 2.0 * rng.gauss(), 1280)?;
            writeln!(hz, "{t:.6},{:.4},{:.4}", h.y_left, h.y_right)?;
        }
        let noise = Vector3::new(rng.gauss(), rng.gauss(), rng.gauss()) * 0.05f64.to_radians();
        let q_cp = UnitQuaternion::from_scaled_axis(noise)
            * rhvm::core::attitude::quaternion_from_attitude(&st.attitude).inverse();
        writeln!(po, "{t:.6},{:.9},{:.9},{:.9},{:.9}", q_cp.w, q_cp.i, q_cp.j, q_cp.k)?;
    }
    std::fs::write(
        dir.join("K.json"),
        serde_json::to_string_pretty(
            &serde_json::json!({"image_size": [1280, 720], "fx": 2000.0, "fy": 2000.0, "cx": 640.0, "cy": 360.0}),
        )?,
    )?;
    let (angle, axis) = angle_axis_deg(&truth_q);
    eprintln!(
        "simulated logs in {}; truth: q_cb {:?}, {angle:.3}° about ({:.3}, {:.3}, {:.3}), IMU delay {:.3} ms (+{:.2} ms mean one-sided jitter)",
        dir.display(),
        [truth_q.w, truth_q.i, truth_q.j, truth_q.k],
        axis.x,
        axis.y,
        axis.z,
        true_delay * 1e3,
        ImuConfig::default().retrieval.jitter_s * (2.0 / std::f64::consts::PI).sqrt() * 1e3
    );
    let imu = read_imu(&dir.join("imu.csv"))?;
    let args_h = Args { height_m: mount.height_m, ..Args::parse_from(["align"]) };
    let rh = from_horizons(&args_h, &imu, &dir.join("horizons.csv"), &k)?;
    eprintln!("horizons: q_CB error {:.3}°", rh.q_cb.angle_to(&truth_q).to_degrees());
    let rp = from_poses(&args_h, &imu, &dir.join("poses.csv"))?;
    eprintln!(
        "pattern poses: q_CB error {:.3}°, delay {:.3} ms",
        rp.q_cb.angle_to(&truth_q).to_degrees(),
        rp.delay_s * 1e3
    );
    println!("{}", report(&rh));
    Ok(())
}

fn main() -> Result<(), BoxError> {
    let args = Args::parse();
    if args.pattern_down.len() != 3 {
        return Err("--pattern-down takes x,y,z".into());
    }
    let Some(imu_path) = &args.imu else {
        if args.camera_poses.is_some() || args.horizons.is_some() {
            return Err("--imu is required with --camera-poses or --horizons".into());
        }
        return simulate(&args);
    };
    let imu = read_imu(imu_path)?;
    let r = match (&args.camera_poses, &args.horizons, &args.intrinsics) {
        (Some(p), None, _) => from_poses(&args, &imu, p)?,
        (None, Some(h), Some(kp)) => from_horizons(&args, &imu, h, &intrinsics_from_json(kp)?)?,
        _ => return Err("give --camera-poses, or --horizons with --intrinsics".into()),
    };
    println!("{}", report(&r));
    Ok(())
}
