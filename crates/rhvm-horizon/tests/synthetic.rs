//! Detector and tracker on synthetic scenes with a known line.

mod common;

use common::scene;
use rhvm_core::{GrayImage, Horizon, RgbImage};
use rhvm_horizon::eval::horizon_error;
use rhvm_horizon::{
    DetectionStatus, DetectorConfig, FailReason, HorizonDetector, HorizonError, HorizonPrior, HorizonTracker,
    HoughConfig, HoughDetector, TrackStatus, TrackerConfig,
};

#[test]
fn detects_lines_at_many_tilts_to_subpixel_accuracy() {
    let mut det = HorizonDetector::new(DetectorConfig::default()).unwrap();
    for (k, (yl, yr)) in [(360.0, 360.0), (300.3, 420.7), (450.5, 380.2), (200.0, 260.0), (500.0, 300.0), (100.2, 99.1)]
        .into_iter()
        .enumerate()
    {
        let truth = Horizon::new(yl, yr, 1280).unwrap();
        let img = scene(1280, 720, Some(&truth), k as u32, 20);
        let d = det.detect(&img).unwrap();
        assert_eq!(d.status, DetectionStatus::Detected, "{truth:?}: {d:?}");
        let e = horizon_error(&d.horizon.unwrap(), &truth);
        assert!(e.position < 0.5, "{truth:?}: position error {}", e.position);
        assert!(e.angle < 0.05f64.to_radians(), "{truth:?}: angle error {}°", e.angle.to_degrees());
        assert!(d.confidence > 0.006);
    }
}

#[test]
fn subpixel_refinement_helps() {
    let truth = Horizon::new(333.3, 377.8, 1280).unwrap();
    let img = scene(1280, 720, Some(&truth), 3, 20);
    let mut on = HorizonDetector::new(DetectorConfig::default()).unwrap();
    let mut off = HorizonDetector::new(DetectorConfig { subpixel: false, ..DetectorConfig::default() }).unwrap();
    let e_on = horizon_error(&on.detect(&img).unwrap().horizon.unwrap(), &truth);
    let e_off = horizon_error(&off.detect(&img).unwrap().horizon.unwrap(), &truth);
    assert!(e_on.position < e_off.position, "{e_on:?} vs {e_off:?}");
}

#[test]
fn grey_frames_work_like_rgb() {
    let truth = Horizon::new(150.4, 170.9, 640).unwrap();
    let rgb = scene(640, 480, Some(&truth), 5, 15);
    let grey = GrayImage::from_fn(640, 480, |x, y| image::Luma([rgb.get_pixel(x, y).0[1]]));
    let mut det = HorizonDetector::new(DetectorConfig::default()).unwrap();
    let d = det.detect(&grey).unwrap();
    let e = horizon_error(&d.horizon.unwrap(), &truth);
    assert!(e.position < 0.5 && e.angle < 0.1f64.to_radians(), "{e:?}");
}

#[test]
fn horizonless_frames_are_never_detected() {
    let mut det = HorizonDetector::new(DetectorConfig::default()).unwrap();
    let uniform = RgbImage::from_pixel(320, 240, image::Rgb([120, 120, 120]));
    assert_eq!(det.detect(&uniform).unwrap().status, DetectionStatus::Failed(FailReason::NoEdges));
    let all_sea = scene(1280, 720, Some(&Horizon::new(-50.0, -50.0, 1280).unwrap()), 1, 40);
    let d = det.detect(&all_sea).unwrap();
    assert!(!d.is_detected(), "all sea: {d:?}");
    let all_sky = scene(1280, 720, None, 1, 40);
    let d = det.detect(&all_sky).unwrap();
    assert!(!d.is_detected(), "all sky: {d:?}");
    let hough = HoughDetector::new(HoughConfig::default()).unwrap();
    assert!(!hough.detect(&uniform).unwrap().is_detected());
}

#[test]
fn any_size_never_panics() {
    let mut det = HorizonDetector::new(DetectorConfig::default()).unwrap();
    let mut tr = HorizonTracker::new(TrackerConfig::default()).unwrap();
    let hough = HoughDetector::new(HoughConfig::default()).unwrap();
    for (w, h) in [(0, 0), (1, 1), (0, 10), (15, 15), (16, 16), (17, 33), (40, 2000), (2000, 18), (33, 17), (101, 57)] {
        let truth = Horizon::new(f64::from(h) * 0.4, f64::from(h) * 0.5, w.max(2)).unwrap();
        let img = scene(w, h, Some(&truth), 2, 20);
        let grey = GrayImage::from_pixel(w, h, image::Luma([7]));
        for r in [det.detect(&img), det.detect(&grey)] {
            match r {
                Ok(_) | Err(HorizonError::ImageTooSmall { .. }) => {}
                Err(e) => panic!("{w}×{h}: {e}"),
            }
        }
        let _ = tr.process(&img, 0.1);
        let _ = tr.process(&grey, 0.2);
        let _ = hough.detect(&img);
    }
    assert!(matches!(tr.process(&scene(64, 64, None, 0, 5), f64::NAN), Err(HorizonError::BadTime(_))));
}

#[allow(clippy::unwrap_used)]
fn moving(t: f64) -> Horizon {
    let c = 360.0 + 60.0 * (0.7 * t).sin();
    let tilt = 0.06 * (0.5 * t).sin();
    let half = 639.5 * tilt.tan();
    Horizon::new(c - half, c + half, 1280).unwrap()
}

