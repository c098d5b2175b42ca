//! Allan variance of inertial-sensor noise (thesis §5.3.2.1, Table 5-3;
//! IEEE Std 952-1997 Annex C).
//!
//! [`overlapping_allan_deviation`] computes the overlapping Allan deviation
//! of one axis sampled at a fixed rate, on a logarithmic grid of cluster
//! times `τ = m·τ₀`, from the integrated signal `θ_k = τ₀·Σ_{i<k} y_i`:
//!
//! `σ²(τ) = Σ_k (θ_{k+2m} − 2θ_{k+m} + θ_k)² / (2τ²·(N − 2m + 1))`.
//!
//! [`noise_coefficients`] reads the coefficients off the curve as the
//! thesis did ("directly from the Allan plot", after IEEE 952):
//!
//! - **random walk `N`** (white-noise density, the thesis's "random walk"
//!   column): the `−½` slope line `σ = N/√τ`, read at `τ = 1 s`;
//! - **bias instability `B`**: the flat floor, `B = σ_min / 0.664`
//!   (`0.664 = √(2 ln 2/π)`);
//! - **rate random walk `K`**: the `+½` slope line `σ = K·√(τ/3)`, read at
//!   `τ = 3 s` (when the curve rises);
//!
//! and also fits all three at once by non-negative weighted least squares
//! on `σ²(τ) = N²/τ + (2 ln 2/π)·B² + K²·τ/3` (the IEEE 952 model without
//! quantisation and drift terms), which is less sensitive to where the
//! slopes happen to be read.
//!
//! ```
//! use rhvm_calib::allan::{overlapping_allan_deviation, AllanParams};
//! // A constant signal has zero Allan deviation at every τ.
//! let y = vec![0.5; 1000];
//! let c = overlapping_allan_deviation(&y, 100.0, &AllanParams::default())?;
//! assert!(c.adev.iter().all(|a| a.abs() < 1e-12));
//! assert_eq!(c.tau[0], 0.01);
//! # Ok::<(), rhvm_calib::CalibError>(())
//! ```

use crate::error::CalibError;

/// `√(2 ln 2 / π)`: the flicker-noise floor of the Allan deviation in units
/// of the bias instability.
pub const BIAS_INSTABILITY_FACTOR: f64 = 0.664_282_0;

/// Parameters of [`overlapping_allan_deviation`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AllanParams {
    /// Cluster sizes per decade of `τ` (distinct integers are kept).
    /// Default 10.
    pub points_per_decade: usize,
    /// The largest cluster time as a fraction of the record length: the
    /// estimate at `τ = T/2` rests on a single difference. Default 0.25.
    pub max_tau_fraction: f64,
}

impl Default for AllanParams {
    fn default() -> Self {
        Self { points_per_decade: 10, max_tau_fraction: 0.25 }
    }
}

impl AllanParams {
    /// Checks the ranges.
    ///
    /// # Errors
    /// [`CalibError::InvalidParameter`].
    pub fn validate(&self) -> Result<(), CalibError> {
        if !(1..=1000).contains(&self.points_per_decade) {
            return Err(CalibError::InvalidParameter {
                name: "points_per_decade",
                reason: format!("must be in 1..=1000, got {}", self.points_per_decade),
            });
        }
        if !(self.max_tau_fraction > 0.0 && self.max_tau_fraction <= 0.5) {
            return Err(CalibError::InvalidParameter {
                name: "max_tau_fraction",
                reason: format!("must be in (0, 0.5], got {}", self.max_tau_fraction),
            });
        }
        Ok(())
    }
}

/// An Allan-deviation curve.
#[derive(Debug, Clone, PartialEq)]
pub struct AllanCurve {
    /// Cluster times, seconds.
    pub tau: Vec<f64>,
    /// Overlapping Allan deviation at each `τ`, in the signal's unit.
    pub adev: Vec<f64>,
    /// Cluster size `m` (samples) at each `τ`.
    pub m: Vec<usize>,
    /// Number of samples in the record.
    pub samples: usize,
}

