//! The online detector: ranges of the blows' bases against the simulator's
//! exact geometry, eq. 6.8 against the thesis's numbers, bad input.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use rhvm_arcs::ArcsError;
use rhvm_arcs::dataset::{SeaState, SimClipSpec, rotation_homography, sim_clip_config};
use rhvm_arcs::detector::{
    BlowDetector, DetectorParams, EventScorer, max_detection_range_m, max_detection_range_with_horizon_m,
    target_size_px,
};
use rhvm_core::GrayImage;
use rhvm_rades::{Camera, PerspectiveCamera, SeaGeometry};
use rhvm_sim::{EventKind, ThermalSimulator};

/// Calls every event a blow.
struct All;
impl EventScorer for All {
    fn score(&self, d: &[f32]) -> rhvm_arcs::Result<f64> {
        Ok(f64::from(d[0]))
    }
    fn threshold(&self) -> f64 {
        0.0
    }
}

#[test]
fn equation_6_8() {
    // x = D·X / (2 Z tan(FOV/2)): the thesis's camera, 15°, 800 px, 9 m blow
    let fov = 15f64.to_radians();
    let z = max_detection_range_m(fov, 800, 9.0, 10.0).unwrap();
    assert!((z - 800.0 * 9.0 / (20.0 * (7.5f64).to_radians().tan())).abs() < 1e-9);
    assert!((z - 2734.4).abs() < 0.5, "{z}");
    assert!((target_size_px(fov, 800, 9.0, z).unwrap() - 10.0).abs() < 1e-9);
    // halving the FOV doubles the range (nearly: tan)
    let z2 = max_detection_range_m(7.5f64.to_radians(), 800, 9.0, 10.0).unwrap();
    assert!(z2 > 1.99 * z && z2 < 2.01 * z);
    // at 0.5 m above the sea the horizon (~2.7 km with refraction) limits it
    let capped = max_detection_range_with_horizon_m(7.5f64.to_radians(), 800, 9.0, 10.0, 0.5).unwrap();
    let hd = SeaGeometry::new(0.5).unwrap().horizon_distance();
    assert_eq!(capped, hd);
    assert!(hd > 2400.0 && hd < 2900.0, "{hd}");
    for bad in [
        max_detection_range_m(0.0, 800, 9.0, 10.0),
        max_detection_range_m(f64::NAN, 800, 9.0, 10.0),
        max_detection_range_m(fov, 0, 9.0, 10.0),
        max_detection_range_m(fov, 800, -1.0, 10.0),
        max_detection_range_m(fov, 800, 9.0, 0.0),
        target_size_px(fov, 800, 9.0, 0.0),
        max_detection_range_with_horizon_m(fov, 800, 9.0, 10.0, -3.0),
    ] {
        assert!(matches!(bad, Err(ArcsError::InvalidParameter { .. })), "{bad:?}");
    }
}

#[test]
fn blow_bases_are_ranged_like_the_simulator_says() {
    // A calm clip at 320×240 with three near blows; the camera moves (the
    // truth attitude's rotation is the homography) and the truth horizon
    // poses the camera for rhvm-rades.
    let spec = SimClipSpec {
        seed: 7,
        sea: SeaState::CALM,
        frames: 120,
        blows: 3,
        width: 320,
        height: 240,
        range_min_m: 300.0,
        range_max_m: 700.0,
    };
    let cfg = sim_clip_config(&spec).unwrap();
    let k = cfg.camera.matrix();
    let cam =
        Camera::Perspective(PerspectiveCamera::new(cfg.camera, SeaGeometry::new(cfg.mount.height_m).unwrap()).unwrap());
    let blows: Vec<_> = cfg.events.iter().filter(|e| e.kind == EventKind::Blow).copied().collect();
    let mut sim = ThermalSimulator::new(cfg).unwrap();
    let mut det = BlowDetector::new(All, DetectorParams::default()).unwrap().with_camera(cam);
    let mut img = GrayImage::new(320, 240);
    let mut prev = None;
    let mut found = Vec::new();
    let mut truths = Vec::new();
    for i in 0..spec.frames {
        let truth = sim.render_into(&mut img, i).unwrap();
        let r = *truth.attitude.rotation_camera_from_global().matrix();
        let h = prev.map(|p| rotation_homography(&k, &p, &r));
        prev = Some(r);
        found.extend_from_slice(det.process(&img, truth.t, h.as_ref(), truth.horizon.as_ref()).unwrap());
        truths.push(truth);
    }
    found.extend_from_slice(det.finish().unwrap());
    let mut ranged = 0;
    for b in &blows {
        // the detection whose base is nearest the blow's base in its first frame
        let best = found
            .iter()
            .filter_map(|d| {
                let t = truths[d.start_frame].events.iter().find(|e| e.id == b.id)?;
                let base = t.base_px?;
                let dist = (d.base_px[0] - base[0]).hypot(d.base_px[1] - base[1]);
                (dist < 6.0).then_some((d, dist))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1));
        let Some((d, _)) = best else { continue };
        let r = d.range_m.expect("ranged");
        let bearing = d.bearing_rad.expect("bearing");
        // a pixel or two of base error at 10–25 m of range per pixel: within 15 %
        assert!((r - b.range_m).abs() < 0.15 * b.range_m, "blow {}: {r} m vs {} m", b.id, b.range_m);
        assert!((bearing - b.bearing_rad).abs() < 0.01, "blow {}: {bearing} vs {}", b.id, b.bearing_rad);
        assert!(d.end_frame >= d.start_frame + 15);
        assert!((d.start_time_s - truths[d.start_frame].t).abs() < 1e-12);
        ranged += 1;
    }
    assert!(ranged >= 2, "only {ranged} of {} blows ranged", blows.len());
}

#[test]
fn bad_threshold_and_time_are_errors() {
    let p = DetectorParams { threshold: Some(f64::NAN), ..DetectorParams::default() };
    assert!(BlowDetector::new(All, p).is_err());
    let mut det = BlowDetector::new(All, DetectorParams::default()).unwrap();
    assert!(matches!(det.process(&GrayImage::new(8, 8), f64::INFINITY, None, None), Err(ArcsError::Frame { .. })));
    assert!(det.process(&GrayImage::new(0, 0), 0.0, None, None).is_err());
}
