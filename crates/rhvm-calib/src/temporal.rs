//! Temporal calibration of n sensors by cross-correlating their rotation
//! magnitudes (thesis §3.3.3, after Mair et al. and Kim, Kim & Shin).
//!
//! 1. **Intervals and jams.** Each stream's retrieval stamps are repaired
//!    by [`rhvm_sensors::repair_timestamps`]: the interval is the mean of
//!    the differences (the median was unsuitable), jitter is removed by a
//!    line fit, samples held up in a data jam are put back in their slots
//!    when no packet was lost and dropped otherwise.
//! 2. **Rotation magnitude.** Each sensor's orientations (camera from the
//!    pattern pose or the horizon, IMU from the integrated gyro or the
//!    AHRS) become the one-dimensional signal `m(t) = ∠(q̄⁻¹ ⊛ q(t))`, the
//!    angle of the rotation from the stream's mean orientation `q̄`. It does
//!    not depend on the frame the orientations are expressed in, so the
//!    relative pose of the sensors is not needed.
//! 3. **Upsampling.** All streams are resampled on one grid of interval
//!    `dT` (the reference's interval unless set) by cubic quaternion-spline
//!    interpolation (Kim–Kim–Shin, Catmull–Rom basis, from `rhvm-fusion`).
//! 4. **Cross-correlation.** The reference is the stream with the lowest
//!    sample interval; each other stream is correlated against it (n − 1
//!    pairs, not nC2) over lags within `±max_lag`, by the Pearson
//!    coefficient over the overlap of the two signals.
//! 5. **Sub-sample delay.** A parabola through the peak and its two
//!    neighbours places the maximum between grid points.
//!
//! The delay of stream k is the time by which its stamps lag the
//! reference's for the same motion: `m_k(t) = m_ref(t − d_k)`.
//!
//! ```
//! use rhvm_calib::temporal::{parabolic_peak, cross_correlation_delay};
//! // A parabola's vertex is found exactly.
//! assert!((parabolic_peak(1.0, 3.0, 2.0) - (1.0 / 6.0)).abs() < 1e-12);
//! // A signal delayed by 3.4 samples.
//! let f = |t: f64| (0.3 * t).sin() + 0.5 * (0.11 * t).cos();
//! let a: Vec<f64> = (0..400).map(|i| f(f64::from(i))).collect();
//! let b: Vec<f64> = (0..400).map(|i| f(f64::from(i) - 3.4)).collect();
//! let (d, peak) = cross_correlation_delay(&a, &b, 1.0, 20, 100)?;
//! assert!((d - 3.4).abs() < 0.01 && peak > 0.99);
//! # Ok::<(), rhvm_calib::CalibError>(())
//! ```

pub mod logs;

use crate::error::CalibError;
use rhvm_core::nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rhvm_fusion::interp::{QuaternionTrack, SplineBasis};
use rhvm_fusion::quat::quaternion_from_rotation_vector;
use rhvm_sensors::{RepairParams, RepairReport, repair_timestamps};

/// Parameters of [`estimate_delays`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TemporalParams {
    /// Timestamp repair (jitter and jams).
    pub repair: RepairParams,
    /// The common fine interval `dT`, seconds; `None` for the reference
    /// stream's interval (the thesis's choice).
    pub fine_interval_s: Option<f64>,
    /// The largest delay searched, either way, seconds. Default 1 s.
    pub max_lag_s: f64,
    /// The spline basis of the upsampling. Default Catmull–Rom
    /// (interpolating).
    pub basis: SplineBasis,
    /// The rotation-magnitude signal. Default [`MagnitudeSignal::Windowed`]
    /// over ±0.2 s.
    pub signal: MagnitudeSignal,
}

/// Which rotation-magnitude signal is correlated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MagnitudeSignal {
    /// `∠(q̄⁻¹ ⊛ q(t))`: the rotation from the stream's mean orientation.
    /// Gyro integration drift (angle random walk) leaks into it and biases
    /// the delay by about a millisecond over a minute of a consumer IMU.
    FromMean,
    /// `∠(q(t − h)⁻¹ ⊛ q(t + h))`: the rotation over a short window of
    /// half-width `h` seconds, a smoothed rate magnitude. Drift only
    /// accumulates over `2h`, and pose noise is averaged.
    Windowed {
        /// Half-width `h`, seconds.
        half_window_s: f64,
    },
}