/// The overlapping Allan deviation of `y` sampled at `rate_hz`.
///
/// # Errors
/// [`CalibError::InvalidParameter`] for a bad rate or parameters,
/// [`CalibError::TooFewSamples`] for fewer than 8 samples,
/// [`CalibError::NonFinite`] naming the first NaN sample (as its index in
/// the `view` field).
pub fn overlapping_allan_deviation(y: &[f64], rate_hz: f64, params: &AllanParams) -> Result<AllanCurve, CalibError> {
    params.validate()?;
    if !(rate_hz.is_finite() && rate_hz > 0.0) {
        return Err(CalibError::InvalidParameter {
            name: "rate_hz",
            reason: format!("must be positive, got {rate_hz}"),
        });
    }
    let n = y.len();
    if n < 8 {
        return Err(CalibError::TooFewSamples { what: "Allan variance samples", needed: 8, got: n });
    }
    if let Some(i) = y.iter().position(|v| !v.is_finite()) {
        return Err(CalibError::NonFinite { what: "sample", view: Some(i) });
    }
    let tau0 = 1.0 / rate_hz;
    // Remove the mean first: it cancels in the second difference, but not
    // in floating point.
    let mean = y.iter().sum::<f64>() / n as f64;
    let mut theta = Vec::with_capacity(n + 1);
    let mut acc = 0.0;
    theta.push(0.0);
    for v in y {
        acc += (v - mean) * tau0;
        theta.push(acc);
    }
    let m_max = (((n as f64) * params.max_tau_fraction).floor() as usize).clamp(1, (n - 1) / 2);
    let mut ms = Vec::new();
    let decades = (m_max as f64).log10();
    let steps = (decades * params.points_per_decade as f64).ceil() as usize;
    for i in 0..=steps {
        let m = 10f64.powf(i as f64 / params.points_per_decade as f64).round() as usize;
        let m = m.clamp(1, m_max);
        if ms.last() != Some(&m) {
            ms.push(m);
        }
    }
    let mut tau = Vec::with_capacity(ms.len());
    let mut adev = Vec::with_capacity(ms.len());
    for &m in &ms {
        let terms = n + 1 - 2 * m;
        let mut s = 0.0;
        for k in 0..terms {
            let d = theta[k + 2 * m] - 2.0 * theta[k + m] + theta[k];
            s += d * d;
        }
        let t = m as f64 * tau0;
        tau.push(t);
        adev.push((s / (2.0 * t * t * terms as f64)).sqrt());
    }
    Ok(AllanCurve { tau, adev, m: ms, samples: n })
}

/// Noise coefficients of one axis (thesis Table 5-3 and IEEE 952).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoiseCoefficients {
    /// Random walk (white-noise density) `N` read from the `−½` slope at
    /// `τ = 1 s`: unit/√Hz, i.e. unit·√s (the thesis writes "unit/√s" for
    /// rates such as rad/s/√s… meaning rad/√s).
    pub random_walk: f64,
    /// Bias instability `B = σ_min / 0.664`, unit.
    pub bias_instability: f64,
    /// The `τ` of the minimum, seconds.
    pub tau_min_s: f64,
    /// Rate random walk `K` from the `+½` slope at `τ = 3 s`, unit/√s, if
    /// the curve rises at long `τ`.
    pub rate_random_walk: Option<f64>,
    /// `N` from the weighted least-squares model fit.
    pub fit_random_walk: f64,
    /// `B` from the model fit (zero when there is no flat floor).
    pub fit_bias_instability: f64,
    /// `K` from the model fit.
    pub fit_rate_random_walk: f64,
}

/// Log-log slope at each point from its neighbours (one-sided at the ends).
fn log_slopes(c: &AllanCurve) -> Vec<f64> {
    let n = c.tau.len();
    let lt: Vec<f64> = c.tau.iter().map(|t| t.ln()).collect();
    let la: Vec<f64> = c.adev.iter().map(|a| a.max(1e-300).ln()).collect();
    (0..n)
        .map(|i| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(n - 1));
            if a == b { 0.0 } else { (la[b] - la[a]) / (lt[b] - lt[a]) }
        })
        .collect()
}