#[test]
fn tracker_settles_into_the_band_and_handles_dropped_frames() {
    let mut tr = HorizonTracker::new(TrackerConfig::default()).unwrap();
    let mut tracked = 0;
    let mut worst: f64 = 0.0;
    // 25 fps with frames 7–9 and 20 dropped.
    let times: Vec<f64> = (0..30).filter(|k| !(7..=9).contains(k) && *k != 20).map(|k| f64::from(k) * 0.04).collect();
    for (i, &t) in times.iter().enumerate() {
        let truth = moving(t);
        let out = tr.process(&scene(1280, 720, Some(&truth), i as u32, 20), t).unwrap();
        if out.status == TrackStatus::Tracked {
            tracked += 1;
            assert!(out.in_roi);
        }
        let e = horizon_error(&out.horizon().unwrap(), &truth);
        worst = worst.max(e.position);
        if i >= 3 {
            // The prediction across the gaps lands near the truth.
            let p = horizon_error(&out.predicted.unwrap(), &truth);
            assert!(p.position < 6.0, "t {t}: prediction off by {}", p.position);
        }
    }
    assert!(tracked >= times.len() - 5, "only {tracked} tracked");
    assert!(worst < 1.0, "worst {worst}");
}

#[test]
fn brief_false_detection_is_damped_and_occlusion_is_coasted() {
    let mut tr = HorizonTracker::new(TrackerConfig::default()).unwrap();
    let level = Horizon::new(360.0, 360.0, 1280).unwrap();
    for k in 0..6 {
        let o = tr.process(&scene(1280, 720, Some(&level), k, 20), f64::from(k) * 0.04).unwrap();
        eprintln!("{:?} {:?} {:?}", o.status, o.predicted, o.corrected);
    }
    // One frame with a strong false line 150 px lower (and the real one hidden).
    let fake = Horizon::new(510.0, 520.0, 1280).unwrap();
    let out = tr.process(&scene(1280, 720, Some(&fake), 9, 20), 0.24).unwrap();
    eprintln!("{out:?}");
    assert_eq!(out.status, TrackStatus::Predicted);
    assert!(horizon_error(&out.corrected.unwrap(), &level).position < 1.0, "{out:?}");
    // Occlusion: a frame with no horizon at all is coasted on the prediction.
    let out = tr.process(&RgbImage::from_pixel(1280, 720, image::Rgb([90, 90, 90])), 0.28).unwrap();
    assert_eq!(out.status, TrackStatus::Predicted);
    assert!(horizon_error(&out.corrected.unwrap(), &level).position < 1.0);
    // The real horizon comes back: tracked again at once.
    let out = tr.process(&scene(1280, 720, Some(&level), 11, 20), 0.32).unwrap();
    assert!(matches!(out.status, TrackStatus::Detected | TrackStatus::Tracked), "{out:?}");
    // A lasting jump (the camera re-pointed) is re-acquired after a few frames.
    let moved = Horizon::new(200.0, 215.0, 1280).unwrap();
    let mut reacquired = None;
    for k in 0..10 {
        let out = tr.process(&scene(1280, 720, Some(&moved), 20 + k, 20), 0.36 + f64::from(k) * 0.04).unwrap();
        if out.status != TrackStatus::Predicted {
            reacquired = Some(k);
            assert!(horizon_error(&out.corrected.unwrap(), &moved).position < 1.0);
            break;
        }
    }
    assert!(reacquired.is_some_and(|k| k < 5), "{reacquired:?}");
    // Long loss: Lost, then a fresh start.
    let blank = RgbImage::from_pixel(1280, 720, image::Rgb([90, 90, 90]));
    let out = tr.process(&blank, 5.0).unwrap();
    assert_eq!(out.status, TrackStatus::Lost);
    assert!(out.corrected.is_none());
}

#[test]
fn a_wrong_first_acquisition_is_replaced_at_once() {
    // The first frame shows a strong false line only (the rough preset's
    // cloud band); from the second frame on, the real horizon. A track that
    // rests on one measurement must not gate the real line out.
    let mut tr = HorizonTracker::new(TrackerConfig::default()).unwrap();
    let fake = Horizon::new(560.0, 580.0, 1280).unwrap();
    let out = tr.process(&scene(1280, 720, Some(&fake), 1, 20), 0.0).unwrap();
    assert_eq!(out.status, TrackStatus::Detected, "{out:?}");
    let real = Horizon::new(300.0, 320.0, 1280).unwrap();
    for k in 0..4u32 {
        let out = tr.process(&scene(1280, 720, Some(&real), 2 + k, 20), f64::from(k + 1) * 0.04).unwrap();
        assert!(matches!(out.status, TrackStatus::Detected | TrackStatus::Tracked), "frame {k}: {out:?}");
        assert!(horizon_error(&out.corrected.unwrap(), &real).position < 1.0, "frame {k}: {out:?}");
    }
}

#[test]
fn external_prior_replaces_the_prediction() {
    let mut tr = HorizonTracker::new(TrackerConfig::default()).unwrap();
    let truth = Horizon::new(400.0, 420.0, 1280).unwrap();
    let prior = HorizonPrior { horizon: Horizon::new(404.0, 418.0, 1280).unwrap(), sigma: 5.0 };
    let out = tr.process_with_prior(&scene(1280, 720, Some(&truth), 4, 20), 0.0, Some(&prior)).unwrap();
    assert!(out.in_roi, "a prior gives a band at once");
    let p = out.predicted.unwrap();
    assert!((p.y_left - 404.0).abs() < 1e-9 && (p.y_right - 418.0).abs() < 1e-9);
    assert!(horizon_error(&out.corrected.unwrap(), &truth).position < 1.0);
    let bad = HorizonPrior { sigma: -1.0, ..prior };
    assert!(tr.process_with_prior(&scene(64, 64, None, 0, 5), 0.1, Some(&bad)).is_err());
}