impl Default for TemporalParams {
    fn default() -> Self {
        Self {
            repair: RepairParams::default(),
            fine_interval_s: None,
            max_lag_s: 1.0,
            basis: SplineBasis::CatmullRom,
            signal: MagnitudeSignal::Windowed { half_window_s: 0.2 },
        }
    }
}

impl TemporalParams {
    /// Checks the ranges.
    ///
    /// # Errors
    /// [`CalibError::InvalidParameter`].
    pub fn validate(&self) -> Result<(), CalibError> {
        self.repair.validate().map_err(|e| CalibError::InvalidParameter { name: "repair", reason: e.to_string() })?;
        if let Some(dt) = self.fine_interval_s
            && !(dt.is_finite() && dt > 0.0)
        {
            return Err(CalibError::InvalidParameter {
                name: "fine_interval_s",
                reason: format!("must be positive, got {dt}"),
            });
        }
        if let MagnitudeSignal::Windowed { half_window_s } = self.signal
            && !(half_window_s.is_finite() && half_window_s > 0.0)
        {
            return Err(CalibError::InvalidParameter {
                name: "half_window_s",
                reason: format!("must be positive, got {half_window_s}"),
            });
        }
        if !(self.max_lag_s.is_finite() && self.max_lag_s > 0.0) {
            return Err(CalibError::InvalidParameter {
                name: "max_lag_s",
                reason: format!("must be positive, got {}", self.max_lag_s),
            });
        }
        Ok(())
    }
}

/// One sensor's orientations, stamped at retrieval.
#[derive(Debug, Clone, PartialEq)]
pub struct OrientationStream {
    /// The sensor's name (for reports and errors).
    pub name: String,
    /// Retrieval times, seconds (non-decreasing).
    pub times: Vec<f64>,
    /// Orientations, in any fixed frame of the sensor's choosing.
    pub orientations: Vec<UnitQuaternion<f64>>,
    /// Packet counters, if the device sends them.
    pub seq: Option<Vec<u64>>,
}

/// A stream after timestamp repair.
#[derive(Debug, Clone, PartialEq)]
pub struct RepairedStream {
    /// Repaired times of the kept samples, seconds.
    pub times: Vec<f64>,
    /// Their orientations.
    pub orientations: Vec<UnitQuaternion<f64>>,
    /// What the repair did.
    pub report: RepairReport,
}

/// Repairs a stream's stamps (step 1 of the module docs).
///
/// # Errors
/// [`CalibError::TooFewSamples`] for mismatched lengths or fewer than four
/// samples, and [`CalibError::Timestamps`] naming the stream when the
/// repair fails (NaN or decreasing stamps).
pub fn repair_stream(s: &OrientationStream, params: &RepairParams) -> Result<RepairedStream, CalibError> {
    if s.times.len() != s.orientations.len() || s.times.len() < 4 {
        return Err(CalibError::TooFewSamples {
            what: "samples in a stream (one orientation per time)",
            needed: 4,
            got: s.times.len().min(s.orientations.len()),
        });
    }
    let r = repair_timestamps(&s.times, s.seq.as_deref(), params)
        .map_err(|e| CalibError::Timestamps { stream: s.name.clone(), reason: e.to_string() })?;
    let orientations = r.kept.iter().map(|&i| s.orientations[i]).collect();
    Ok(RepairedStream { times: r.times, orientations, report: r.report })
}

