#![allow(clippy::unwrap_used)]
//! A fixed amount of work for instruction counting (load-independent, unlike
//! wall-clock): `N` full detections or `N` tracked frames on the bench's
//! simulated 1280×720 clip. Run it under cachegrind with `N` and with `0`;
//! the difference divided by `N` is the instruction count per frame.
//!
//! ```text
//! cargo build --release -p rhvm-horizon --example horizon_ir
//! valgrind --tool=cachegrind --cache-sim=no target/release/examples/horizon_ir full clear 8
//! valgrind --tool=cachegrind --cache-sim=no target/release/examples/horizon_ir full clear 0
//! ```
//!
//! `MODE` is `full` or `tracked`, `PRESET` `clear` or `foggy` (with the
//! `Foggy` edge mode).

use rhvm_horizon::{DetectorConfig, EdgeMode, HorizonDetector, HorizonTracker, TrackerConfig};
use rhvm_sim::{Preset, Simulator};

fn main() {
    let a: Vec<String> = std::env::args().collect();
    let mode = a.get(1).map_or("full", String::as_str);
    let (preset, edge) = if a.get(2).map(String::as_str) == Some("foggy") {
        (Preset::Foggy, EdgeMode::Foggy)
    } else {
        (Preset::Clear, EdgeMode::Clear)
    };
    let n: usize = a.get(3).map_or(4, |s| s.parse().unwrap());
    let mut sim = Simulator::preset(preset, 11).unwrap();
    let frames: Vec<_> = (0..16).map(|i| sim.frame(i).unwrap()).collect();
    let cfg = DetectorConfig { edge_mode: edge, ..DetectorConfig::default() };
    if mode == "full" {
        let mut det = HorizonDetector::new(cfg).unwrap();
        det.detect(&frames[0].0).unwrap();
        for _ in 0..n {
            std::hint::black_box(det.detect(&frames[0].0).unwrap());
        }
    } else {
        let mut tr = HorizonTracker::new(TrackerConfig { detector: cfg, ..TrackerConfig::default() }).unwrap();
        let order: Vec<usize> = (0..16).chain((0..16).rev()).collect();
        let dt = frames[1].1.t - frames[0].1.t;
        let (mut k, mut t) = (0usize, 0.0);
        for _ in 0..40 {
            tr.process(&frames[order[k % 32]].0, t).unwrap();
            k += 1;
            t += dt;
        }
        for _ in 0..n {
            std::hint::black_box(tr.process(&frames[order[k % 32]].0, t).unwrap());
            k += 1;
            t += dt;
        }
    }
}
