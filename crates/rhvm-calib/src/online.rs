//! Online calibration from the horizon and the IMU (thesis §3.4,
//! eqs. 3.23–3.27).
//!
//! The horizon is the vanishing line `l` of the sea plane, whose normal is
//! the vertical. With image points `p = K·d` and the vertical `g` in the
//! camera frame, every horizon direction satisfies `gᵀK⁻¹p = 0`, so
//! `l ∝ K⁻ᵀg`, i.e. **`Kᵀl ∝ g`** (eq. 3.24 in its correct form; the text's
//! `v_Lᵀ K v_c = 0` is garbled). An IMU of known `q_CB` gives the vertical
//! `ṽ_c = R_CB v_B` (eq. 3.25), so each horizon observation constrains `K`:
//!
//! - **Closed form** ([`intrinsics_closed_form`]): `(Kᵀl) × ṽ_c = 0` is
//!   linear in `r = (f_x, f_y, c_x, c_y)` (two independent equations per
//!   observation); stacking them for `N ≥ 4` observations and solving by
//!   SVD least squares gives `r` directly.
//! - **Maximum likelihood** ([`intrinsics_ml`]): minimise
//!   `Σ‖ṽ_c,k − v_c(r)_k‖²` over `r > 0` (the objective after eq. 3.26),
//!   where `v_c(r)` is the vertical the horizon implies under `K(r)`
//!   ([`camera_vertical_from_horizon`]). Positivity is kept by solving for
//!   `ln r` with the crate's Levenberg–Marquardt.
//! - **Constrained** ([`intrinsics_constrained_ml`]): `f = f_x = f_y` and
//!   the principal point fixed at the image centre: one parameter.
//! - **Online spatio-temporal** ([`spatio_temporal_online`]): with `K`
//!   known, the reverse problem: the delay by cross-correlation of the
//!   tilt magnitudes (§3.3.3), `q_CB` by Horn (eq. 3.21) on the
//!   delay-compensated pairs, then both refined jointly by minimising
//!   `Σ‖q_CB ⊛ v_B(t_k + τ) ⊛ q_CB* − v_c,k‖²` (the objective after
//!   eq. 3.27).
//!
//! The visible horizon lies a small dip `δ` below the vanishing line (for a
//! camera `h` metres up, `δ ≈ √(2h/R)`); with `dip_rad = δ` the verticals
//! are computed exactly for the horizon cone (`ĝ·r̂ = sin δ` for the rays
//! through both end points). The closed form ignores the dip.
//!
//! ```
//! use rhvm_calib::online::{PinholeParams, camera_vertical_from_horizon};
//! use rhvm_core::Horizon;
//! // A level camera sees a level horizon through its principal point, and
//! // its vertical is straight down the image.
//! let k = PinholeParams { fx: 2000.0, fy: 2000.0, cx: 639.5, cy: 359.5 };
//! let h = Horizon::new(359.5, 359.5, 1280)?;
//! let v = camera_vertical_from_horizon(&k, &h, 0.0)?;
//! assert!((v.y - 1.0).abs() < 1e-12);
//! # Ok::<(), rhvm_calib::CalibError>(())
//! ```

use crate::error::CalibError;
use crate::horn::horn_rotation;
use crate::lm::{LeastSquaresProblem, LmOptions, levenberg_marquardt};
use crate::temporal::{OrientationStream, TemporalParams, estimate_delays, repair_stream, tilt_orientations};
use rhvm_core::nalgebra::{DMatrix, DVector, UnitQuaternion, Vector3};
use rhvm_core::{CameraIntrinsics, Horizon};
use rhvm_fusion::interp::{QuaternionTrack, SplineBasis};

/// The four pin-hole parameters `r = (f_x, f_y, c_x, c_y)` of eq. 3.26,
/// pixels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinholeParams {
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
}

impl PinholeParams {
    /// The parameters of intrinsics (distortion ignored).
    #[must_use]
    pub fn from_intrinsics(k: &CameraIntrinsics) -> Self {
        Self { fx: k.fx, fy: k.fy, cx: k.cx, cy: k.cy }
    }

    /// As `[f_x, f_y, c_x, c_y]`.
    #[must_use]
    pub fn to_array(&self) -> [f64; 4] {
        [self.fx, self.fy, self.cx, self.cy]
    }

    /// From `[f_x, f_y, c_x, c_y]`.
    #[must_use]
    pub fn from_array(r: [f64; 4]) -> Self {
        Self { fx: r[0], fy: r[1], cx: r[2], cy: r[3] }
    }

    /// Intrinsics for an image of `width × height`.
    ///
    /// # Errors
    /// The validation errors of [`CameraIntrinsics::new`].
    pub fn to_intrinsics(&self, width: u32, height: u32) -> Result<CameraIntrinsics, CalibError> {
        Ok(CameraIntrinsics::new(self.fx, self.fy, self.cx, self.cy, width, height)?)
    }