/// Body orientations `q_{B₀B}(t)` from gyroscope rates (rad/s, body frame)
/// at `times`, by the midpoint rule `q_{k+1} = q_k ⊛ Exp(½(ω_k + ω_{k+1})·Δt)`,
/// which has no half-sample lag. Use repaired times.
///
/// # Errors
/// [`CalibError::TooFewSamples`] for mismatched lengths or fewer than two
/// samples, [`CalibError::NonFinite`] naming the sample, and
/// [`CalibError::Timestamps`] for a decreasing time.
pub fn orientations_from_gyro(times: &[f64], gyro: &[[f64; 3]]) -> Result<Vec<UnitQuaternion<f64>>, CalibError> {
    if times.len() != gyro.len() || times.len() < 2 {
        return Err(CalibError::TooFewSamples {
            what: "gyro samples (one per time)",
            needed: 2,
            got: times.len().min(gyro.len()),
        });
    }
    let mut out = Vec::with_capacity(times.len());
    let mut q = UnitQuaternion::identity();
    out.push(q);
    for k in 1..times.len() {
        let dt = times[k] - times[k - 1];
        let w0 = Vector3::from(gyro[k - 1]);
        let w1 = Vector3::from(gyro[k]);
        if !(dt.is_finite() && w0.iter().chain(w1.iter()).all(|v| v.is_finite())) {
            return Err(CalibError::NonFinite { what: "gyro sample or time", view: Some(k) });
        }
        if dt < 0.0 {
            return Err(CalibError::Timestamps {
                stream: "gyro".into(),
                reason: format!("sample {k} at {} s precedes sample {} at {} s", times[k], k - 1, times[k - 1]),
            });
        }
        q *= quaternion_from_rotation_vector(&((w0 + w1) * (0.5 * dt)));
        out.push(q);
    }
    Ok(out)
}

/// Orientations from vertical directions alone (for a camera that sees
/// only the horizon): the shortest rotation taking the mean vertical to
/// each vertical. Its angle is the tilt from the mean, a frame-free rotation
/// magnitude.
///
/// # Errors
/// [`CalibError::TooFewViews`] / [`CalibError::NonFinite`] /
/// [`CalibError::Degenerate`] from [`crate::horn::mean_direction`].
pub fn tilt_orientations(verticals: &[Vector3<f64>]) -> Result<Vec<UnitQuaternion<f64>>, CalibError> {
    let mean = crate::horn::mean_direction(verticals)?;
    Ok(verticals
        .iter()
        .map(|v| UnitQuaternion::rotation_between(&mean, v).unwrap_or_else(UnitQuaternion::identity))
        .collect())
}

/// The rotation-magnitude signal `∠(q̄⁻¹ ⊛ q)` of orientations, with `q̄`
/// their chordal (eigenvector) mean. Radians in `[0, π]`.
///
/// # Errors
/// [`CalibError::TooFewSamples`] for an empty list and
/// [`CalibError::Degenerate`] if the mean is not unique.
pub fn rotation_magnitude(q: &[UnitQuaternion<f64>]) -> Result<Vec<f64>, CalibError> {
    if q.is_empty() {
        return Err(CalibError::TooFewSamples { what: "orientations", needed: 1, got: 0 });
    }
    let w = vec![1.0; q.len()];
    let mean = rhvm_fusion::average::weighted_average(q, &w)
        .map_err(|e| CalibError::Degenerate { view: None, reason: format!("mean orientation: {e}") })?;
    let inv = mean.inverse();
    Ok(q.iter().map(|x| (inv * x).angle()).collect())
}

/// The windowed rotation magnitude `∠(q_{i−h}⁻¹ ⊛ q_{i+h})` of evenly
/// sampled orientations (NaN within `h` samples of either end).
#[must_use]
pub fn windowed_rotation_magnitude(q: &[UnitQuaternion<f64>], h: usize) -> Vec<f64> {
    (0..q.len())
        .map(|i| if i >= h && i + h < q.len() { (q[i - h].inverse() * q[i + h]).angle() } else { f64::NAN })
        .collect()
}

/// The vertex of the parabola through `(−1, a)`, `(0, b)`, `(1, c)`, as an
/// offset from the middle point in `(−1, 1)` (zero for a flat top).
#[must_use]
pub fn parabolic_peak(a: f64, b: f64, c: f64) -> f64 {
    let den = a - 2.0 * b + c;
    if den.abs() < 1e-300 { 0.0 } else { (0.5 * (a - c) / den).clamp(-1.0, 1.0) }
}

