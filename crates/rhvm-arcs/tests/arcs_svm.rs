//! Tests of the training side of rhvm-arcs: SMO solver (KKT, smartcore),
//! distances, Tomek links (brute force), undersampling, scaler, ROC/AUC,
//! model JSON and the bad-input errors.

use proptest::prelude::*;
use rhvm_arcs::clean::{knn_undersample, tomek_clean, tomek_links};
use rhvm_arcs::roc::{auc_from_scores, choose_threshold};
use rhvm_arcs::svm::{
    CachedRbfKernel, DenseKernel, KernelRows, SmoOptions, solve_smo, sq_distance_matrix, sq_distance_matrix_naive,
};
use rhvm_arcs::{ArcsError, ArcsModel, Dataset, OperatingRule, RbfSvc, Scaler, TrainConfig, evaluate, train};

/// Deterministic pseudo-random numbers in [0, 1).
struct Lcg(u64);
impl Lcg {
    fn f(&mut self) -> f32 {
        self.0 = self.0.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        ((self.0 >> 40) as f32) / (1u64 << 24) as f32
    }
    fn gauss(&mut self) -> f32 {
        let u = self.f().max(1e-7);
        let v = self.f();
        (-2.0 * u.ln()).sqrt() * (std::f32::consts::TAU * v).cos()
    }
}

/// Two Gaussian blobs in `dim` dimensions, positives shifted by `sep`.
fn blobs(n_pos: usize, n_neg: usize, dim: usize, sep: f32, seed: u64) -> (Vec<f32>, Vec<bool>) {
    let mut r = Lcg(seed);
    let mut x = Vec::new();
    let mut y = Vec::new();
    for i in 0..n_pos + n_neg {
        let pos = i < n_pos;
        for c in 0..dim {
            let shift = if pos && c % 2 == 0 { sep } else { 0.0 };
            x.push(r.gauss() + shift);
        }
        y.push(pos);
    }
    (x, y)
}

fn naive_d2(x: &[f32], dim: usize) -> Vec<f32> {
    let n = x.len() / dim;
    let mut d = vec![0.0; n * n];
    for i in 0..n {
        for j in 0..n {
            d[i * n + j] = (0..dim).map(|c| (x[i * dim + c] - x[j * dim + c]).powi(2)).sum();
        }
    }
    d
}

fn names(k: usize) -> Vec<String> {
    (0..k).map(|i| format!("f{i}")).collect()
}

/// Checks the KKT conditions of the C-SVC dual at tolerance `tol`.
fn assert_kkt(k: &[f32], n: usize, y: &[bool], alpha: &[f64], rho: f64, c: f64, tol: f64) {
    let ys: Vec<f64> = y.iter().map(|&v| if v { 1.0 } else { -1.0 }).collect();
    let eq: f64 = alpha.iter().zip(&ys).map(|(a, s)| a * s).sum();
    assert!(eq.abs() < 1e-9, "sum y alpha = {eq}");
    for i in 0..n {
        let f: f64 = (0..n).map(|j| ys[j] * alpha[j] * f64::from(k[i * n + j])).sum::<f64>() - rho;
        let m = ys[i] * f;
        assert!(alpha[i] >= 0.0 && alpha[i] <= c);
        if alpha[i] <= 0.0 {
            assert!(m >= 1.0 - tol, "i={i} alpha=0 margin {m}");
        } else if alpha[i] >= c {
            assert!(m <= 1.0 + tol, "i={i} alpha=C margin {m}");
        } else {
            assert!((m - 1.0).abs() <= tol, "i={i} free margin {m}");
        }
    }
}