    /// The largest relative error of any parameter against `truth`.
    #[must_use]
    pub fn max_relative_error(&self, truth: &Self) -> f64 {
        self.relative_errors(truth).into_iter().fold(0.0, f64::max)
    }

    /// `|r̂_i − r_i| / r_i` for each parameter.
    #[must_use]
    pub fn relative_errors(&self, truth: &Self) -> [f64; 4] {
        let (a, b) = (self.to_array(), truth.to_array());
        [0, 1, 2, 3].map(|i| ((a[i] - b[i]) / b[i]).abs())
    }

    fn valid(&self) -> bool {
        self.to_array().iter().all(|v| v.is_finite() && *v > 0.0)
    }
}

fn ray(k: &PinholeParams, x: f64, y: f64) -> Vector3<f64> {
    Vector3::new((x - k.cx) / k.fx, (y - k.cy) / k.fy, 1.0).normalize()
}

/// The camera's down direction implied by a horizon under `K` (eq. 3.24):
/// the normal of the plane through the optical centre and the horizon, on
/// the sea side (assumes the sky is above the line in the image, i.e. roll
/// within ±90°). With `dip > 0`, the vertical that puts both end rays at
/// depression `dip` (the horizon cone).
///
/// # Errors
/// [`CalibError::NonFinite`] for a NaN parameter, [`CalibError::Degenerate`]
/// for non-positive focal lengths or an impossible dip.
pub fn camera_vertical_from_horizon(k: &PinholeParams, h: &Horizon, dip: f64) -> Result<Vector3<f64>, CalibError> {
    if !(k.to_array().iter().all(|v| v.is_finite()) && h.y_left.is_finite() && h.y_right.is_finite() && dip.is_finite())
    {
        return Err(CalibError::NonFinite { what: "intrinsics, horizon or dip", view: None });
    }
    if k.fx <= 0.0 || k.fy <= 0.0 {
        return Err(CalibError::Degenerate { view: None, reason: "focal lengths must be positive".into() });
    }
    let r1 = ray(k, 0.0, h.y_left);
    let r2 = ray(k, h.x_right(), h.y_right);
    let n = r1.cross(&r2).normalize();
    if dip == 0.0 {
        return Ok(n);
    }
    let m = (r1 + r2).normalize();
    let beta = dip.sin() / m.dot(&r1);
    if beta.abs() >= 1.0 {
        return Err(CalibError::Degenerate {
            view: None,
            reason: format!("dip {dip} rad is impossible for this view"),
        });
    }
    Ok(n * (1.0 - beta * beta).sqrt() + m * beta)
}

fn check_pairs(horizons: &[Horizon], verticals: &[Vector3<f64>], needed: usize) -> Result<(), CalibError> {
    if horizons.len() != verticals.len() || horizons.len() < needed {
        return Err(CalibError::TooFewSamples {
            what: "horizon observations with IMU verticals",
            needed,
            got: horizons.len().min(verticals.len()),
        });
    }
    for (i, (h, v)) in horizons.iter().zip(verticals).enumerate() {
        if !(h.y_left.is_finite() && h.y_right.is_finite() && v.iter().all(|c| c.is_finite())) {
            return Err(CalibError::NonFinite { what: "horizon or vertical", view: Some(i) });
        }
        if v.norm() < 1e-12 {
            return Err(CalibError::Degenerate { view: Some(i), reason: "zero vertical".into() });
        }
    }
    Ok(())
}

