//! Event extraction and the descriptor: length rules (16/48 at 24 fps,
//! scaled with the frame rate), cubic resampling, the ring contrast against
//! a direct loop, camera-compensated motion, bad input.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use rhvm_arcs::ArcsError;
use rhvm_arcs::descriptor::{
    DESCRIPTOR_FRAMES, DESCRIPTOR_LEN, FEATURE_NAMES, N_FEATURES, column_names, descriptor, resample_cubic_into,
};
use rhvm_arcs::events::{EventExtractor, EventParams, extract_events, ring_mean_reference};
use rhvm_core::GrayImage;
use rhvm_core::nalgebra::Matrix3;

/// A warm disc at `(cx, cy)` of radius `r` on a slightly textured background.
fn disc_frame(t: u32, cx: f64, cy: f64, r: f64, w: u32, h: u32) -> GrayImage {
    GrayImage::from_fn(w, h, |x, y| {
        let d2 = (f64::from(x) - cx).powi(2) + (f64::from(y) - cy).powi(2);
        image::Luma([if d2 < r * r { 190 } else { 40 + ((x * 7 + y * 13 + t) % 3) as u8 }])
    })
}

/// A disc that appears at frame `on` and disappears at `off` (exclusive).
fn clip(n: u32, on: u32, off: u32) -> Vec<GrayImage> {
    (0..n)
        .map(|t| {
            if (on..off).contains(&t) {
                disc_frame(t, 50.0, 40.0, 4.0 + 0.1 * f64::from(t - on), 100, 80)
            } else {
                disc_frame(t, -100.0, -100.0, 0.0, 100, 80)
            }
        })
        .collect()
}

#[test]
fn names_and_sizes() {
    assert_eq!(FEATURE_NAMES.len(), 35);
    assert_eq!(DESCRIPTOR_LEN, 35 * 48);
    let cols = column_names();
    assert_eq!(cols.len(), DESCRIPTOR_LEN);
    assert_eq!(cols[0], "area@00");
    assert_eq!(cols[48], "bbox_width@00");
    let mut uniq = FEATURE_NAMES.to_vec();
    uniq.sort_unstable();
    uniq.dedup();
    assert_eq!(uniq.len(), N_FEATURES);
}

#[test]
fn short_events_are_ignored_long_ones_cut_to_the_window() {
    let p = EventParams::default();
    assert_eq!((p.min_frames(), p.window_frames()), (16, 48));
    // 15 frames: ignored; 16: kept whole; 70: the first 48 frames only
    for (len, expect) in [(15u32, None), (16, Some(16usize)), (30, Some(30)), (70, Some(48))] {
        let frames = clip(90, 5, 5 + len);
        let ev = extract_events(&frames, None, p).unwrap();
        let blobs: Vec<_> = ev.iter().filter(|e| e.observations[0].features.area < 500).collect();
        match expect {
            None => assert!(blobs.is_empty(), "{len}: {}", blobs.len()),
            Some(n) => {
                assert_eq!(blobs.len(), 1, "{len}");
                assert_eq!(blobs[0].observations.len(), n, "{len}");
                assert_eq!(blobs[0].start_frame(), 5, "{len}");
                // consecutive frames
                for w in blobs[0].observations.windows(2) {
                    assert_eq!(w[1].frame, w[0].frame + 1);
                }
                let d = descriptor(blobs[0], &p).unwrap();
                assert_eq!(d.len(), DESCRIPTOR_LEN);
                assert!(d.iter().all(|v| v.is_finite()));
                // area@00 is the first observation's area, area@47 the last's
                let o = &blobs[0].observations;
                assert!((f64::from(d[0]) - f64::from(o[0].features.area)).abs() < 1e-3);
                assert!((f64::from(d[47]) - f64::from(o[n - 1].features.area)).abs() < 1e-3);
            }
        }
    }
}

#[test]
fn counts_scale_with_the_frame_rate() {
    let p = EventParams { fps: 12.0, ..EventParams::default() };
    assert_eq!((p.min_frames(), p.window_frames()), (8, 24));
    let p = EventParams { fps: 30.0, ..EventParams::default() };
    assert_eq!((p.min_frames(), p.window_frames()), (20, 60));
    // at 12 fps an 8-frame event is kept
    let p = EventParams { fps: 12.0, ..EventParams::default() };
    let ev = extract_events(&clip(30, 3, 11), None, p).unwrap();
    assert_eq!(ev.iter().filter(|e| e.observations.len() == 8).count(), 1);
    assert!(EventParams { fps: 0.0, ..EventParams::default() }.validate().is_err());
    assert!(EventParams { fps: f64::NAN, ..EventParams::default() }.validate().is_err());
    assert!(EventParams { ring_scale: -1.0, ..EventParams::default() }.validate().is_err());
}