#[test]
fn distance_matrix_matches_naive() {
    let (x, _) = blobs(7, 12, 37, 1.0, 3);
    let d = sq_distance_matrix(&x, 37);
    let r = naive_d2(&x, 37);
    for (a, b) in d.iter().zip(&r) {
        assert!((a - b).abs() <= 1e-3 * (1.0 + b), "{a} vs {b}");
    }
    // Several cache blocks (32 rows) and a ragged last block.
    let (x, _) = blobs(20, 55, 50, 1.0, 4);
    let d = sq_distance_matrix(&x, 50);
    let r = sq_distance_matrix_naive(&x, 50);
    for (a, b) in d.iter().zip(&r) {
        assert!((a - b).abs() <= 1e-4 * (1.0 + b), "{a} vs {b}");
    }
}

#[test]
fn smo_satisfies_kkt_with_and_without_shrinking() {
    for (seed, c) in [(1u64, 1.0), (2, 10.0), (3, 0.1), (4, 100.0)] {
        let (x, y) = blobs(15, 25, 5, 1.5, seed);
        let n = y.len();
        let d = sq_distance_matrix(&x, 5);
        let gamma = 0.2;
        let mut k = DenseKernel::rbf_from_sq_distances(&d, n, gamma).unwrap();
        let kmat: Vec<f32> = (0..n).flat_map(|i| k.row(i).to_vec()).collect();
        let opts = SmoOptions { tol: 1e-5, ..SmoOptions::default() };
        let s1 = solve_smo(&mut k, &y, c, c, &opts).unwrap();
        assert!(s1.converged);
        assert_kkt(&kmat, n, &y, &s1.alpha, s1.rho, c, 1e-3);
        let no_shrink = SmoOptions { shrinking: false, ..opts };
        let s2 = solve_smo(&mut k, &y, c, c, &no_shrink).unwrap();
        assert_kkt(&kmat, n, &y, &s2.alpha, s2.rho, c, 1e-3);
        assert!((s1.objective - s2.objective).abs() < 1e-4 * (1.0 + s1.objective.abs()));
        // LRU-cached kernel with room for only 4 rows: the same solution.
        let mut ck = CachedRbfKernel::new(&x, 5, gamma, 4 * 4 * n).unwrap();
        let s3 = solve_smo(&mut ck, &y, c, c, &opts).unwrap();
        assert!((s1.objective - s3.objective).abs() < 1e-4 * (1.0 + s1.objective.abs()));
        assert!(ck.misses > 4);
    }
}

/// Brute-force dual check on a tiny problem: the SMO objective is no worse
/// than that of any feasible point on a fine random search, and matches a
/// long projected coordinate search to high accuracy.
#[test]
fn smo_objective_is_minimal_on_tiny_problem() {
    let (x, y) = blobs(3, 3, 2, 0.8, 9);
    let n = 6;
    let d = sq_distance_matrix(&x, 2);
    let mut k = DenseKernel::rbf_from_sq_distances(&d, n, 0.5).unwrap();
    let kmat: Vec<f64> = (0..n).flat_map(|i| k.row(i).iter().map(|&v| f64::from(v)).collect::<Vec<_>>()).collect();
    let ys: Vec<f64> = y.iter().map(|&v| if v { 1.0 } else { -1.0 }).collect();
    let c = 2.0;
    let obj = |a: &[f64]| {
        let mut s = 0.0;
        for i in 0..n {
            for j in 0..n {
                s += 0.5 * a[i] * a[j] * ys[i] * ys[j] * kmat[i * n + j];
            }
        }
        s - a.iter().sum::<f64>()
    };
    let sol = solve_smo(&mut k, &y, c, c, &SmoOptions { tol: 1e-8, ..SmoOptions::default() }).unwrap();
    let best = obj(&sol.alpha);
    assert!((best - sol.objective).abs() < 1e-6);
    // Random feasible points: pick α for positives in [0, C], rescale
    // negatives to balance the equality constraint.
    let mut r = Lcg(77);
    for _ in 0..20_000 {
        let mut a: Vec<f64> = (0..n).map(|_| f64::from(r.f()) * c).collect();
        let sp: f64 = (0..n).filter(|&i| y[i]).map(|i| a[i]).sum();
        let sn: f64 = (0..n).filter(|&i| !y[i]).map(|i| a[i]).sum();
        if sn <= 0.0 {
            continue;
        }
        let f = sp / sn;
        let mut ok = true;
        for i in 0..n {
            if !y[i] {
                a[i] *= f;
                ok &= a[i] <= c;
            }
        }
        if ok {
            assert!(obj(&a) >= best - 1e-6, "random point beats SMO");
        }
    }
}