/// The closed-form least-squares `K` from `N ≥ 4` horizons and the IMU's
/// camera-frame verticals `ṽ_c = R_CB v_B` (eq. 3.25): the SVD solution of
/// the stacked linear equations `(Kᵀl) × ṽ_c = 0` (see the module docs).
///
/// # Errors
/// [`CalibError::TooFewSamples`] for fewer than four observations,
/// [`CalibError::NonFinite`] naming the observation, and
/// [`CalibError::Degenerate`] when the motion does not constrain all four
/// parameters (for example no roll, or no pitch, at all).
pub fn intrinsics_closed_form(horizons: &[Horizon], verticals: &[Vector3<f64>]) -> Result<PinholeParams, CalibError> {
    check_pairs(horizons, verticals, 4)?;
    let n = horizons.len();
    let mut a = DMatrix::<f64>::zeros(3 * n, 4);
    let mut b = DVector::<f64>::zeros(3 * n);
    for (k, (h, v)) in horizons.iter().zip(verticals).enumerate() {
        let p1 = Vector3::new(0.0, h.y_left, 1.0);
        let p2 = Vector3::new(h.x_right(), h.y_right, 1.0);
        let l = p1.cross(&p2).normalize();
        let g = v.normalize();
        let (l1, l2, l3) = (l.x, l.y, l.z);
        let r = 3 * k;
        // u = Kᵀl = (fx l1, fy l2, cx l1 + cy l2 + l3); u × g = 0.
        a[(r, 1)] = l2 * g.z;
        a[(r, 2)] = -l1 * g.y;
        a[(r, 3)] = -l2 * g.y;
        b[r] = l3 * g.y;
        a[(r + 1, 0)] = -l1 * g.z;
        a[(r + 1, 2)] = l1 * g.x;
        a[(r + 1, 3)] = l2 * g.x;
        b[r + 1] = -l3 * g.x;
        a[(r + 2, 0)] = l1 * g.y;
        a[(r + 2, 1)] = -l2 * g.x;
    }
    // Equilibrate the columns before the SVD.
    let scale: Vec<f64> = (0..4).map(|j| a.column(j).norm().max(1e-300)).collect();
    for (j, s) in scale.iter().enumerate() {
        a.column_mut(j).scale_mut(1.0 / s);
    }
    let svd = a.svd(true, true);
    let sv = &svd.singular_values;
    let (smax, smin) = (sv.max(), sv.min());
    if smin.is_nan() || smin <= 1e-9 * smax {
        return Err(CalibError::Degenerate {
            view: None,
            reason: format!(
                "the horizon motion does not constrain all of fx, fy, cx, cy (condition {:.1e}): the camera must both roll and pitch",
                smax / smin.max(1e-300)
            ),
        });
    }
    let x = svd
        .solve(&b, 1e-15 * smax)
        .map_err(|e| CalibError::Degenerate { view: None, reason: format!("least squares: {e}") })?;
    Ok(PinholeParams { fx: x[0] / scale[0], fy: x[1] / scale[1], cx: x[2] / scale[2], cy: x[3] / scale[3] })
}

/// The result of a maximum-likelihood solve.
#[derive(Debug, Clone, PartialEq)]
pub struct MlEstimate {
    /// The estimate.
    pub params: PinholeParams,
    /// RMS of the vertical residual `‖ṽ_c − v_c(r)‖` per observation,
    /// radians (small-angle).
    pub rms_rad: f64,
    /// LM iterations.
    pub iterations: usize,
    /// One-sigma standard errors of `(f_x, f_y, c_x, c_y)` from the final
    /// Jacobian (zero for fixed parameters), if computable.
    pub std_errors: Option<[f64; 4]>,
}

/// Which parameters the ML solve varies.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Model {
    Full,
    /// f = fx = fy; principal point fixed.
    Constrained {
        cx: f64,
        cy: f64,
    },
}

struct IntrinsicsProblem<'a> {
    horizons: &'a [Horizon],
    verticals: Vec<Vector3<f64>>,
    dip: f64,
    model: Model,
}

impl IntrinsicsProblem<'_> {
    fn params(&self, x: &DVector<f64>) -> PinholeParams {
        match self.model {
            Model::Full => PinholeParams { fx: x[0].exp(), fy: x[1].exp(), cx: x[2].exp(), cy: x[3].exp() },
            Model::Constrained { cx, cy } => PinholeParams { fx: x[0].exp(), fy: x[0].exp(), cx, cy },
        }
    }
}

impl LeastSquaresProblem for IntrinsicsProblem<'_> {
    fn num_residuals(&self) -> usize {
        3 * self.horizons.len()
    }

    fn residuals(&self, x: &DVector<f64>, r: &mut DVector<f64>) -> crate::Result<()> {
        let k = self.params(x);
        for (i, (h, v)) in self.horizons.iter().zip(&self.verticals).enumerate() {
            let vc = camera_vertical_from_horizon(&k, h, self.dip)?;
            let d = v - vc;
            r[3 * i] = d.x;
            r[3 * i + 1] = d.y;
            r[3 * i + 2] = d.z;
        }
        Ok(())
    }
}

fn solve_ml(problem: &IntrinsicsProblem<'_>, x0: DVector<f64>, lm: &LmOptions) -> Result<MlEstimate, CalibError> {
    let rep = levenberg_marquardt(problem, x0, lm)?;
    if !rep.termination.converged() {
        return Err(CalibError::NoConvergence { what: "online intrinsics", iterations: rep.iterations });
    }
    let params = problem.params(&rep.x);
    let n = problem.horizons.len().max(1) as f64;
    let rms_rad = (2.0 * rep.cost / n).sqrt();
    let std_errors = rep.std_errors().ok().map(|s| match problem.model {
        Model::Full => [s[0] * params.fx, s[1] * params.fy, s[2] * params.cx, s[3] * params.cy],
        Model::Constrained { .. } => [s[0] * params.fx, s[0] * params.fy, 0.0, 0.0],
    });
    Ok(MlEstimate { params, rms_rad, iterations: rep.iterations, std_errors })
}

