//! Criterion bench of the ARCS detector (one thread) against its in-process
//! baseline, on 640×480 simulated thermal frames of a windy sea (the worst
//! clutter: hundreds of tracks) and a calm one:
//!
//! - `baseline`: area closing + opening and MSER tracking (rhvm-mser), the
//!   front end the detector is built on;
//! - `detector`: the whole `BlowDetector` (the same front end, plus the
//!   integral image, ring contrast and motion of every observation, the
//!   descriptors and the SVM decisions of the events that complete).
//!
//! Each iteration processes the next frame of a 48-frame clip (cycled).
//! The model is the pretrained `testdata/arcs/model.json`.
//!
//! `cargo bench --bench arcs_detect -- --warm-up-time 1 --measurement-time 3`

#![allow(clippy::expect_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use rhvm::arcs::ArcsModel;
use rhvm::arcs::dataset::{SeaState, SimClipSpec, rotation_homography, sim_clip_config};
use rhvm::arcs::detector::{BlowDetector, DetectorParams};
use rhvm::arcs::events::EventParams;
use rhvm::core::GrayImage;
use rhvm::core::nalgebra::Matrix3;
use rhvm::mser::{AreaFilter, MserTracker};
use std::hint::black_box;

fn clip(sea: SeaState) -> (Vec<GrayImage>, Vec<Option<Matrix3<f64>>>) {
    let spec = SimClipSpec {
        seed: 99,
        sea,
        frames: 96,
        blows: 2,
        width: 640,
        height: 480,
        range_min_m: 500.0,
        range_max_m: 2000.0,
    };
    let cfg = sim_clip_config(&spec).expect("config");
    let k = cfg.camera.matrix();
    let mut sim = rhvm::sim::ThermalSimulator::new(cfg).expect("sim");
    let (mut frames, mut motions) = (Vec::new(), Vec::new());
    let mut prev = None;
    // frames 24..72: the first blow is in it
    for i in 0..72 {
        let (img, truth) = sim.frame(i).expect("frame");
        let r = *truth.attitude.rotation_camera_from_global().matrix();
        let h = prev.map(|p| rotation_homography(&k, &p, &r));
        prev = Some(r);
        if i >= 24 {
            frames.push(img);
            motions.push(h);
        }
    }
    (frames, motions)
}

fn bench(c: &mut Criterion) {
    let text = std::fs::read_to_string("testdata/arcs/model.json")
        .expect("testdata/arcs/model.json (run from the repository root)");
    let model = ArcsModel::from_json(&text).expect("model");
    let params = EventParams::default();
    for sea in [SeaState::WINDY, SeaState::CALM] {
        let (frames, motions) = clip(sea);
        let n = frames.len();
        let mut g = c.benchmark_group(format!("arcs_detect_640x480_{}", sea.name));
        g.bench_function("baseline_filter_and_mser_tracking", |b| {
            let mut filter = AreaFilter::new();
            let mut tracker = MserTracker::<u8>::new(params.tracker).expect("tracker");
            let mut closed = GrayImage::new(640, 480);
            let mut smooth = GrayImage::new(640, 480);
            let mut i = 0;
            b.iter(|| {
                let f = &frames[i % n];
                filter.close_into(f, params.close_area, &mut closed).expect("close");
                filter.open_into(&closed, params.open_area, &mut smooth).expect("open");
                let m = if i % n == 0 { None } else { motions[i % n].as_ref() };
                black_box(tracker.process(&smooth, m).expect("track"));
                i += 1;
            });
        });
        g.bench_function("detector", |b| {
            let mut det = BlowDetector::new(model.clone(), DetectorParams::default()).expect("detector");
            let mut i = 0;
            b.iter(|| {
                let f = &frames[i % n];
                let m = if i % n == 0 { None } else { motions[i % n].as_ref() };
                black_box(det.process(f, i as f64 / 24.0, m, None).expect("detect").len());
                i += 1;
            });
        });
        g.finish();
    }
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20);
    targets = bench
}
criterion_main!(benches);