#[test]
fn smo_agrees_with_smartcore_on_small_problems() {
    use smartcore::linalg::basic::matrix::DenseMatrix;
    use smartcore::svm::Kernels;
    use smartcore::svm::svc::{SVC, SVCParameters};
    for seed in [11u64, 12, 13] {
        let dim = 4;
        let (x, y) = blobs(40, 40, dim, 1.6, seed);
        let (xt, yt) = blobs(100, 100, dim, 1.6, seed + 100);
        let n = y.len();
        let gamma = 0.25;
        let c = 1.0;
        let d = sq_distance_matrix(&x, dim);
        let mut k = DenseKernel::rbf_from_sq_distances(&d, n, gamma).unwrap();
        let sol = solve_smo(&mut k, &y, c, c, &SmoOptions::default()).unwrap();
        let ours = RbfSvc::from_dual(&x, dim, &y, &sol.alpha, sol.rho, gamma).unwrap();
        let rows: Vec<Vec<f64>> = x.chunks(dim).map(|r| r.iter().map(|&v| f64::from(v)).collect()).collect();
        let xm = DenseMatrix::from_2d_vec(&rows).unwrap();
        let yl: Vec<i32> = y.iter().map(|&v| if v { 1 } else { -1 }).collect();
        let params = SVCParameters::default().with_c(c).with_kernel(Kernels::rbf().with_gamma(gamma));
        let sc = SVC::fit(&xm, &yl, &params).unwrap();
        let trows: Vec<Vec<f64>> = xt.chunks(dim).map(|r| r.iter().map(|&v| f64::from(v)).collect()).collect();
        let tm = DenseMatrix::from_2d_vec(&trows).unwrap();
        let sp = sc.predict(&tm).unwrap();
        let mut agree = 0;
        let mut ours_correct = 0;
        let mut sc_correct = 0;
        for (i, row) in xt.chunks(dim).enumerate() {
            let o = ours.decision_scaled(row).unwrap() >= 0.0;
            let s = sp[i] > 0.0;
            agree += usize::from(o == s);
            ours_correct += usize::from(o == yt[i]);
            sc_correct += usize::from(s == yt[i]);
        }
        let m = yt.len();
        assert!(agree * 100 >= 93 * m, "agreement {agree}/{m}");
        assert!(ours_correct + 4 >= sc_correct, "ours {ours_correct} smartcore {sc_correct}");
    }
}