fn unit_verticals(verticals: &[Vector3<f64>]) -> Vec<Vector3<f64>> {
    verticals.iter().map(Vector3::normalize).collect()
}

/// Maximum-likelihood `K` (the objective after eq. 3.26) from an initial
/// estimate (normally [`intrinsics_closed_form`]), with all four
/// parameters kept positive.
///
/// # Errors
/// As [`intrinsics_closed_form`], plus [`CalibError::InvalidParameter`]
/// for a non-positive initial estimate and [`CalibError::NoConvergence`].
pub fn intrinsics_ml(
    horizons: &[Horizon],
    verticals: &[Vector3<f64>],
    initial: &PinholeParams,
    dip: f64,
    lm: &LmOptions,
) -> Result<MlEstimate, CalibError> {
    check_pairs(horizons, verticals, 4)?;
    if !initial.valid() {
        return Err(CalibError::InvalidParameter {
            name: "initial",
            reason: format!("every parameter must be positive, got {:?}", initial.to_array()),
        });
    }
    let problem = IntrinsicsProblem { horizons, verticals: unit_verticals(verticals), dip, model: Model::Full };
    let x0 = DVector::from_iterator(4, initial.to_array().iter().map(|v| v.ln()));
    solve_ml(&problem, x0, lm)
}

/// The constrained maximum-likelihood variant: `f = f_x = f_y`, the
/// principal point fixed at `principal` (normally the image centre
/// `((w − 1)/2, (h − 1)/2)` in this workspace's pixel convention).
///
/// # Errors
/// As [`intrinsics_ml`] (at least one observation is needed).
pub fn intrinsics_constrained_ml(
    horizons: &[Horizon],
    verticals: &[Vector3<f64>],
    principal: (f64, f64),
    f0: f64,
    dip: f64,
    lm: &LmOptions,
) -> Result<MlEstimate, CalibError> {
    check_pairs(horizons, verticals, 1)?;
    if !(f0.is_finite() && f0 > 0.0) {
        return Err(CalibError::InvalidParameter { name: "f0", reason: format!("must be positive, got {f0}") });
    }
    let model = Model::Constrained { cx: principal.0, cy: principal.1 };
    let problem = IntrinsicsProblem { horizons, verticals: unit_verticals(verticals), dip, model };
    solve_ml(&problem, DVector::from_element(1, f0.ln()), lm)
}

/// Parameters of [`calibrate_online`] and [`spatio_temporal_online`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OnlineParams {
    /// Dip of the visible horizon below the vanishing line, radians
    /// (0: the horizon is taken as the vanishing line, as in the thesis's
    /// simulation).
    pub dip_rad: f64,
    /// The Levenberg–Marquardt options.
    pub lm: LmOptions,
    /// The temporal calibration (spatio-temporal variant only).
    pub temporal: TemporalParams,
}

impl Default for OnlineParams {
    fn default() -> Self {
        Self { dip_rad: 0.0, lm: LmOptions::default(), temporal: TemporalParams::default() }
    }
}

/// All three online estimates of `K`.
#[derive(Debug, Clone, PartialEq)]
pub struct OnlineCalibration {
    /// The closed form, or why it failed.
    pub closed_form: Result<PinholeParams, CalibError>,
    /// Maximum likelihood, started from the closed form when that is
    /// positive, else from the constrained solution.
    pub ml: MlEstimate,
    /// Whether `ml` started from the closed form.
    pub ml_from_closed_form: bool,
    /// The constrained maximum likelihood (`f_x = f_y`, centred principal
    /// point).
    pub constrained: MlEstimate,
}

/// The closed form, the ML refinement and the constrained variant for a
/// `width × height` camera.
///
/// # Errors
/// As [`intrinsics_ml`]; a failed closed form is reported in the result,
/// not as an error.
pub fn calibrate_online(
    horizons: &[Horizon],
    verticals: &[Vector3<f64>],
    width: u32,
    height: u32,
    params: &OnlineParams,
) -> Result<OnlineCalibration, CalibError> {
    check_pairs(horizons, verticals, 4)?;
    let closed_form = intrinsics_closed_form(horizons, verticals);
    let centre = (0.5 * (f64::from(width) - 1.0), 0.5 * (f64::from(height) - 1.0));
    let f0 = match &closed_form {
        Ok(c) if c.valid() => 0.5 * (c.fx + c.fy),
        _ => f64::from(width.max(2)),
    };
    let constrained = intrinsics_constrained_ml(horizons, verticals, centre, f0, params.dip_rad, &params.lm)?;
    let (init, from_cf) = match &closed_form {
        Ok(c) if c.valid() => (*c, true),
        _ => {
            (PinholeParams { fx: constrained.params.fx, fy: constrained.params.fy, cx: centre.0, cy: centre.1 }, false)
        }
    };
    let ml = match intrinsics_ml(horizons, verticals, &init, params.dip_rad, &params.lm) {
        Ok(m) => m,
        // A wild closed form can leave LM in a poor basin: retry from the
        // constrained solution.
        Err(_) if from_cf => {
            let init =
                PinholeParams { fx: constrained.params.fx, fy: constrained.params.fy, cx: centre.0, cy: centre.1 };
            intrinsics_ml(horizons, verticals, &init, params.dip_rad, &params.lm)?
        }
        Err(e) => return Err(e),
    };
    Ok(OnlineCalibration { closed_form, ml, ml_from_closed_form: from_cf, constrained })
}

