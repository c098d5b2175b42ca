//! ARCS training speed (issue #11, "Speed"): the whole pipeline (z-score,
//! Tomek cleaning, KNN undersampling, 5-fold grid search over 3 × 3 (C, γ),
//! refit) on 100 positive + 2000 negative descriptors of 35 × 48 = 1680
//! features, and one SVC fit of our SMO against smartcore's SVC (the
//! in-process baseline) on a smaller problem.
//!
//! `CARGO_TARGET_DIR=... cargo bench --bench arcs_train -- --warm-up-time 1 --measurement-time 3`
//!
//! The machine is shared, so beside criterion's wall-clock medians the bench
//! prints the **CPU time** of the calling thread (`/proc/thread-self/schedstat`,
//! Linux), which is what "on one core" means when other jobs compete.
//!
//! Set `ARCS_BENCH_SMARTCORE_FULL=1` to also time (once, printed) smartcore
//! on the 500-sample resampled ARCS set.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use criterion::{Criterion, criterion_group, criterion_main};
use rhvm::arcs::svm::{DenseKernel, SmoOptions, solve_smo, sq_distance_matrix};
use rhvm::arcs::{Dataset, TrainConfig, train};
use smartcore::linalg::basic::matrix::DenseMatrix;
use smartcore::svm::Kernels;
use smartcore::svm::svc::{SVC, SVCParameters};
use std::hint::black_box;
use std::time::Instant;

const FEATURES: usize = 35;
const FRAMES: usize = 48;

/// SplitMix64 → uniform and Gaussian numbers.
struct Rng(u64);
impl Rng {
    fn u(&mut self) -> f32 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32
    }
    fn gauss(&mut self) -> f32 {
        let u = self.u().max(1e-7);
        (-2.0 * u.ln()).sqrt() * (std::f32::consts::TAU * self.u()).cos()
    }
}

/// Synthetic ARCS-like descriptors: each feature is a 48-frame curve;
/// blows rise and fall (a Gaussian bump of random width and height) in a
/// third of the features, every event has per-feature offsets and noise.
fn descriptors(n_pos: usize, n_neg: usize, seed: u64) -> Dataset {
    let mut r = Rng(seed);
    let n = n_pos + n_neg;
    let mut x = Vec::with_capacity(n * FEATURES * FRAMES);
    let mut y = Vec::with_capacity(n);
    for i in 0..n {
        let pos = i < n_pos;
        let width = 0.08 + 0.15 * r.u();
        let centre = 0.2 + 0.4 * r.u();
        let height = if pos { 0.5 + r.u() } else { 0.6 * r.u() };
        for f in 0..FEATURES {
            let offset = r.gauss();
            for t in 0..FRAMES {
                let u = (t as f32 / FRAMES as f32 - centre) / width;
                let bump = if f % 3 == 0 { height * (-u * u).exp() } else { 0.0 };
                x.push(f as f32 + offset * 0.3 + bump + 0.4 * r.gauss());
            }
        }
        y.push(pos);
    }
    let names = (0..FEATURES).map(|f| format!("feature{f}")).collect();
    Dataset::from_flat(x, FEATURES * FRAMES, y, names).unwrap()
}

/// CPU seconds used by this thread so far (wall clock if unavailable).
fn cpu_seconds(wall: Instant) -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<u64>().ok())
        .map_or_else(|| wall.elapsed().as_secs_f64(), |ns| ns as f64 * 1e-9)
}

/// Minimum CPU time of `runs` calls of `f`.
fn min_cpu<T>(runs: usize, mut f: impl FnMut() -> T) -> f64 {
    let origin = Instant::now();
    (0..runs)
        .map(|_| {
            let t = cpu_seconds(origin);
            black_box(f());
            cpu_seconds(origin) - t
        })
        .fold(f64::INFINITY, f64::min)
}

