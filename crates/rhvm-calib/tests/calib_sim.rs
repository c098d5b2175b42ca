//! Calibration against the simulator's exact truth (issue #9, Done when:
//! Zhang, Stereo, Bad input for grids; red-target FOV).

// Test helpers outside #[test] functions unwrap too (clippy.toml allows it
// inside #[test] only).
#![allow(clippy::unwrap_used)]

use rhvm_calib::blob::Polarity;
use rhvm_calib::grid::{GridParams, Pattern, PatternKind, detect_grid};
use rhvm_calib::stereo::{RectifyOptions, calibrate_stereo, rectify_stereo};
use rhvm_calib::undistort::{undistortion_residual, undistortion_residual_in};
use rhvm_calib::zhang::{CalibrationOptions, PlanarView, calibrate_camera};
use rhvm_calib::{CalibError, GridFailure};
use rhvm_core::nalgebra::{Rotation3, Vector3};
use rhvm_core::{CameraIntrinsics, Distortion, GrayImage, RgbImage};
use rhvm_sim::calib::{CalibrationConfig, CalibrationScene, CircleGrid, Pose};

struct Gauss(u64);
impl Gauss {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        ((z >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    }
    fn next(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

fn pattern_of(grid: &CircleGrid) -> Pattern {
    let kind = match grid.kind {
        rhvm_sim::calib::GridKind::Symmetric => PatternKind::Symmetric,
        rhvm_sim::calib::GridKind::Asymmetric => PatternKind::Asymmetric,
    };
    Pattern::new(kind, grid.rows, grid.cols, grid.spacing_m).unwrap()
}

/// Projected truth centres of `grid` at `pose`, with Gaussian noise.
fn truth_view(cam: &CameraIntrinsics, grid: &CircleGrid, pose: &Pose, sigma: f64, g: &mut Gauss) -> Option<PlanarView> {
    let object = grid.points();
    let mut image = Vec::new();
    for p in &object {
        let q = cam.project(&pose.apply(Vector3::new(p[0], p[1], 0.0))).ok()?;
        if !(q.x > 0.0 && q.y > 0.0 && q.x < f64::from(cam.width) - 1.0 && q.y < f64::from(cam.height) - 1.0) {
            return None;
        }
        image.push([q.x + sigma * g.next(), q.y + sigma * g.next()]);
    }
    Some(PlanarView { object, image })
}

/// `n` well-spread board poses: tilted by 30–50° about an axis that turns
/// from view to view, ±15° about the optical axis, at the given distances, the
/// board's centre spread over the image; every circle inside the image
/// with a 5% margin (the simulator's `random_poses` tilts by at most 35°,
/// which leaves the principal point of a 40° lens poorly determined by a
/// 6 cm tall 4 × 11 board).
fn spread_poses(cam: &CameraIntrinsics, grid: &CircleGrid, n: usize, seed: u64, dist: [f64; 2]) -> Vec<Pose> {
    let mut g = Gauss(seed);
    let [x0, y0, x1, y1] = grid.board_extent();
    let centre = Vector3::new(0.5 * (x0 + x1), 0.5 * (y0 + y1), 0.0);
    let (w, h) = (f64::from(cam.width), f64::from(cam.height));
    let mut out = Vec::new();
    let mut k = 0;
    while out.len() < n && k < 100 * n {
        k += 1;
        let phi = std::f64::consts::TAU * (out.len() as f64 + 0.3 * g.uniform()) / n as f64;
        let tilt = (30.0 + 20.0 * g.uniform()).to_radians();
        let axis = Vector3::new(phi.cos(), phi.sin(), 0.0);
        let rot = Rotation3::from_axis_angle(&rhvm_core::nalgebra::Unit::new_normalize(axis), tilt)
            * Rotation3::from_euler_angles(0.0, 0.0, (30.0 * g.uniform() - 15.0).to_radians());
        let d = dist[0] + (dist[1] - dist[0]) * g.uniform();
        let u = (0.3 + 0.4 * g.uniform()) * w;
        let v = (0.3 + 0.4 * g.uniform()) * h;
        let ray = cam.ray_from_pixel(rhvm_core::nalgebra::Point2::new(u, v)).unwrap();
        let t = ray.normalize() * d - rot * centre;
        let pose = Pose { rotation: rot.scaled_axis().into(), translation_m: t.into() };
        let ok = grid.points().iter().all(|p| {
            cam.project(&pose.apply(Vector3::new(p[0], p[1], 0.0)))
                .is_ok_and(|q| q.x > 0.05 * w && q.x < 0.95 * w && q.y > 0.05 * h && q.y < 0.95 * h)
        });
        if ok {
            out.push(pose);
        }
    }
    out
}

#[test]
fn zhang_on_simulator_15_views_half_pixel_noise() {
    let cfg = CalibrationConfig::preset(7).unwrap();
    // The preset camera with moderate radial distortion only (k1 = −0.15,
    // k2 = 0.08), calibrated with p1 = p2 = k3 = 0 held, as one would for
    // such a lens. With the tangential terms free, σ(cx) is ~14 px for this
    // narrow (40°) lens and small board: see docs/calib.md.
    let base = CameraIntrinsics::from_fov(640, 512, 60f64.to_radians(), rhvm_core::FovKind::Horizontal).unwrap();
    let cam = CameraIntrinsics::with_distortion(
        base.fx,
        base.fy * 1.002,
        base.cx + 3.5,
        base.cy - 2.0,
        640,
        512,
        Distortion { k1: -0.15, k2: 0.08, ..Distortion::NONE },
    )
    .unwrap();
    let opts = CalibrationOptions { zero_tangent: true, fix_k3: true, ..CalibrationOptions::default() };
    // OpenCV's standard `acircles` board: patternSize (4, 11), i.e. 11 rows
    // of 4 circles (the preset's 4 rows of 11 is 6 cm tall and leaves the
    // principal point undetermined to ~5 px: see docs/calib.md).
    let grid = cfg.grid;
    let poses = spread_poses(&cam, &grid, 15, 11, [0.35, 0.7]);
    assert_eq!(poses.len(), 15);
    let sigma = 0.5;
    let mut g = Gauss(3);
    let views: Vec<PlanarView> = poses.iter().map(|p| truth_view(&cam, &grid, p, sigma, &mut g).unwrap()).collect();
    let cal = calibrate_camera(&views, cam.width, cam.height, &opts).unwrap();
    let c = cal.camera;
    eprintln!("iterations {} std {:?}", cal.iterations, cal.std);
    for (name, est, truth) in [("fx", c.fx, cam.fx), ("fy", c.fy, cam.fy), ("cx", c.cx, cam.cx), ("cy", c.cy, cam.cy)] {
        let rel = (est - truth).abs() / truth;
        eprintln!("{name}: {est:.3} truth {truth:.3} rel {:.4}%", 100.0 * rel);
        assert!(rel < 0.005, "{name} {est} vs {truth}");
    }
    // OpenCV's RMS of 2-D errors: σ·√2 expected.
    let expected = sigma * std::f64::consts::SQRT_2;
    eprintln!("rms {:.4} px (σ√2 = {expected:.4}); dist {:?}", cal.rms_px, c.dist.to_array());
    assert!((cal.rms_px - expected).abs() < 0.1 * expected, "rms {}", cal.rms_px);
    let (rms, max) = undistortion_residual(&c, &cam, 8).unwrap();
    eprintln!("undistorted residual over the whole image: rms {rms:.4} px, max {max:.4} px");
    assert!(rms < 0.3, "undistortion residual rms {rms}");
    // Over the part of the image the views covered, everywhere below 0.3 px.
    let pts = views.iter().flat_map(|v| v.image.iter());
    let roi = pts.fold([f64::INFINITY, f64::INFINITY, 0.0f64, 0.0f64], |r, p| {
        [r[0].min(p[0]), r[1].min(p[1]), r[2].max(p[0]), r[3].max(p[1])]
    });
    let (rms_in, max_in) = undistortion_residual_in(&c, &cam, 8, roi).unwrap();
    eprintln!("  inside the covered area {roi:?}: rms {rms_in:.4} px, max {max_in:.4} px");
    assert!(max_in < 0.3, "undistortion residual max {max_in}");
    // Uncertainties are consistent with the actual errors (within 4σ).
    assert!((c.fx - cam.fx).abs() < 4.0 * cal.std.fx + 1e-9, "fx err vs σ {}", cal.std.fx);
    assert!(cal.std.fx > 0.0 && cal.std.cx > 0.0);
}

#[test]
fn detection_on_rendered_views_both_polarities() {
    let cfg = CalibrationConfig::preset_sized(5, 640, 512).unwrap();
    let pattern = pattern_of(&cfg.grid);
    let scene = CalibrationScene::new(cfg.clone()).unwrap();
    let mut img = GrayImage::new(640, 512);
    let mut worst: f64 = 0.0;
    let mut sum = 0.0;
    let mut n = 0.0;
    for view in 0..3 {
        let truth = scene.render_view_into(&mut img, view).unwrap();
        let det = detect_grid(&img, &pattern, &GridParams::default()).unwrap();
        let mut inv = img.clone();
        inv.iter_mut().for_each(|v| *v = 255 - *v);
        let det2 = detect_grid(&inv, &pattern, &GridParams::with_polarity(Polarity::DarkOnLight)).unwrap();
        for ((p, q), t) in det.points.iter().zip(&det2.points).zip(&truth.centres) {
            let t = t.unwrap();
            let e = (p[0] - t[0]).hypot(p[1] - t[1]);
            worst = worst.max(e);
            sum += e;
            n += 1.0;
            assert!((p[0] - q[0]).hypot(p[1] - q[1]) < 0.05, "polarity mismatch");
        }
    }
    eprintln!("detection error vs projected centres: mean {:.3} px, max {worst:.3} px", sum / n);
    assert!(sum / n < 0.15 && worst < 0.5, "mean {} max {worst}", sum / n);
}

#[test]
fn missing_and_partial_patterns_are_typed_errors() {
    let cfg = CalibrationConfig::preset_sized(5, 640, 512).unwrap();
    let pattern = pattern_of(&cfg.grid);
    let scene = CalibrationScene::new(cfg).unwrap();
    let mut img = GrayImage::new(640, 512);
    let truth = scene.render_view_into(&mut img, 1).unwrap();
    // Blank out the right half of the board: a partial pattern.
    let xs: Vec<f64> = truth.centres.iter().map(|c| c.unwrap()[0]).collect();
    let mid = 0.5 * (xs.iter().copied().fold(f64::INFINITY, f64::min) + xs.iter().copied().fold(0.0, f64::max));
    let mut partial = img.clone();
    for (x, _, p) in partial.enumerate_pixels_mut() {
        if f64::from(x) > mid {
            p[0] = 25;
        }
    }
    let e = detect_grid(&partial, &pattern, &GridParams::default()).unwrap_err().with_view(4);
    assert!(matches!(e, CalibError::PatternNotFound { view: Some(4), reason: GridFailure::TooFewBlobs { .. } }), "{e}");
    assert!(e.to_string().starts_with("view 4: "), "{e}");
    eprintln!("partial pattern: {e}");
    let blank = GrayImage::from_pixel(640, 512, rhvm_core::image::Luma([90]));
    assert!(matches!(
        detect_grid(&blank, &pattern, &GridParams::default()),
        Err(CalibError::PatternNotFound { reason: GridFailure::TooFewBlobs { found: 0, .. }, .. })
    ));
    // The wrong pattern size: 44 circles present but not as 5 × 9.
    let wrong = Pattern::new(PatternKind::Asymmetric, 5, 9, 0.02).unwrap();
    assert!(matches!(detect_grid(&img, &wrong, &GridParams::default()), Err(CalibError::PatternNotFound { .. })));
}

#[test]
fn stereo_thermal_beside_hd_rows_agree() {
    let cfg = CalibrationConfig::preset(9).unwrap();
    let left = CameraIntrinsics { dist: Distortion { p1: 0.0, p2: 0.0, ..cfg.camera.dist }, ..cfg.camera };
    let opts = CalibrationOptions { zero_tangent: true, fix_k3: true, ..CalibrationOptions::default() };
    // A 4:3 thermal-like right camera beside the 16:9 HD left one.
    let right = CameraIntrinsics::with_distortion(
        700.0,
        701.0,
        322.0,
        236.0,
        640,
        480,
        Distortion { k1: -0.2, k2: 0.1, p1: 0.0, p2: 0.0, k3: 0.0 },
    )
    .unwrap();
    let r_rl = Rotation3::new(Vector3::new(0.01, -0.03, 0.005));
    let t_rl = Vector3::new(-0.12, 0.004, 0.002);
    let poses = spread_poses(&left, &cfg.grid, 60, 21, [0.45, 0.8]);
    let mut g = Gauss(8);
    let (mut lv, mut rv) = (Vec::new(), Vec::new());
    for p in &poses {
        let pr = Pose {
            rotation: (r_rl * p.rotation_matrix()).scaled_axis().into(),
            translation_m: (r_rl * Vector3::from(p.translation_m) + t_rl).into(),
        };
        if let (Some(a), Some(b)) =
            (truth_view(&left, &cfg.grid, p, 0.2, &mut g), truth_view(&right, &cfg.grid, &pr, 0.2, &mut g))
        {
            lv.push(a);
            rv.push(b);
        }
        if lv.len() == 15 {
            break;
        }
    }
    assert!(lv.len() >= 8, "only {} views in both cameras", lv.len());
    let st = calibrate_stereo(&lv, &rv, (1280, 720), (640, 480), &opts).unwrap();
    let angle = (st.rotation.transpose() * r_rl.matrix()).trace();
    let angle_err = ((angle - 1.0) / 2.0).clamp(-1.0, 1.0).acos().to_degrees();
    eprintln!("stereo rms {:.3} px, R error {angle_err:.4}°, T {:?}", st.rms_px, st.translation);
    assert!((st.translation - t_rl).norm() < 0.01 * t_rl.norm() + 1e-3);
    let rect =
        rectify_stereo(&st.left.camera, &st.right.camera, &st.rotation, &st.translation, &RectifyOptions::default())
            .unwrap();
    // Corresponding points (noise-free truth) across the common volume.
    let mut worst: f64 = 0.0;
    for k in 0..200 {
        let a = f64::from(k);
        let x = Vector3::new(0.3 * (a * 0.37).sin(), 0.15 * (a * 0.91).cos(), 0.8 + 0.4 * (a * 0.13).sin().abs());
        let (Ok(pl), Ok(pr)) = (left.project(&x), right.project(&(r_rl * x + t_rl))) else { continue };
        if !(pr.x > 0.0 && pr.x < 639.0 && pr.y > 0.0 && pr.y < 479.0 && pl.x > 0.0 && pl.x < 1279.0) {
            continue;
        }
        let ql = rect.rectify_point(&st.left.camera, true, [pl.x, pl.y]).unwrap();
        let qr = rect.rectify_point(&st.right.camera, false, [pr.x, pr.y]).unwrap();
        worst = worst.max((ql[1] - qr[1]).abs());
    }
    eprintln!("rectified row disagreement: max {worst:.4} px");
    assert!(worst < 0.5, "rows differ by {worst} px");
}

#[test]
fn red_targets_give_focal_length() {
    let cfg = CalibrationConfig::preset_sized(3, 640, 360).unwrap();
    let scene = CalibrationScene::new(cfg.clone()).unwrap();
    let mut img = RgbImage::new(640, 360);
    let truth = scene.render_red_targets_into(&mut img).unwrap();
    let est = rhvm_calib::fov::pinhole_from_red_targets(
        &img,
        truth.separation_m,
        truth.distance_m,
        &rhvm_calib::fov::RedTargetParams::default(),
    )
    .unwrap();
    let rel = (est.focal_px - cfg.camera.fx).abs() / cfg.camera.fx;
    eprintln!("red targets: f = {:.2} px (truth fx {:.2}), rel {:.3}%", est.focal_px, cfg.camera.fx, 100.0 * rel);
    assert!(rel < 0.01);
    assert!((est.fov[0] - 40f64.to_radians()).abs() < 0.5f64.to_radians());
}
