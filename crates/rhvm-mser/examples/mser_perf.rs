//! Profiling driver for rhvm-mser's kernels, for `perf stat` / `perf record`
//! on a shared machine: runs one kernel `N` times on the bench's seeded
//! frames and prints the thread CPU time per call (from
//! `/proc/thread-self/schedstat`, which is not inflated by other processes)
//! beside the wall-clock median.
//!
//! `cargo run --release -p rhvm-mser --example mser_perf -- KERNEL N`
//! with KERNEL one of `mser640`, `mser720` (and `mser640z`, `mser720z`: the
//! same frames with one black pixel), `closeopen`, `track`, `none`,
//! or the synthetic floods `flat640`, `ramp640`, `noise640`, `checker640`
//! (MSER+ on a constant image, a smooth ramp, uniform noise, and a 0/255
//! checkerboard: the worst case of the 8-bit level search),
//! `tree640`/`tree720` (the public `ComponentTree::build`, which accumulates
//! every node's features during the flood, plus ψ for every node: what the
//! detector would cost with features accumulated in its build), or `sizes`
//! (MSER+ on the windy thermal frame at 320×240 … 1920×1080, printing the
//! time per pixel of each: where the working set leaves the caches)
//! (`none` only builds the frames: subtract its instruction count).

use rhvm_core::GrayImage;
use rhvm_mser::{AreaFilter, ComponentTree, Mser, MserError, MserParams, MserTracker, Polarity, TrackerParams};
use std::hint::black_box;
use std::time::Instant;

#[path = "../tests/support/thermal.rs"]
mod thermal;

/// Thread CPU time in nanoseconds (0 when the kernel does not expose it).
fn thread_cpu_ns() -> u64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next().and_then(|v| v.parse().ok()))
        .unwrap_or(0)
}

/// The bench's 50-blob frame (see `benches/mser.rs`).
fn fifty_blobs(shift: f64) -> GrayImage {
    let mut rng = thermal::Rng::new(11);
    let blobs: Vec<(f64, f64, f64, f64)> = (0..50)
        .map(|i| {
            let (gx, gy) = (f64::from(i % 10), f64::from(i / 10));
            (32.0 + gx * 64.0 + rng.range(-8.0, 8.0), 120.0 + gy * 72.0, rng.range(5.0, 8.0), rng.range(50.0, 80.0))
        })
        .collect();
    let mut noise = thermal::Rng::new(12 + shift as u64);
    GrayImage::from_fn(640, 480, |x, y| {
        let (xf, yf) = (f64::from(x), f64::from(y));
        let mut v = 95.0 + 15.0 * yf / 480.0 + 2.5 * noise.normal();
        for &(bx, by, r, a) in &blobs {
            let d2 = ((xf - bx - shift).powi(2) + (yf - by).powi(2)) / (r * r);
            if d2 < 9.0 {
                v += a * (-0.5 * d2 * d2.sqrt()).exp();
            }
        }
        image::Luma([v.clamp(0.0, 255.0) as u8])
    })
}