#[test]
fn cubic_resampling_is_exact_on_lines_and_interpolates_cubics() {
    let src: Vec<f64> = (0..20).map(|i| 3.0 - 0.5 * f64::from(i)).collect();
    let mut dst = [0.0; 48];
    resample_cubic_into(&src, &mut dst);
    for (j, d) in dst.iter().enumerate() {
        let x = j as f64 * 19.0 / 47.0;
        assert!((d - (3.0 - 0.5 * x)).abs() < 1e-9, "{j}: {d}");
    }
    // a smooth curve: Catmull-Rom error is small and endpoints are exact
    let f = |x: f64| (x / 6.0).sin();
    let src: Vec<f64> = (0..30).map(|i| f(f64::from(i))).collect();
    resample_cubic_into(&src, &mut dst);
    assert_eq!(dst[0], src[0]);
    assert!((dst[47] - src[29]).abs() < 1e-12);
    for (j, d) in dst.iter().enumerate() {
        let x = j as f64 * 29.0 / 47.0;
        assert!((d - f(x)).abs() < 2e-3, "{j}");
    }
    // equal length copies
    let mut same = vec![0.0; 30];
    resample_cubic_into(&src, &mut same);
    assert_eq!(same, src);
}

#[test]
fn ring_mean_matches_a_direct_loop() {
    let frames = clip(40, 0, 40);
    let p = EventParams::default();
    let mut ex = EventExtractor::new(p).unwrap();
    let mut events = Vec::new();
    let mut smooth = Vec::new();
    for f in &frames {
        ex.process(f, None).unwrap();
        smooth.push(ex.smoothed().clone());
        events.extend_from_slice(ex.ready());
    }
    events.extend(ex.finish());
    let mut checked = 0;
    for ev in &events {
        for o in &ev.observations {
            let r = ring_mean_reference(&smooth[o.frame], &o.features, p.ring_scale, p.ring_min_px);
            assert!((r - o.ring_mean).abs() < 1e-9, "{r} vs {}", o.ring_mean);
            checked += 1;
        }
    }
    assert!(checked >= 40);
}

#[test]
fn motion_is_compensated_with_the_homography() {
    // The camera pans: the (static in the world) disc moves 3 px/frame in
    // the image; with the homography its compensated motion is zero.
    let n = 30u32;
    let frames: Vec<_> = (0..n).map(|t| disc_frame(t, 20.0 + 3.0 * f64::from(t), 40.0, 5.0, 140, 80)).collect();
    let mut h = Matrix3::identity();
    h[(0, 2)] = 3.0;
    let motions = vec![h; n as usize];
    let p = EventParams::default();
    let with = extract_events(&frames, Some(&motions), p).unwrap();
    let without = extract_events(&frames, None, p).unwrap();
    let blob =
        |evs: &[rhvm_arcs::events::Event]| evs.iter().find(|e| e.observations[0].features.area < 500).cloned().unwrap();
    let (a, b) = (blob(&with), blob(&without));
    assert_eq!(a.observations.len(), n as usize);
    for o in &a.observations[1..] {
        assert!(o.motion[0].abs() < 1e-6 && o.motion[1].abs() < 1e-6, "{:?}", o.motion);
    }
    if b.observations.len() > 1 {
        assert!((b.observations[1].motion[0] - 3.0).abs() < 1e-6);
    }
    // centroid_dx (feature 7) is ~0 with compensation
    let d = descriptor(&a, &p).unwrap();
    assert!(d[7 * DESCRIPTOR_FRAMES..8 * DESCRIPTOR_FRAMES].iter().all(|v| v.abs() < 1e-4));
    // wrong number of homographies
    assert!(matches!(extract_events(&frames, Some(&motions[..3]), p), Err(ArcsError::InvalidParameter { .. })));
}

#[test]
fn bad_frames_are_typed_errors() {
    let p = EventParams::default();
    let mut ex = EventExtractor::new(p).unwrap();
    assert!(matches!(ex.process(&GrayImage::new(0, 0), None), Err(ArcsError::Frame { .. })));
    ex.process(&GrayImage::new(20, 10), None).unwrap();
    assert!(matches!(ex.process(&GrayImage::new(10, 20), None), Err(ArcsError::Frame { index: 1, .. })));
    let mut bad = Matrix3::identity();
    bad[(0, 0)] = f64::NAN;
    assert!(matches!(ex.process(&GrayImage::new(20, 10), Some(&bad)), Err(ArcsError::Frame { .. })));
    assert!(matches!(ex.process(&GrayImage::new(20, 10), Some(&Matrix3::zeros())), Err(ArcsError::Frame { .. })));
    // a descriptor of a too-short event is refused
    let frames = clip(40, 0, 40);
    let ev = extract_events(&frames, None, p).unwrap();
    let mut short = ev[0].clone();
    short.observations.truncate(5);
    assert!(descriptor(&short, &p).is_err());
}