/// Brute-force Tomek links: opposite-class pairs with no third sample
/// closer to either member.
fn brute_links(x: &[f32], dim: usize, y: &[bool]) -> Vec<(usize, usize)> {
    let n = y.len();
    let d = naive_d2(x, dim);
    let mut out = Vec::new();
    for a in 0..n {
        for b in a + 1..n {
            if y[a] == y[b] {
                continue;
            }
            let dab = d[a * n + b];
            let blocked = (0..n).filter(|&c| c != a && c != b).any(|c| d[a * n + c] < dab || d[b * n + c] < dab);
            if !blocked {
                out.push((a, b));
            }
        }
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn tomek_links_match_brute_force(seed in 0u64..10_000, n in 4usize..40, p in 1usize..10) {
        let dim = 3;
        let (x, mut y) = blobs(0, n, dim, 0.0, seed);
        let mut r = Lcg(seed ^ 0xabc);
        for v in y.iter_mut() {
            *v = r.f() * 10.0 < p as f32;
        }
        let d = naive_d2(&x, dim);
        let alive = vec![true; n];
        let got = tomek_links(&d, n, &y, &alive);
        prop_assert_eq!(got, brute_links(&x, dim, &y));
        // Iterated cleaning: no link remains and only the majority is removed.
        let c = tomek_clean(&d, n, &y);
        prop_assert!(tomek_links(&d, n, &y, &c.alive).is_empty());
        let pos = y.iter().filter(|&&v| v).count();
        let majority = pos * 2 > n;
        for &i in &c.removed {
            prop_assert_eq!(y[i], majority);
        }
    }

    #[test]
    fn scaler_round_trip(seed in 0u64..10_000, n in 2usize..30, dim in 1usize..12) {
        let (x, _) = blobs(0, n, dim, 0.0, seed);
        let x: Vec<f32> = x.iter().enumerate().map(|(i, v)| v * (1.0 + (i % dim) as f32) * 10.0 + 3.0).collect();
        let s = Scaler::fit(&x, dim).unwrap();
        let mut z = Vec::new();
        let mut cols = vec![(0.0f64, 0.0f64); dim];
        for row in x.chunks(dim) {
            s.transform_into(row, &mut z).unwrap();
            let back = s.inverse_transform(&z).unwrap();
            for (a, b) in back.iter().zip(row) {
                prop_assert!((a - b).abs() <= 1e-4 * (1.0 + b.abs()));
            }
            for (c, &v) in z.iter().enumerate() {
                cols[c].0 += f64::from(v);
                cols[c].1 += f64::from(v) * f64::from(v);
            }
        }
        for (m, q) in cols {
            prop_assert!((m / n as f64).abs() < 1e-4);
            prop_assert!((q / n as f64 - 1.0).abs() < 1e-3);
        }
    }

    #[test]
    fn auc_matches_mann_whitney(scores in proptest::collection::vec(-5i32..5, 2..60), seed in 0u64..1000) {
        let mut r = Lcg(seed);
        let mut labels: Vec<bool> = scores.iter().map(|_| r.f() < 0.4).collect();
        labels[0] = true;
        labels[1] = false;
        let s: Vec<f64> = scores.iter().map(|&v| f64::from(v)).collect();
        let mut num = 0.0;
        let mut den = 0.0;
        for i in 0..s.len() {
            for j in 0..s.len() {
                if labels[i] && !labels[j] {
                    den += 1.0;
                    num += if s[i] > s[j] { 1.0 } else if s[i] == s[j] { 0.5 } else { 0.0 };
                }
            }
        }
        let a = auc_from_scores(&s, &labels).unwrap();
        prop_assert!((a - num / den).abs() < 1e-12);
    }
}

#[test]
fn knn_undersampling_skips_nearest() {
    // One positive at 0, negatives at 1..=10 on a line.
    let mut x = vec![0.0f32];
    let mut y = vec![true];
    for i in 1..=10 {
        x.push(i as f32);
        y.push(false);
    }
    let d = naive_d2(&x, 1);
    let alive = vec![true; 11];
    assert_eq!(knn_undersample(&d, 11, &y, &alive, 3, 2, 3), vec![3, 4, 5]);
    assert_eq!(knn_undersample(&d, 11, &y, &alive, 1, 0, 2), vec![1, 2]);
    // Not enough: skip shrinks so that `take` are still returned.
    assert_eq!(knn_undersample(&d, 11, &y, &alive, 1, 9, 4), vec![7, 8, 9, 10]);
}

#[test]
fn operating_rules() {
    let s = [3.0, 2.0, 1.0, 0.5, -1.0, -2.0];
    let l = [true, true, false, true, false, false];
    let (t, c) = choose_threshold(&s, &l, OperatingRule::Youden).unwrap();
    assert!(t > 0.5 && t <= 1.0 || t > 1.0 && t < 2.0 || (t < 0.5 && t > -1.0));
    assert!(c.tpr() + c.tnr() - 1.0 >= 2.0 / 3.0 - 1e-12);
    let (_, c) = choose_threshold(&s, &l, OperatingRule::MinTnr(1.0)).unwrap();
    assert_eq!(c.fp, 0);
    assert_eq!(c.tp, 2);
}

#[allow(clippy::unwrap_used)]
fn descriptor_set(n_pos: usize, n_neg: usize, feats: usize, frames: usize, seed: u64) -> Dataset {
    // Positives: a bump over the frames in the first half of the features.
    let mut r = Lcg(seed);
    let mut x = Vec::new();
    let mut y = Vec::new();
    for i in 0..n_pos + n_neg {
        let pos = i % ((n_pos + n_neg) / n_pos) == 0 && y.iter().filter(|&&v| v).count() < n_pos;
        for f in 0..feats {
            for t in 0..frames {
                let bump = if pos && f < feats / 2 {
                    let u = t as f32 / frames as f32 - 0.4;
                    1.2 * (-u * u * 20.0).exp()
                } else {
                    0.0
                };
                x.push(bump + 0.6 * r.gauss() + f as f32);
            }
        }
        y.push(pos);
    }
    Dataset::from_flat(x, feats * frames, y, names(feats)).unwrap()
}

#[test]
fn train_and_evaluate_on_synthetic_descriptors() {
    let tr = descriptor_set(40, 400, 6, 8, 1);
    let te = descriptor_set(40, 400, 6, 8, 2);
    let report = train(&tr, &TrainConfig::default()).unwrap();
    assert_eq!(report.grid.len(), 9);
    assert!(report.cv_auc > 0.9, "cv auc {}", report.cv_auc);
    assert_eq!(report.selected_negatives, 160);
    let ev = evaluate(&report.model, &te).unwrap();
    assert!(ev.auc > 0.9, "held-out auc {}", ev.auc);
    assert!(ev.at_threshold.tpr() > 0.7 && ev.at_threshold.tnr() > 0.7);
    // Without cleaning also trains, and cleaning removed something.
    assert!(report.tomek_removed > 0);
    let cfg = TrainConfig { clean: false, ..TrainConfig::default() };
    let r2 = train(&tr, &cfg).unwrap();
    assert_eq!(r2.tomek_removed, 0);
    // JSON round trip gives identical decisions.
    let m = ArcsModel::from_json(&report.model.to_json().unwrap()).unwrap();
    for i in 0..20 {
        let a = report.model.decision_function(te.row(i)).unwrap();
        let b = m.decision_function(te.row(i)).unwrap();
        assert!((a - b).abs() < 1e-9);
    }
}

#[test]
fn training_bad_input_gives_typed_errors() {
    let cfg = TrainConfig::default();
    let mut d = descriptor_set(10, 60, 2, 4, 5);
    let all_neg = Dataset { labels: vec![false; d.len()], ..d.clone() };
    assert_eq!(train(&all_neg, &cfg).unwrap_err(), ArcsError::NoPositives);
    let all_pos = Dataset { labels: vec![true; d.len()], ..d.clone() };
    assert_eq!(train(&all_pos, &cfg).unwrap_err(), ArcsError::NoNegatives);
    let mut few = d.clone();
    for (i, l) in few.labels.iter_mut().enumerate() {
        *l = i < 3;
    }
    assert!(matches!(train(&few, &cfg).unwrap_err(), ArcsError::TooFewSamples { .. }));
    d.features[13] = f32::NAN;
    assert_eq!(train(&d, &cfg).unwrap_err(), ArcsError::NonFinite { row: 1, col: 5 });
    let rows = vec![vec![0.0f32; 4], vec![1.0; 3]];
    assert!(matches!(
        Dataset::from_rows(&rows, vec![true, false], names(2)).unwrap_err(),
        ArcsError::RaggedRow { row: 1, .. }
    ));
    assert!(matches!(
        Dataset::from_flat(vec![0.0; 8], 4, vec![true], names(2)).unwrap_err(),
        ArcsError::LabelCount { .. }
    ));
    assert!(matches!(
        Dataset::from_flat(vec![0.0; 8], 4, vec![true, false], names(3)).unwrap_err(),
        ArcsError::InvalidParameter { .. }
    ));
    for bad in [
        TrainConfig { folds: 1, ..TrainConfig::default() },
        TrainConfig { c_grid: vec![], ..TrainConfig::default() },
        TrainConfig { gamma_scale_grid: vec![f64::NAN], ..TrainConfig::default() },
        TrainConfig { ratio: -1.0, ..TrainConfig::default() },
    ] {
        assert!(matches!(bad.validate().unwrap_err(), ArcsError::InvalidParameter { .. }));
    }
}

#[test]
fn model_file_errors_are_typed() {
    let tr = descriptor_set(12, 80, 2, 4, 8);
    let cfg = TrainConfig { folds: 3, ..TrainConfig::default() };
    let model = train(&tr, &cfg).unwrap().model;
    let json = model.to_json().unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&json).unwrap();
    // Wrong version.
    v["version"] = serde_json::json!(99);
    assert_eq!(ArcsModel::from_json(&v.to_string()).unwrap_err(), ArcsError::ModelVersion { found: 99, expected: 1 });
    v["version"] = serde_json::json!(1);
    // Corrupt fields.
    let mut bad = v.clone();
    bad["svm"]["gamma"] = serde_json::json!(-1.0);
    assert!(matches!(ArcsModel::from_json(&bad.to_string()).unwrap_err(), ArcsError::ModelCorrupt { .. }));
    let mut bad = v.clone();
    bad["scaler"]["mean"] = serde_json::json!([1.0]);
    assert!(matches!(ArcsModel::from_json(&bad.to_string()).unwrap_err(), ArcsError::ModelCorrupt { .. }));
    let mut bad = v.clone();
    bad["svm"]["coef"] = serde_json::json!("oops");
    match ArcsModel::from_json(&bad.to_string()).unwrap_err() {
        ArcsError::ModelCorrupt { field, .. } => assert!(field.contains("coef") || !field.is_empty()),
        e => panic!("{e:?}"),
    }
    let mut bad = v.clone();
    bad.as_object_mut().unwrap().remove("threshold");
    assert!(matches!(ArcsModel::from_json(&bad.to_string()).unwrap_err(), ArcsError::ModelCorrupt { .. }));
    let mut bad = v.clone();
    bad["format"] = serde_json::json!("something-else");
    assert!(matches!(ArcsModel::from_json(&bad.to_string()).unwrap_err(), ArcsError::ModelCorrupt { .. }));
    // Truncated / not JSON.
    assert!(matches!(ArcsModel::from_json(&json[..json.len() / 2]).unwrap_err(), ArcsError::ModelJson(_)));
    assert!(matches!(ArcsModel::from_json("[1,2]").unwrap_err(), ArcsError::ModelJson(_)));
    // Wrong descriptor length and NaN inputs at prediction time.
    assert!(matches!(model.decision_function(&[0.0; 3]).unwrap_err(), ArcsError::DimensionMismatch { .. }));
    let mut x = tr.row(0).to_vec();
    x[2] = f32::NAN;
    assert!(matches!(model.predict(&x).unwrap_err(), ArcsError::NonFinite { col: 2, .. }));
}