/// Pearson correlation of `a[i]` and `b[i + lag]` over the fixed window
/// `i ∈ window` (the same reference samples for every lag, so that the
/// edges do not bias the peak).
fn pearson_at(a: &[f64], b: &[f64], window: &[usize], lag: isize) -> Option<f64> {
    let (mut sa, mut sb, mut saa, mut sbb, mut sab) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for &i in window {
        let x = a[i];
        let y = b[(i as isize + lag) as usize];
        sa += x;
        sb += y;
        saa += x * x;
        sbb += y * y;
        sab += x * y;
    }
    let nf = window.len() as f64;
    let cov = sab - sa * sb / nf;
    let va = saa - sa * sa / nf;
    let vb = sbb - sb * sb / nf;
    let den = (va * vb).sqrt();
    (den > 1e-12 * (saa + sbb).max(1e-300)).then(|| cov / den)
}

/// The delay of `other` behind `reference` (both sampled every `dt` s on
/// the same grid, `other[i + L] ≈ reference[i]` for a delay `L·dt`; NaN
/// marks missing samples), by the peak of the Pearson cross-correlation
/// over lags `|L| ≤ max_lag`, refined by [`parabolic_peak`]. The
/// correlation uses the same reference samples at every lag: those for
/// which `other` exists at all lags, at least `min_overlap` of them. Returns the delay in seconds and the peak
/// value. Cost `O(n·max_lag)`.
///
/// # Errors
/// [`CalibError::TooFewSamples`] if no lag has enough overlap,
/// [`CalibError::Degenerate`] for a flat signal or a peak at the edge of
/// the search window (the true delay may lie beyond it).
pub fn cross_correlation_delay(
    reference: &[f64],
    other: &[f64],
    dt: f64,
    max_lag: usize,
    min_overlap: usize,
) -> Result<(f64, f64), CalibError> {
    let ml = max_lag as isize;
    // The reference samples for which `other` exists at every lag.
    let window: Vec<usize> = (0..reference.len())
        .filter(|&i| {
            reference[i].is_finite()
                && (-ml..=ml).all(|l| {
                    let j = i as isize + l;
                    j >= 0 && (j as usize) < other.len() && other[j as usize].is_finite()
                })
        })
        .collect();
    if window.len() < min_overlap.max(3) {
        return Err(CalibError::TooFewSamples {
            what: "overlapping samples for cross-correlation (shorten max_lag_s or record longer)",
            needed: min_overlap.max(3),
            got: window.len(),
        });
    }
    let corr: Vec<Option<f64>> = (-ml..=ml).map(|lag| pearson_at(reference, other, &window, lag)).collect();
    let Some((ibest, cbest)) =
        corr.iter().enumerate().filter_map(|(i, c)| c.map(|c| (i, c))).max_by(|a, b| a.1.total_cmp(&b.1))
    else {
        return Err(CalibError::Degenerate {
            view: None,
            reason: "a rotation-magnitude signal is flat (no motion)".into(),
        });
    };
    let (Some(Some(cm)), Some(Some(cp))) = (ibest.checked_sub(1).map(|i| corr[i]), corr.get(ibest + 1).copied()) else {
        return Err(CalibError::Degenerate {
            view: None,
            reason: format!(
                "the correlation peak is at the edge of the ±{:.3} s search window: raise max_lag_s",
                max_lag as f64 * dt
            ),
        });
    };
    let lag = (ibest as isize - ml) as f64 + parabolic_peak(cm, cbest, cp);
    Ok((lag * dt, cbest))
}

/// The delay of one stream.
#[derive(Debug, Clone, PartialEq)]
pub struct DelayEstimate {
    /// The stream's name.
    pub name: String,
    /// The time by which this stream's stamps lag the reference's, seconds
    /// (zero for the reference itself).
    pub delay_s: f64,
    /// The peak cross-correlation (1 for the reference).
    pub peak_correlation: f64,
    /// The stream's repaired sample interval, seconds.
    pub interval_s: f64,
    /// What the timestamp repair did.
    pub repair: RepairReport,
}

/// The result of [`estimate_delays`].
#[derive(Debug, Clone, PartialEq)]
pub struct TemporalCalibration {
    /// Index of the reference stream (the lowest sample interval).
    pub reference: usize,
    /// The common fine interval `dT`, seconds.
    pub fine_interval_s: f64,
    /// One estimate per input stream, in input order.
    pub estimates: Vec<DelayEstimate>,
    /// Start time of the common grid, seconds.
    pub grid_start_s: f64,
    /// Each stream's upsampled rotation-magnitude signal (radians) and the
    /// grid index of its first sample: sample `j` is at
    /// `grid_start_s + (offset + j)·dT`.
    pub signals: Vec<(usize, Vec<f64>)>,
}