/// The result of [`spatio_temporal_online`].
#[derive(Debug, Clone, PartialEq)]
pub struct SpatioTemporal {
    /// `q_CB` after the joint refinement.
    pub q_cb: UnitQuaternion<f64>,
    /// The time by which the IMU's stamps lag the camera's for the same
    /// motion, seconds.
    pub delay_s: f64,
    /// `q_CB` from Horn on the cross-correlation delay (before refinement).
    pub q_cb_horn: UnitQuaternion<f64>,
    /// The delay before the joint refinement (from cross-correlation, or
    /// as given), seconds.
    pub delay_xcorr_s: f64,
    /// RMS angle between the aligned IMU verticals and the camera's, rad.
    pub residual_rad: f64,
    /// Camera frames used.
    pub pairs: usize,
}

/// The IMU verticals of a repaired stream as a track: `v(t) = q(t)·v̄`.
struct VerticalTrack {
    track: QuaternionTrack,
    mean: Vector3<f64>,
}

impl VerticalTrack {
    fn at(&self, t: f64) -> Option<Vector3<f64>> {
        self.track.spline_at(t, SplineBasis::CatmullRom).ok().map(|q| q * self.mean)
    }
}

struct SpatioTemporalProblem<'a> {
    cam_times: &'a [f64],
    cam_verticals: &'a [Vector3<f64>],
    imu: &'a VerticalTrack,
    q0: UnitQuaternion<f64>,
}

impl LeastSquaresProblem for SpatioTemporalProblem<'_> {
    fn num_residuals(&self) -> usize {
        3 * self.cam_times.len()
    }

    fn residuals(&self, x: &DVector<f64>, r: &mut DVector<f64>) -> crate::Result<()> {
        let q = UnitQuaternion::from_scaled_axis(Vector3::new(x[0], x[1], x[2])) * self.q0;
        for (i, (t, vc)) in self.cam_times.iter().zip(self.cam_verticals).enumerate() {
            let vb = self.imu.at(t + x[3]).ok_or(CalibError::Degenerate {
                view: Some(i),
                reason: "delay moves the frame off the IMU log".into(),
            })?;
            let d = q * vb - vc;
            r[3 * i] = d.x;
            r[3 * i + 1] = d.y;
            r[3 * i + 2] = d.z;
        }
        Ok(())
    }
}

/// Online spatio-temporal calibration given `K`: the IMU's delay and
/// `q_CB` from horizons (camera) and IMU verticals (for example
/// [`crate::horn::vertical_from_accel`] of each accelerometer sample), both
/// stamped at retrieval. See the module docs for the steps.
///
/// # Errors
/// [`CalibError::TooFewSamples`] for mismatched or short inputs, the
/// timestamp and correlation errors of [`crate::temporal`], the errors of
/// [`horn_rotation`], and [`CalibError::NoConvergence`].
pub fn spatio_temporal_online(
    k: &PinholeParams,
    cam_times: &[f64],
    horizons: &[Horizon],
    imu_times: &[f64],
    imu_verticals: &[Vector3<f64>],
    params: &OnlineParams,
) -> Result<SpatioTemporal, CalibError> {
    if cam_times.len() != horizons.len() || cam_times.len() < 8 {
        return Err(CalibError::TooFewSamples {
            what: "timed horizons",
            needed: 8,
            got: cam_times.len().min(horizons.len()),
        });
    }
    let cam_v = horizons
        .iter()
        .enumerate()
        .map(|(i, h)| camera_vertical_from_horizon(k, h, params.dip_rad).map_err(|e| e.with_view(i)))
        .collect::<Result<Vec<_>, _>>()?;
    spatio_temporal_from_verticals(cam_times, &cam_v, imu_times, imu_verticals, None, params)
}