fn main() -> Result<(), MserError> {
    let args: Vec<String> = std::env::args().collect();
    let kernel = args.get(1).map_or("mser640", String::as_str).to_string();
    let n: usize = args.get(2).and_then(|s| s.parse().ok()).unwrap_or(100);
    let mut run: Box<dyn FnMut() -> Result<usize, MserError>> = match kernel.as_str() {
        "mser640" | "mser720" | "mser640z" | "mser720z" => {
            let (w, h) = if kernel.starts_with("mser640") { (640, 480) } else { (1280, 720) };
            let mut img = thermal::clip(w, h, 21, 6, thermal::SeaState::Windy, 3).frames.swap_remove(20);
            if kernel.ends_with('z') {
                // one black pixel: key 255 is used (a skipped level for u8 keys)
                img.put_pixel(0, 0, image::Luma([0]));
            }
            let mut mser = Mser::new(MserParams::default())?;
            let mut out = Vec::new();
            Box::new(move || {
                mser.detect_into(black_box(&img), &mut out)?;
                Ok(out.len())
            })
        }
        "flat640" | "ramp640" | "noise640" | "checker640" => {
            // synthetic floods: one level; a smooth ramp (a level change per
            // row, predictable); uniform noise (a level change at most pixels)
            let mut rng = thermal::Rng::new(5);
            let img = GrayImage::from_fn(640, 480, |x, y| {
                image::Luma([match kernel.as_str() {
                    "flat640" => 100,
                    "ramp640" => ((x + y) / 5) as u8,
                    "checker640" => 255 * ((x + y) % 2) as u8,
                    _ => (rng.range(0.0, 256.0) as u32).min(255) as u8,
                }])
            });
            let mut mser = Mser::new(MserParams::default())?;
            let mut out = Vec::new();
            Box::new(move || {
                mser.detect_into(black_box(&img), &mut out)?;
                Ok(out.len())
            })
        }
        "tree640" | "tree720" => {
            let (w, h) = if kernel == "tree640" { (640, 480) } else { (1280, 720) };
            let img = thermal::clip(w, h, 21, 6, thermal::SeaState::Windy, 3).frames.swap_remove(20);
            let mut tree = ComponentTree::new();
            Box::new(move || {
                tree.build(black_box(&img), Polarity::Bright)?;
                tree.compute_variation(MserParams::default().delta);
                Ok(tree.len())
            })
        }
        "sizes" => {
            sizes(n)?;
            return Ok(());
        }
        "closeopen" => {
            let img = thermal::clip(640, 480, 21, 6, thermal::SeaState::Windy, 3).frames.swap_remove(20);
            let mut f = AreaFilter::new();
            let mut dst = GrayImage::new(640, 480);
            Box::new(move || {
                f.close_open_into(black_box(&img), 20, 20, &mut dst)?;
                Ok(usize::from(dst.as_raw()[1000]))
            })
        }
        "track" => {
            let frames = [fifty_blobs(0.0), fifty_blobs(1.0)];
            let tp = TrackerParams { redetect_every: usize::MAX, ..TrackerParams::default() };
            let mut tracker = MserTracker::<u8>::new(tp)?;
            tracker.process(&frames[0], None)?;
            let mut k = 1;
            Box::new(move || {
                k += 1;
                tracker.process(black_box(&frames[k % 2]), None)?;
                Ok(tracker.tracks().iter().filter(|t| t.active).count())
            })
        }
        _ => Box::new(|| Ok(0)),
    };
    let mut wall = Vec::with_capacity(n);
    let mut last = 0;
    let cpu0 = thread_cpu_ns();
    for _ in 0..n {
        let t = Instant::now();
        last = run()?;
        wall.push(t.elapsed().as_secs_f64() * 1e3);
    }
    let cpu = thread_cpu_ns() - cpu0;
    wall.sort_by(f64::total_cmp);
    let med = wall.get(n / 2).copied().unwrap_or(0.0);
    println!(
        "{{\"kernel\": \"{kernel}\", \"n\": {n}, \"wall_median_ms\": {med:.3}, \"thread_cpu_ms\": {:.3}, \"result\": {last}}}",
        cpu as f64 / 1e6 / n.max(1) as f64
    );
    Ok(())
}

/// MSER+ on the windy thermal frame at several sizes: median wall time and
/// time per pixel, `rounds` rounds (the sizes interleaved).
fn sizes(rounds: usize) -> Result<(), MserError> {
    let sizes = [(320u32, 240u32), (640, 480), (960, 540), (1280, 720), (1920, 1080)];
    let imgs: Vec<GrayImage> = sizes
        .iter()
        .map(|&(w, h)| thermal::clip(w, h, 21, 6, thermal::SeaState::Windy, 3).frames.swap_remove(20))
        .collect();
    let mut mser = Mser::new(MserParams::default())?;
    let mut out = Vec::new();
    for round in 0..rounds.max(1) {
        for (img, &(w, h)) in imgs.iter().zip(&sizes) {
            let reps = (40_000_000 / (w * h)).max(5) as usize;
            let mut t = Vec::with_capacity(reps);
            for _ in 0..reps {
                let s = Instant::now();
                mser.detect_into(black_box(img), &mut out)?;
                t.push(s.elapsed().as_secs_f64());
            }
            t.sort_by(f64::total_cmp);
            let med = t[reps / 2];
            println!(
                "{{\"round\": {round}, \"size\": \"{w}x{h}\", \"median_ms\": {:.3}, \"ns_per_pixel\": {:.2}}}",
                med * 1e3,
                med * 1e9 / f64::from(w * h)
            );
        }
    }
    Ok(())
}