impl TemporalCalibration {
    /// The delay of stream `b` behind stream `a`, seconds.
    ///
    /// # Panics
    /// If `a` or `b` is not a stream index (a programmer error).
    #[must_use]
    pub fn delay_between(&self, a: usize, b: usize) -> f64 {
        self.estimates[b].delay_s - self.estimates[a].delay_s
    }
}

/// Upsamples a repaired stream on the grid `t0 + i·dt` and returns the
/// first grid index inside it and the orientations.
fn upsample(
    s: &RepairedStream,
    t0: f64,
    dt: f64,
    basis: SplineBasis,
) -> Result<(usize, Vec<UnitQuaternion<f64>>), CalibError> {
    let track = QuaternionTrack::new(s.times.clone(), s.orientations.clone())
        .map_err(|e| CalibError::Degenerate { view: None, reason: format!("orientation track: {e}") })?;
    let (first, last) = (s.times[0], s.times[s.times.len() - 1]);
    let i0 = ((first - t0) / dt - 1e-9).ceil().max(0.0) as usize;
    let i1 = ((last - t0) / dt + 1e-9).floor() as usize;
    let mut out = Vec::with_capacity(i1.saturating_sub(i0) + 1);
    for i in i0..=i1 {
        let t = (t0 + i as f64 * dt).clamp(first, last);
        out.push(
            track
                .spline_at(t, basis)
                .map_err(|e| CalibError::Degenerate { view: None, reason: format!("interpolation: {e}") })?,
        );
    }
    Ok((i0, out))
}

/// Estimates the delays of n ≥ 2 streams against the one with the lowest
/// sample interval (the module docs give the steps).
///
/// # Errors
/// [`CalibError::TooFewSamples`] for fewer than two streams (or too little
/// overlap), the errors of [`repair_stream`] and [`cross_correlation_delay`]
/// (a flat signal, a delay beyond `max_lag_s`), and
/// [`CalibError::InvalidParameter`] for bad parameters.
pub fn estimate_delays(
    streams: &[OrientationStream],
    params: &TemporalParams,
) -> Result<TemporalCalibration, CalibError> {
    params.validate()?;
    if streams.len() < 2 {
        return Err(CalibError::TooFewSamples { what: "sensor streams", needed: 2, got: streams.len() });
    }
    let repaired = streams.iter().map(|s| repair_stream(s, &params.repair)).collect::<Result<Vec<_>, _>>()?;
    let reference = (0..repaired.len())
        .min_by(|&a, &b| repaired[a].report.interval.total_cmp(&repaired[b].report.interval))
        .unwrap_or(0);
    let dt = params.fine_interval_s.unwrap_or(repaired[reference].report.interval);
    let t0 = repaired.iter().map(|s| s.times[0]).fold(f64::INFINITY, f64::min);
    let mut signals = Vec::with_capacity(repaired.len());
    for s in &repaired {
        let (i0, q) = upsample(s, t0, dt, params.basis)?;
        let sig = match params.signal {
            MagnitudeSignal::FromMean => rotation_magnitude(&q)?,
            MagnitudeSignal::Windowed { half_window_s } => {
                windowed_rotation_magnitude(&q, ((half_window_s / dt).round() as usize).max(1))
            }
        };
        signals.push((i0, sig));
    }
    let max_lag = (params.max_lag_s / dt).ceil() as usize;
    let (ref_off, ref_sig) = &signals[reference];
    let ref_full = on_grid(*ref_off, ref_sig);
    let mut estimates = Vec::with_capacity(streams.len());
    for (k, (s, r)) in streams.iter().zip(&repaired).enumerate() {
        let (delay_s, peak_correlation) = if k == reference {
            (0.0, 1.0)
        } else {
            let (off, sig) = &signals[k];
            let min_overlap = ref_sig.len().min(sig.len()) / 3;
            cross_correlation_delay(&ref_full, &on_grid(*off, sig), dt, max_lag, min_overlap)?
        };
        estimates.push(DelayEstimate {
            name: s.name.clone(),
            delay_s,
            peak_correlation,
            interval_s: r.report.interval,
            repair: r.report,
        });
    }
    Ok(TemporalCalibration { reference, fine_interval_s: dt, estimates, grid_start_s: t0, signals })
}