/// Reads the noise coefficients off an Allan curve (see the module docs).
///
/// Only points with at least 10 independent clusters (`N/m ≥ 10`) are used
/// for the slope readings and the minimum, as the estimates beyond are too
/// uncertain to read from.
///
/// # Errors
/// [`CalibError::TooFewSamples`] for a curve of fewer than three usable
/// points, [`CalibError::Degenerate`] for an all-zero curve.
pub fn noise_coefficients(c: &AllanCurve) -> Result<NoiseCoefficients, CalibError> {
    let usable: Vec<usize> = (0..c.tau.len()).filter(|&i| c.samples / c.m[i] >= 10).collect();
    if usable.len() < 3 {
        return Err(CalibError::TooFewSamples { what: "Allan curve points", needed: 3, got: usable.len() });
    }
    if usable.iter().all(|&i| c.adev[i] <= 0.0) {
        return Err(CalibError::Degenerate {
            view: None,
            reason: "the Allan deviation is zero (a constant signal)".into(),
        });
    }
    let slopes = log_slopes(c);
    let closest = |target: f64| {
        usable
            .iter()
            .copied()
            .min_by(|&a, &b| (slopes[a] - target).abs().total_cmp(&(slopes[b] - target).abs()))
            .unwrap_or(usable[0])
    };
    let iw = closest(-0.5);
    let random_walk = c.adev[iw] * c.tau[iw].sqrt();
    let imin = usable.iter().copied().min_by(|&a, &b| c.adev[a].total_cmp(&c.adev[b])).unwrap_or(usable[0]);
    let bias_instability = c.adev[imin] / BIAS_INSTABILITY_FACTOR;
    let ik = closest(0.5);
    let rate_random_walk = (slopes[ik] > 0.25).then(|| c.adev[ik] * (3.0 / c.tau[ik]).sqrt());
    let (fit_random_walk, fit_bias_instability, fit_rate_random_walk) = fit_model(c);
    Ok(NoiseCoefficients {
        random_walk,
        bias_instability,
        tau_min_s: c.tau[imin],
        rate_random_walk,
        fit_random_walk,
        fit_bias_instability,
        fit_rate_random_walk,
    })
}