/// The spatio-temporal calibration from timed camera verticals (from the
/// horizon, or `R_CP·ŷ` of a hanging pattern) and IMU verticals. With
/// `initial_delay_s = None` the delay is first found by cross-correlating
/// the tilt magnitudes; otherwise (for example from full pattern-pose and
/// gyro rotations with [`estimate_delays`]) that delay starts the
/// refinement. `dip_rad` of `params` is not used here.
///
/// # Errors
/// As [`spatio_temporal_online`].
pub fn spatio_temporal_from_verticals(
    cam_times: &[f64],
    cam_v: &[Vector3<f64>],
    imu_times: &[f64],
    imu_verticals: &[Vector3<f64>],
    initial_delay_s: Option<f64>,
    params: &OnlineParams,
) -> Result<SpatioTemporal, CalibError> {
    if cam_times.len() != cam_v.len() || cam_times.len() < 8 {
        return Err(CalibError::TooFewSamples {
            what: "timed camera verticals",
            needed: 8,
            got: cam_times.len().min(cam_v.len()),
        });
    }
    if imu_times.len() != imu_verticals.len() || imu_times.len() < 8 {
        return Err(CalibError::TooFewSamples {
            what: "timed IMU verticals",
            needed: 8,
            got: imu_times.len().min(imu_verticals.len()),
        });
    }
    let cam = OrientationStream {
        name: "camera".into(),
        times: cam_times.to_vec(),
        orientations: tilt_orientations(cam_v)?,
        seq: None,
    };
    let imu_q = tilt_orientations(imu_verticals)?;
    let imu_mean = crate::horn::mean_direction(imu_verticals)?;
    let imu = OrientationStream { name: "imu".into(), times: imu_times.to_vec(), orientations: imu_q, seq: None };
    let delay_xcorr_s = match initial_delay_s {
        Some(d) => d,
        None => estimate_delays(&[cam.clone(), imu.clone()], &params.temporal)?.delay_between(0, 1),
    };
    let cam_r = repair_stream(&cam, &params.temporal.repair)?;
    let imu_r = repair_stream(&imu, &params.temporal.repair)?;
    let track = VerticalTrack {
        track: QuaternionTrack::new(imu_r.times.clone(), imu_r.orientations.clone())
            .map_err(|e| CalibError::Degenerate { view: None, reason: format!("IMU track: {e}") })?,
        mean: imu_mean,
    };
    // Frames whose IMU time stays inside the log for delays ±0.5 s around
    // the estimate.
    let (lo, hi) = (imu_r.times[0] + 0.5, imu_r.times[imu_r.times.len() - 1] - 0.5);
    let cam_mean = crate::horn::mean_direction(cam_v)?;
    let mut ct = Vec::new();
    let mut cv = Vec::new();
    for (t, q) in cam_r.times.iter().zip(&cam_r.orientations) {
        let ti = t + delay_xcorr_s;
        if ti >= lo && ti <= hi {
            ct.push(*t);
            // The camera vertical is q·v̄_c (tilt orientations).
            cv.push(q * cam_mean);
        }
    }
    if ct.len() < 8 {
        return Err(CalibError::TooFewSamples {
            what: "camera frames overlapping the IMU log",
            needed: 8,
            got: ct.len(),
        });
    }
    let imu_at: Vec<Vector3<f64>> = ct.iter().map(|t| track.at(t + delay_xcorr_s).unwrap_or(imu_mean)).collect();
    let horn = horn_rotation(&imu_at, &cv)?;
    let problem = SpatioTemporalProblem { cam_times: &ct, cam_verticals: &cv, imu: &track, q0: horn.q_cb };
    let x0 = DVector::from_vec(vec![0.0, 0.0, 0.0, delay_xcorr_s]);
    let rep = levenberg_marquardt(&problem, x0, &params.lm)?;
    if !rep.termination.converged() {
        return Err(CalibError::NoConvergence {
            what: "online spatio-temporal calibration",
            iterations: rep.iterations,
        });
    }
    let q_cb = UnitQuaternion::from_scaled_axis(Vector3::new(rep.x[0], rep.x[1], rep.x[2])) * horn.q_cb;
    let q_cb = if q_cb.w < 0.0 { UnitQuaternion::new_unchecked(-q_cb.into_inner()) } else { q_cb };
    let residual_rad = (2.0 * rep.cost / ct.len() as f64).sqrt();
    Ok(SpatioTemporal { q_cb, delay_s: rep.x[3], q_cb_horn: horn.q_cb, delay_xcorr_s, residual_rad, pairs: ct.len() })
}