/// A signal placed on the common grid from index 0, NaN before its start.
fn on_grid(offset: usize, sig: &[f64]) -> Vec<f64> {
    let mut v = vec![f64::NAN; offset];
    v.extend_from_slice(sig);
    v
}

/// A unit quaternion from `(w, x, y, z)` that must already be of unit norm
/// within `tol`.
///
/// # Errors
/// [`CalibError::NonFinite`] or [`CalibError::InvalidParameter`].
pub fn unit_quaternion_wxyz(q: [f64; 4], tol: f64) -> Result<UnitQuaternion<f64>, CalibError> {
    if !q.iter().all(|v| v.is_finite()) {
        return Err(CalibError::NonFinite { what: "quaternion", view: None });
    }
    let n = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    if (n - 1.0).abs() > tol {
        return Err(CalibError::InvalidParameter { name: "quaternion", reason: format!("norm {n:.6} is not 1") });
    }
    Ok(UnitQuaternion::from_quaternion(Quaternion::new(q[0], q[1], q[2], q[3])))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rhvm_core::attitude::quaternion_from_attitude;
    use rhvm_sim::imu::{ImuConfig, ImuSimulator, Retrieval};
    use rhvm_sim::motion::{Channel, MotionConfig, MountConfig, Sinusoid, camera_state};
    use rhvm_sim::noise::SplitMix64;

    fn sine(amp_deg: f64, hz: f64, phase: f64) -> Channel {
        Channel {
            sinusoids: vec![Sinusoid { amplitude: amp_deg.to_radians(), period_s: 1.0 / hz, phase_rad: phase }],
            ..Channel::default()
        }
    }

    fn motion() -> MotionConfig {
        MotionConfig {
            roll: sine(10.0, 0.25, 0.0),
            pitch: sine(5.0, 0.4, 1.0),
            yaw: sine(8.0, 0.15, 2.0),
            ..MotionConfig::default()
        }
    }

    /// Camera orientations at 25 fps (pattern-pose noise 0.05°), stamped
    /// with half-normal jitter and two data jams.
    fn camera_stream(jitter: f64, jams: bool, seconds: f64) -> OrientationStream {
        let mount = MountConfig::default();
        let m = motion();
        let mut rng = SplitMix64::new(99);
        let n = (seconds * 25.0) as usize;
        let mut times = Vec::with_capacity(n);
        let mut orientations = Vec::with_capacity(n);
        for k in 0..n {
            let t = k as f64 / 25.0;
            let st = camera_state(&mount, &m, t);
            let noise = Vector3::new(rng.gauss(), rng.gauss(), rng.gauss()) * 0.05f64.to_radians();
            orientations.push(quaternion_from_attitude(&st.attitude) * UnitQuaternion::from_scaled_axis(noise));
            let mut ts = t + jitter * rng.gauss().abs();
            // Jams: frames measured in [10, 10.3) s and [31, 31.4) s are
            // released together at the end.
            if jams {
                for (a, b) in [(10.0, 10.3), (31.0, 31.4)] {
                    if t >= a && t < b {
                        ts = b + 1e-5 * (t - a) * 25.0;
                    }
                }
            }
            times.push(ts);
        }
        OrientationStream { name: "camera".into(), times, orientations, seq: None }
    }

    fn imu_stream(retrieval: Retrieval, seconds: f64) -> OrientationStream {
        let cfg = ImuConfig { seed: 5, retrieval, ..ImuConfig::default() };
        let mut sim = ImuSimulator::new(cfg, MountConfig::default(), motion()).unwrap();
        let samples = sim.samples(seconds).unwrap();
        let t: Vec<f64> = samples.iter().map(|s| s.t_retrieved).collect();
        let gyro: Vec<[f64; 3]> = samples.iter().map(|s| s.gyro).collect();
        // As from a log: repair first, then integrate over the repaired times.
        let rep = repair_timestamps(&t, None, &RepairParams::default()).unwrap();
        let g: Vec<[f64; 3]> = rep.kept.iter().map(|&i| gyro[i]).collect();
        let q = orientations_from_gyro(&rep.times, &g).unwrap();
        OrientationStream { name: "imu".into(), times: rep.times, orientations: q, seq: None }
    }

    /// Done-when: 92.795 ms between a 25 fps camera and a 50 Hz IMU, within
    /// 1 ms, clean and with jitter (2 ms half-normal on both), jams and
    /// lost packets.
    #[test]
    fn recovers_the_thesis_delay_within_one_millisecond() {
        let clean = Retrieval {
            delay_s: 0.092_795,
            jitter_s: 0.0,
            jam_rate_hz: 0.0,
            jam_duration_s: 0.0,
            loss_probability: 0.0,
        };
        for (label, retrieval, cam_jitter, jams) in
            [("clean", clean, 0.0, false), ("jitter+jams", Retrieval::default(), 0.002, true)]
        {
            let cam = camera_stream(cam_jitter, jams, 60.0);
            let imu = imu_stream(retrieval, 60.0);
            let r = estimate_delays(&[cam, imu], &TemporalParams::default()).unwrap();
            assert_eq!(r.reference, 1, "the IMU has the lowest interval");
            let d = r.delay_between(0, 1);
            eprintln!(
                "{label}: IMU behind camera by {:.3} ms (peak {:.4}; camera jams repaired {}, IMU interval {:.4} ms)",
                d * 1e3,
                r.estimates[0].peak_correlation,
                r.estimates[0].repair.jam_repaired,
                r.estimates[1].interval_s * 1e3
            );
            assert!((d - 0.092_795).abs() < 1e-3, "{label}: {d}");
            if jams {
                assert!(r.estimates[0].repair.jam_repaired > 0);
            }
        }
    }

    #[test]
    fn gyro_integration_matches_a_constant_rate() {
        let times: Vec<f64> = (0..101).map(|i| f64::from(i) * 0.01).collect();
        let gyro = vec![[0.0, 0.5, 0.0]; 101];
        let q = orientations_from_gyro(&times, &gyro).unwrap();
        let expect = UnitQuaternion::from_scaled_axis(Vector3::new(0.0, 0.5, 0.0));
        assert!(q[100].angle_to(&expect) < 1e-12);
    }

    #[test]
    fn magnitude_is_frame_free() {
        let qs: Vec<UnitQuaternion<f64>> =
            (0..50).map(|i| UnitQuaternion::from_euler_angles(0.3 * (f64::from(i) * 0.2).sin(), 0.1, 0.2)).collect();
        let c = UnitQuaternion::from_euler_angles(1.0, -0.5, 2.0);
        let conj: Vec<_> = qs.iter().map(|q| c * q * c.inverse()).collect();
        let a = rotation_magnitude(&qs).unwrap();
        let b = rotation_magnitude(&conj).unwrap();
        for (x, y) in a.iter().zip(&b) {
            assert!((x - y).abs() < 1e-9);
        }
    }

    #[test]
    fn bad_streams_are_typed() {
        let one = OrientationStream {
            name: "a".into(),
            times: vec![0.0; 3],
            orientations: vec![UnitQuaternion::identity(); 3],
            seq: None,
        };
        assert!(matches!(
            estimate_delays(std::slice::from_ref(&one), &TemporalParams::default()),
            Err(CalibError::TooFewSamples { .. })
        ));
        let mut nan = camera_stream(0.0, false, 4.0);
        nan.times[7] = f64::NAN;
        let ok = camera_stream(0.0, false, 4.0);
        let e = estimate_delays(&[ok.clone(), nan], &TemporalParams::default()).unwrap_err();
        assert!(matches!(&e, CalibError::Timestamps { stream, .. } if stream == "camera"), "{e}");
        // No motion: a flat signal.
        let still = OrientationStream {
            name: "still".into(),
            times: (0..100).map(|i| f64::from(i) * 0.04).collect(),
            orientations: vec![UnitQuaternion::identity(); 100],
            seq: None,
        };
        assert!(estimate_delays(&[ok, still], &TemporalParams::default()).is_err());
        assert!(matches!(unit_quaternion_wxyz([1.0, 1.0, 0.0, 0.0], 1e-3), Err(CalibError::InvalidParameter { .. })));
    }
}