/// Non-negative weighted least squares of `σ² = a/τ + b + c·τ` over every
/// point, each weighted by its relative uncertainty `≈ 1/√(N/m)`; the
/// seven active sets are tried and the best feasible one kept.
fn fit_model(c: &AllanCurve) -> (f64, f64, f64) {
    let rows: Vec<([f64; 3], f64)> = c
        .tau
        .iter()
        .zip(&c.adev)
        .zip(&c.m)
        .filter(|((_, a), _)| **a > 0.0)
        .map(|((t, a), m)| {
            let v = a * a;
            let dof = (c.samples as f64 / *m as f64 - 1.0).max(1.0);
            let w = dof.sqrt() / v;
            ([w / t, w, w * t], w * v)
        })
        .collect();
    let mut best = (f64::INFINITY, [0.0; 3]);
    for mask in 1u8..8 {
        let idx: Vec<usize> = (0..3).filter(|j| mask & (1 << j) != 0).collect();
        let k = idx.len();
        let mut ata = rhvm_core::nalgebra::DMatrix::<f64>::zeros(k, k);
        let mut atb = rhvm_core::nalgebra::DVector::<f64>::zeros(k);
        for (a, b) in &rows {
            for (p, &jp) in idx.iter().enumerate() {
                atb[p] += a[jp] * b;
                for (q, &jq) in idx.iter().enumerate() {
                    ata[(p, q)] += a[jp] * a[jq];
                }
            }
        }
        let Some(sol) = ata.cholesky().map(|ch| ch.solve(&atb)) else { continue };
        if sol.iter().any(|v| *v < 0.0) {
            continue;
        }
        let mut x = [0.0; 3];
        for (p, &j) in idx.iter().enumerate() {
            x[j] = sol[p];
        }
        let cost: f64 = rows.iter().map(|(a, b)| (a[0] * x[0] + a[1] * x[1] + a[2] * x[2] - b).powi(2)).sum();
        if cost < best.0 {
            best = (cost, x);
        }
    }
    let x = best.1;
    let flicker = 2.0 * std::f64::consts::LN_2 / std::f64::consts::PI;
    (x[0].sqrt(), (x[1] / flicker).sqrt(), (3.0 * x[2]).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{SeedableRng, rngs::StdRng};
    use rand_distr::{Distribution, StandardNormal};

    fn white_plus_rrw(seed: u64, n: usize, rate: f64, white: f64, rrw: f64) -> Vec<f64> {
        let mut rng = StdRng::seed_from_u64(seed);
        let dt = 1.0 / rate;
        let mut b = 0.0;
        (0..n)
            .map(|_| {
                let e1: f64 = StandardNormal.sample(&mut rng);
                let e2: f64 = StandardNormal.sample(&mut rng);
                b += rrw * dt.sqrt() * e2;
                white * rate.sqrt() * e1 + b
            })
            .collect()
    }

    #[test]
    fn white_noise_has_minus_half_slope() {
        let y = white_plus_rrw(3, 20_000, 100.0, 0.01, 0.0);
        let c = overlapping_allan_deviation(&y, 100.0, &AllanParams::default()).unwrap();
        for (t, a) in c.tau.iter().zip(&c.adev).take(15) {
            let expect = 0.01 / t.sqrt();
            assert!((a / expect - 1.0).abs() < 0.1, "τ {t}: {a} vs {expect}");
        }
    }

    /// Brute-force reference: the overlapping Allan variance from cluster
    /// averages, straight from the definition.
    #[test]
    fn matches_cluster_average_definition() {
        let y = white_plus_rrw(5, 600, 10.0, 0.3, 0.05);
        let c = overlapping_allan_deviation(&y, 10.0, &AllanParams { points_per_decade: 20, max_tau_fraction: 0.3 })
            .unwrap();
        for (&m, a) in c.m.iter().zip(&c.adev) {
            let avg = |k: usize| y[k..k + m].iter().sum::<f64>() / m as f64;
            let terms = y.len() + 1 - 2 * m;
            let s: f64 = (0..terms).map(|k| (avg(k + m) - avg(k)).powi(2)).sum();
            let reference = (s / (2.0 * terms as f64)).sqrt();
            assert!((a - reference).abs() < 1e-9 * reference.max(1e-12), "m {m}: {a} vs {reference}");
        }
    }

    /// Done-when: white noise plus a bias random walk, both coefficients
    /// within 10 %, over 5 seeds. The bias instability read from the floor
    /// matches the minimum of the exact curve `√(N²/τ + K²τ/3)`.
    #[test]
    fn recovers_white_and_rate_random_walk_within_ten_percent() {
        let (white, rrw, rate) = (2e-3, 1e-3, 10.0);
        for seed in 0..5 {
            let y = white_plus_rrw(40 + seed, 400_000, rate, white, rrw);
            let c = overlapping_allan_deviation(&y, rate, &AllanParams::default()).unwrap();
            let k = noise_coefficients(&c).unwrap();
            let rel = |a: f64, b: f64| (a / b - 1.0).abs();
            assert!(rel(k.random_walk, white) < 0.1, "seed {seed}: N {} vs {white}", k.random_walk);
            assert!(rel(k.fit_random_walk, white) < 0.1, "seed {seed}: fit N {}", k.fit_random_walk);
            assert!(rel(k.fit_rate_random_walk, rrw) < 0.1, "seed {seed}: fit K {} vs {rrw}", k.fit_rate_random_walk);
            eprintln!(
                "seed {seed}: N {:.4e} fitN {:.4e} K {:?} fitK {:.4e} B {:.4e} fitB {:.3e}",
                k.random_walk,
                k.fit_random_walk,
                k.rate_random_walk,
                k.fit_rate_random_walk,
                k.bias_instability,
                k.fit_bias_instability
            );
            let kg = k.rate_random_walk.unwrap();
            assert!(rel(kg, rrw) < 0.1, "seed {seed}: slope K {kg} vs {rrw}");
            let sigma_min = (2.0 * white * rrw / 3f64.sqrt()).sqrt();
            assert!(
                rel(k.bias_instability, sigma_min / BIAS_INSTABILITY_FACTOR) < 0.1,
                "seed {seed}: B {}",
                k.bias_instability
            );
        }
    }

    #[test]
    fn bad_input_is_typed() {
        let p = AllanParams::default();
        assert!(matches!(overlapping_allan_deviation(&[1.0; 4], 10.0, &p), Err(CalibError::TooFewSamples { .. })));
        let mut y = vec![0.0; 100];
        y[17] = f64::NAN;
        assert!(matches!(overlapping_allan_deviation(&y, 10.0, &p), Err(CalibError::NonFinite { view: Some(17), .. })));
        assert!(matches!(overlapping_allan_deviation(&[0.0; 100], 0.0, &p), Err(CalibError::InvalidParameter { .. })));
        let c = overlapping_allan_deviation(&[0.0; 100], 10.0, &p).unwrap();
        assert!(matches!(noise_coefficients(&c), Err(CalibError::Degenerate { .. })));
    }
}