/// Synthetic horizons for a `K`, attitudes and noise: the vanishing line of
/// each attitude (dip 0) with independent Gaussian noise of `sigma_px` on
/// both end rows, keeping only frames whose horizon centre is in the image.
/// Returns the horizons and the true camera verticals. Used by the
/// `online_calibration` study and the tests; `gauss` supplies N(0, 1)
/// draws.
///
/// # Errors
/// [`CalibError::Core`] for bad intrinsics.
pub fn synthetic_horizons(
    k: &CameraIntrinsics,
    attitudes: &[rhvm_core::Attitude],
    sigma_px: f64,
    mut gauss: impl FnMut() -> f64,
) -> Result<(Vec<Horizon>, Vec<Vector3<f64>>), CalibError> {
    k.validate()?;
    let p = PinholeParams::from_intrinsics(k);
    let mut hs = Vec::with_capacity(attitudes.len());
    let mut vs = Vec::with_capacity(attitudes.len());
    let xr = f64::from(k.width) - 1.0;
    for a in attitudes {
        let g = a.down_in_camera();
        // Points (x, y) with gᵀK⁻¹(x, y, 1) = 0.
        let row = |x: f64| {
            let u = (x - p.cx) / p.fx;
            -(g.x * u + g.z) / g.y * p.fy + p.cy
        };
        if g.y <= 1e-9 {
            continue;
        }
        let (yl, yr) = (row(0.0), row(xr));
        let yc = 0.5 * (yl + yr);
        if !(0.0..=f64::from(k.height) - 1.0).contains(&yc) {
            continue;
        }
        hs.push(Horizon::new(yl + sigma_px * gauss(), yr + sigma_px * gauss(), k.width)?);
        vs.push(g);
    }
    Ok((hs, vs))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rhvm_core::Attitude;
    use rhvm_sim::geometry::EarthModel;
    use rhvm_sim::geometry::horizon_geometry;
    use rhvm_sim::imu::{ImuConfig, ImuSimulator};
    use rhvm_sim::motion::{Channel, MotionConfig, MountConfig, Sinusoid, camera_state};
    use rhvm_sim::noise::SplitMix64;

    fn thesis_k(zoom: f64) -> CameraIntrinsics {
        CameraIntrinsics::new(2000.0 * zoom, 2000.0 * zoom, 640.0, 360.0, 1280, 720).unwrap()
    }

    /// The thesis's motion: 15° at 0.2 Hz about Z (roll), 5° at 0.5 Hz
    /// about X (pitch), 25 fps for 30 s.
    fn thesis_attitudes() -> Vec<Attitude> {
        (0..750)
            .map(|i| {
                let t = f64::from(i) / 25.0;
                Attitude {
                    roll: 15f64.to_radians() * (std::f64::consts::TAU * 0.2 * t).sin(),
                    pitch: 5f64.to_radians() * (std::f64::consts::TAU * 0.5 * t).sin(),
                    yaw: 0.0,
                }
            })
            .collect()
    }

    #[test]
    fn vertical_from_horizon_inverts_the_projection() {
        let k = thesis_k(1.0);
        let att = Attitude { roll: 0.2, pitch: -0.05, yaw: 0.3 };
        let (h, v) = synthetic_horizons(&k, &[att], 0.0, || 0.0).unwrap();
        let got = camera_vertical_from_horizon(&PinholeParams::from_intrinsics(&k), &h[0], 0.0).unwrap();
        assert!((got - v[0]).norm() < 1e-12);
        // The simulator's exact horizon, with the dip of a 20 m camera.
        let earth = EarthModel::default();
        let geo = horizon_geometry(&k, &att, &earth, 20.0).unwrap().unwrap();
        let dip = earth.dip(20.0).unwrap();
        let got = camera_vertical_from_horizon(&PinholeParams::from_intrinsics(&k), &geo.line, dip).unwrap();
        assert!(got.angle(&att.down_in_camera()) < 1e-9, "{}", got.angle(&att.down_in_camera()));
    }

    #[test]
    fn closed_form_is_exact_without_noise() {
        let k = thesis_k(1.0);
        let (h, v) = synthetic_horizons(&k, &thesis_attitudes(), 0.0, || 0.0).unwrap();
        let cf = intrinsics_closed_form(&h, &v).unwrap();
        assert!(cf.max_relative_error(&PinholeParams::from_intrinsics(&k)) < 1e-6, "{cf:?}");
    }

    /// Done-when (reduced for CI): σ = 10 px, 10 trials at zoom 1 and 3 at
    /// zoom 2 (the example runs 100 per noise level and 10 per zoom): the
    /// ML relative error of every parameter is ≤ 2 % in every trial.
    #[test]
    fn ml_within_two_percent_at_ten_pixels() {
        let att = thesis_attitudes();
        let mut rng = SplitMix64::new(2024);
        for (zoom, trials) in [(1.0, 10), (2.0, 3)] {
            let k = thesis_k(zoom);
            let truth = PinholeParams::from_intrinsics(&k);
            let mut worst_ml: f64 = 0.0;
            let mut worst_cf: f64 = 0.0;
            for _ in 0..trials {
                let (h, v) = synthetic_horizons(&k, &att, 10.0, || rng.gauss()).unwrap();
                let c = calibrate_online(&h, &v, 1280, 720, &OnlineParams::default()).unwrap();
                worst_ml = worst_ml.max(c.ml.params.max_relative_error(&truth));
                if let Ok(cf) = &c.closed_form {
                    worst_cf = worst_cf.max(cf.max_relative_error(&truth));
                }
                assert!(c.constrained.params.fx > 0.0);
            }
            eprintln!(
                "zoom {zoom}: worst ML relative error {:.3} %, closed form {:.3} %",
                worst_ml * 100.0,
                worst_cf * 100.0
            );
            assert!(worst_ml <= 0.02, "zoom {zoom}: {worst_ml}");
        }
    }

    #[test]
    fn degenerate_and_bad_input() {
        let k = thesis_k(1.0);
        // Pitch only, no roll: fx and cx are not observable.
        let att: Vec<Attitude> =
            (0..100).map(|i| Attitude { roll: 0.0, pitch: 0.05 * (f64::from(i) * 0.1).sin(), yaw: 0.0 }).collect();
        let (h, v) = synthetic_horizons(&k, &att, 0.0, || 0.0).unwrap();
        assert!(matches!(intrinsics_closed_form(&h, &v), Err(CalibError::Degenerate { .. })));
        assert!(matches!(intrinsics_closed_form(&h[..3], &v[..3]), Err(CalibError::TooFewSamples { .. })));
        let mut v2 = v.clone();
        v2[5] = Vector3::new(f64::NAN, 1.0, 0.0);
        assert!(matches!(intrinsics_closed_form(&h, &v2), Err(CalibError::NonFinite { view: Some(5), .. })));
        let bad = PinholeParams { fx: -1.0, fy: 1.0, cx: 1.0, cy: 1.0 };
        assert!(matches!(
            intrinsics_ml(&h, &v, &bad, 0.0, &LmOptions::default()),
            Err(CalibError::InvalidParameter { .. })
        ));
    }

    fn sine(amp_deg: f64, hz: f64) -> Channel {
        Channel {
            sinusoids: vec![Sinusoid { amplitude: amp_deg.to_radians(), period_s: 1.0 / hz, phase_rad: 0.0 }],
            ..Channel::default()
        }
    }

    /// Done-when: online spatio-temporal on the simulator (thesis motion,
    /// 30 s, camera 20 m up with the true dip, horizons with σ = 2 px,
    /// IMU at 50 Hz with the default q_CB = 122° and a 92.795 ms delay,
    /// jitter, jams and lost packets): q_CB within 1°, delay within 5 ms.
    #[test]
    fn spatio_temporal_recovers_q_cb_and_delay() {
        let k = thesis_k(1.0);
        let mount = MountConfig::default();
        let motion = MotionConfig { roll: sine(15.0, 0.2), pitch: sine(5.0, 0.5), ..MotionConfig::default() };
        let earth = EarthModel::default();
        let dip = earth.dip(mount.height_m).unwrap();
        let mut rng = SplitMix64::new(77);
        let mut cam_t = Vec::new();
        let mut hs = Vec::new();
        for i in 0..750 {
            let t = f64::from(i) / 25.0;
            let st = camera_state(&mount, &motion, t);
            let Some(geo) = horizon_geometry(&k, &st.attitude, &earth, st.height_m).unwrap() else { continue };
            hs.push(
                Horizon::new(geo.line.y_left + 2.0 * rng.gauss(), geo.line.y_right + 2.0 * rng.gauss(), 1280).unwrap(),
            );
            cam_t.push(t);
        }
        let cfg = ImuConfig::default();
        let truth_q = UnitQuaternion::from_rotation_matrix(&cfg.r_cb());
        let mut sim = ImuSimulator::new(cfg, mount, motion).unwrap();
        let samples = sim.samples(30.0).unwrap();
        let imu_t: Vec<f64> = samples.iter().map(|s| s.t_retrieved).collect();
        let imu_v: Vec<Vector3<f64>> =
            samples.iter().map(|s| crate::horn::vertical_from_accel(s.accel).unwrap()).collect();
        let params = OnlineParams { dip_rad: dip, ..OnlineParams::default() };
        let r =
            spatio_temporal_online(&PinholeParams::from_intrinsics(&k), &cam_t, &hs, &imu_t, &imu_v, &params).unwrap();
        let err_deg = r.q_cb.angle_to(&truth_q).to_degrees();
        eprintln!(
            "spatio-temporal: q_CB error {err_deg:.3}° (Horn {:.3}°), delay {:.3} ms (xcorr {:.3} ms), residual {:.3}°",
            r.q_cb_horn.angle_to(&truth_q).to_degrees(),
            r.delay_s * 1e3,
            r.delay_xcorr_s * 1e3,
            r.residual_rad.to_degrees()
        );
        assert!(err_deg < 1.0, "{err_deg}");
        assert!((r.delay_s - 0.092_795).abs() < 0.005, "{}", r.delay_s);
    }
}