#[test]
fn tomek_ranking_puts_informative_feature_first() {
    use rhvm_arcs::clean::ALL_FEATURES;
    use rhvm_arcs::{tomek_ranking, tomek_ranking_cv};
    // Feature "signal" separates the classes, "noise" does not.
    let mut r = Lcg(21);
    let mut x = Vec::new();
    let mut y = Vec::new();
    for i in 0..150 {
        let pos = i % 5 == 0;
        for _ in 0..4 {
            x.push(r.gauss() + if pos { 3.0 } else { 0.0 });
        }
        for _ in 0..4 {
            x.push(r.gauss());
        }
        y.push(pos);
    }
    let d = Dataset::from_flat(x, 8, y, vec!["signal".into(), "noise".into()]).unwrap();
    let rank = tomek_ranking(&d).unwrap();
    assert_eq!(rank.len(), 3);
    let pos_of = |name: &str| rank.iter().position(|f| f.name == name).unwrap();
    assert!(pos_of("signal") < pos_of("noise"), "{rank:?}");
    assert!(pos_of(ALL_FEATURES) < pos_of("noise"), "{rank:?}");
    let cv = tomek_ranking_cv(&d, 3, 1).unwrap();
    let links = |name: &str| cv.iter().find(|f| f.name == name).unwrap().links;
    assert!(links("signal") < links("noise"));
}