fn smartcore_fit(x: &[f32], dim: usize, y: &[bool], c: f64, gamma: f64) -> usize {
    let rows: Vec<Vec<f64>> = x.chunks(dim).map(|r| r.iter().map(|&v| f64::from(v)).collect()).collect();
    let xm = DenseMatrix::from_2d_vec(&rows).unwrap();
    let yl: Vec<i32> = y.iter().map(|&v| if v { 1 } else { -1 }).collect();
    let params = SVCParameters::default().with_c(c).with_kernel(Kernels::rbf().with_gamma(gamma));
    // Fit only: smartcore 0.7's `predict` panics ("A and B should have the
    // same shape") on these 1680-column inputs.
    let svc = SVC::fit(&xm, &yl, &params).unwrap();
    std::mem::size_of_val(&svc)
}

fn ours_fit(x: &[f32], dim: usize, y: &[bool], c: f64, gamma: f64) -> usize {
    let n = y.len();
    let d = sq_distance_matrix(x, dim);
    let mut k = DenseKernel::rbf_from_sq_distances(&d, n, gamma).unwrap();
    let sol = solve_smo(&mut k, y, c, c, &SmoOptions::default()).unwrap();
    sol.alpha.iter().filter(|&&a| a > 0.0).count()
}

fn bench(c: &mut Criterion) {
    let data = descriptors(100, 2000, 1);
    let cfg = TrainConfig::default();
    let report = train(&data, &cfg).unwrap();
    eprintln!(
        "arcs_train: cv_auc {:.4}, removed {}, selected {}, SVs {}, best C {} gamma {:.3e}, times {:?}",
        report.cv_auc,
        report.tomek_removed,
        report.selected_negatives,
        report.n_support,
        report.grid[report.best].c,
        report.grid[report.best].gamma,
        report.times
    );
    let cpu = min_cpu(3, || train(&data, &cfg).unwrap().n_support);
    eprintln!("arcs_train: full pipeline CPU time (min of 3): {cpu:.3} s");
    let mut g = c.benchmark_group("arcs_train");
    g.sample_size(10);
    g.bench_function("full_pipeline_100pos_2000neg_1680", |b| {
        b.iter(|| train(black_box(&data), &cfg).unwrap().n_support);
    });
    g.finish();

    // One SVC fit, ours vs smartcore, 200 samples (40 + 160) × 1680.
    let small = descriptors(40, 160, 2);
    let dim = small.n_columns;
    let mut z = small.features.clone();
    let s = rhvm::arcs::Scaler::fit(&z, dim).unwrap();
    s.transform_rows_in_place(&mut z).unwrap();
    let gamma = 1.0 / dim as f64;
    let ours = min_cpu(3, || ours_fit(&z, dim, &small.labels, 10.0, gamma));
    let theirs = min_cpu(1, || smartcore_fit(&z, dim, &small.labels, 10.0, gamma));
    eprintln!("svc_fit_200x1680 CPU time: ours {ours:.4} s, smartcore {theirs:.3} s, ratio {:.1}", theirs / ours);
    let mut g = c.benchmark_group("svc_fit_200x1680");
    g.sample_size(10);
    g.bench_function("ours_smo", |b| {
        b.iter(|| ours_fit(black_box(&z), dim, &small.labels, 10.0, gamma));
    });
    g.bench_function("smartcore_svc", |b| {
        b.iter(|| smartcore_fit(black_box(&z), dim, &small.labels, 10.0, gamma));
    });
    g.finish();

    if std::env::var_os("ARCS_BENCH_SMARTCORE_FULL").is_some() {
        // The resampled ARCS set: all positives + 400 selected negatives.
        let mut idx: Vec<usize> = (0..100).collect();
        idx.extend((100..2100).step_by(5));
        let sub = data.subset(&idx);
        let mut z = sub.features.clone();
        let s = rhvm::arcs::Scaler::fit(&z, sub.n_columns).unwrap();
        s.transform_rows_in_place(&mut z).unwrap();
        let gamma = 1.0 / sub.n_columns as f64;
        let ts = min_cpu(1, || smartcore_fit(&z, sub.n_columns, &sub.labels, 10.0, gamma));
        let to = min_cpu(3, || ours_fit(&z, sub.n_columns, &sub.labels, 10.0, gamma));
        eprintln!(
            "one fit on 500x1680 (CPU): smartcore {ts:.3} s, ours {to:.4} s, ratio {:.1}; \
             x46 fits (45 CV + refit): smartcore {:.1} s",
            ts / to,
            ts * 46.0
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