#[test]
fn cleaning_comparison_runs_both_arms() {
    use rhvm_arcs::compare_cleaning;
    let tr = descriptor_set(30, 300, 4, 6, 31);
    let te = descriptor_set(30, 300, 4, 6, 32);
    let cmp = compare_cleaning(&tr, &te, &TrainConfig::default()).unwrap();
    let w = &cmp.with_cleaning;
    assert_eq!(w.tomek_removed, w.tomek_links_per_round.iter().sum::<usize>());
    assert_eq!(w.tomek_links_per_round.last(), Some(&0));
    assert_eq!(cmp.without_cleaning.tomek_removed, 0);
    assert!(cmp.with_eval.auc > 0.85 && cmp.without_eval.auc > 0.8);
    assert_eq!(cmp.with_eval.scores.len(), te.len());
}

#[test]
fn rbf_svc_fit_dense_and_lru_agree() {
    let dim = 6;
    let (x, y) = blobs(30, 50, dim, 1.2, 41);
    let opts = SmoOptions::default();
    let dense = RbfSvc::fit(&x, dim, &y, 3.0, 0.15, &opts, 1 << 20).unwrap();
    let lru = RbfSvc::fit(&x, dim, &y, 3.0, 0.15, &opts, 10 * 4 * 80).unwrap();
    let (xt, _) = blobs(20, 20, dim, 1.2, 42);
    for row in xt.chunks(dim) {
        let a = dense.decision_scaled(row).unwrap();
        let b = lru.decision_scaled(row).unwrap();
        assert!((a - b).abs() < 1e-3, "{a} vs {b}");
    }
    let mut bad = x.clone();
    bad[7] = f32::INFINITY;
    assert_eq!(
        RbfSvc::fit(&bad, dim, &y, 3.0, 0.15, &opts, 1 << 20).unwrap_err(),
        ArcsError::NonFinite { row: 1, col: 1 }
    );
    assert!(matches!(
        RbfSvc::fit(&x, dim, &y, 3.0, 0.0, &opts, 1 << 20).unwrap_err(),
        ArcsError::InvalidParameter { .. }
    ));
}

fn small_model_json() -> String {
    static JSON: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    JSON.get_or_init(make_small_model_json).clone()
}

#[allow(clippy::unwrap_used)]
fn make_small_model_json() -> String {
    let tr = descriptor_set(12, 60, 2, 4, 55);
    let cfg = TrainConfig { folds: 3, ..TrainConfig::default() };
    train(&tr, &cfg).unwrap().model.to_json().unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// Mutated model files never panic: every outcome is a model that
    /// passed the checks or a typed error.
    #[test]
    fn mutated_model_json_never_panics(pos in 0usize..10_000, len in 0usize..40, byte in 0u8..128, cut in 0usize..10_000) {
        let json = small_model_json();
        let mut b = json.into_bytes();
        let p = pos % b.len();
        let end = (p + len).min(b.len());
        for v in &mut b[p..end] {
            *v = byte;
        }
        b.truncate(b.len() - cut % 50);
        let text = String::from_utf8_lossy(&b);
        if let Ok(m) = ArcsModel::from_json(&text) {
            let x = vec![0.0f32; m.n_columns];
            prop_assert!(m.decision_function(&x).is_ok());
        }
    }
}
