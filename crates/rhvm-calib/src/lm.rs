//! A small, generic Levenberg–Marquardt solver for dense non-linear least
//! squares on `nalgebra`.
//!
//! Minimises `½‖r(x)‖²` for a residual function `r: ℝⁿ → ℝᵐ` (`m ≥ n`).
//! Implement [`LeastSquaresProblem`] (residuals, and optionally an
//! analytic Jacobian; the default is central finite differences), then call
//! [`levenberg_marquardt`]. The returned [`LmReport`] carries the solution,
//! the final residuals and Jacobian, and the parameter covariance
//! `σ²·(JᵀJ)⁻¹` with `σ² = ‖r‖²/(m − n)` ([`LmReport::covariance`],
//! [`LmReport::std_errors`]).
//!
//! The method is Moré's (1978) trust-region flavour of Levenberg–Marquardt:
//! each step solves `(JᵀJ + λ·D)·δ = −Jᵀr` by Cholesky, with `D` the running
//! maximum of `diag(JᵀJ)` (scale invariance), and `λ` updated by Nielsen's
//! rule (shrink by `max(1/3, 1 − (2ρ − 1)³)` on a good step, double-and-grow
//! on a rejected one). A trial point where the residuals cannot be evaluated
//! (an `Err`, or non-finite values: for example a point behind the camera)
//! is treated as a rejected step, not as a failure.
//!
//! ```
//! use rhvm_calib::lm::{levenberg_marquardt, LeastSquaresProblem, LmOptions};
//! use rhvm_core::nalgebra::DVector;
//!
//! /// Fit y = a·exp(b·t) to exact samples of a = 2, b = −0.5.
//! struct Exp { t: Vec<f64>, y: Vec<f64> }
//! impl LeastSquaresProblem for Exp {
//!     fn num_residuals(&self) -> usize { self.t.len() }
//!     fn residuals(&self, x: &DVector<f64>, r: &mut DVector<f64>) -> rhvm_calib::Result<()> {
//!         for (i, (t, y)) in self.t.iter().zip(&self.y).enumerate() {
//!             r[i] = x[0] * (x[1] * t).exp() - y;
//!         }
//!         Ok(())
//!     }
//! }
//! let t: Vec<f64> = (0..20).map(|i| f64::from(i) * 0.25).collect();
//! let y = t.iter().map(|t| 2.0 * (-0.5 * t).exp()).collect();
//! let rep = levenberg_marquardt(&Exp { t, y }, DVector::from_vec(vec![1.0, 0.0]), &LmOptions::default())?;
//! assert!((rep.x[0] - 2.0).abs() < 1e-8 && (rep.x[1] + 0.5).abs() < 1e-8);
//! # Ok::<(), rhvm_calib::CalibError>(())
//! ```

use crate::error::CalibError;
use rhvm_core::nalgebra::{DMatrix, DVector};

/// A dense non-linear least-squares problem `min ½‖r(x)‖²`.
///
/// The number of parameters is the length of the starting point given to
/// [`levenberg_marquardt`].
pub trait LeastSquaresProblem {
    /// The number of residuals `m` (fixed for the problem).
    fn num_residuals(&self) -> usize;

    /// Writes `r(x)` into `r` (length [`Self::num_residuals`]).
    ///
    /// # Errors
    /// Any error makes the point infeasible: at the starting point the solver
    /// returns it; at a trial point the step is rejected.
    fn residuals(&self, x: &DVector<f64>, r: &mut DVector<f64>) -> crate::Result<()>;

    /// Writes the Jacobian `∂r/∂x` (`m × n`) at `x` into `jac`; `r` holds
    /// `r(x)`. The default uses [`central_difference_jacobian`]; override it
    /// with an analytic or structure-aware Jacobian for speed.
    ///
    /// # Errors
    /// As [`Self::residuals`].
    fn jacobian(&self, x: &DVector<f64>, r: &DVector<f64>, jac: &mut DMatrix<f64>) -> crate::Result<()> {
        let _ = r;
        central_difference_jacobian(self, x, jac)
    }
}

/// The Jacobian of `problem` at `x` by central differences, with the step
/// `h_j = 1e-6·max(|x_j|, 1e-3)` for each parameter.
///
/// # Errors
/// Whatever [`LeastSquaresProblem::residuals`] returns at `x ± h`.
pub fn central_difference_jacobian<P: LeastSquaresProblem + ?Sized>(
    problem: &P,
    x: &DVector<f64>,
    jac: &mut DMatrix<f64>,
) -> crate::Result<()> {
    let m = problem.num_residuals();
    let n = x.len();
    if jac.nrows() != m || jac.ncols() != n {
        *jac = DMatrix::zeros(m, n);
    }
    let mut xp = x.clone();
    let mut rp = DVector::zeros(m);
    let mut rm = DVector::zeros(m);
    for j in 0..n {
        let h = 1e-6 * x[j].abs().max(1e-3);
        xp[j] = x[j] + h;
        problem.residuals(&xp, &mut rp)?;
        xp[j] = x[j] - h;
        problem.residuals(&xp, &mut rm)?;
        xp[j] = x[j];
        let inv = 0.5 / h;
        let mut col = jac.column_mut(j);
        for i in 0..m {
            col[i] = (rp[i] - rm[i]) * inv;
        }
    }
    Ok(())
}

/// Solver options. `Default` gives values that suit calibration problems.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LmOptions {
    /// Maximum number of outer iterations (Jacobian evaluations).
    pub max_iterations: usize,
    /// Stop when a successful step reduces the cost by less than this
    /// fraction of the cost.
    pub ftol: f64,
    /// Stop when the step is shorter than `xtol·(‖x‖ + xtol)`.
    pub xtol: f64,
    /// Stop when the gradient's largest component `|Jᵀr|∞` is below this.
    pub gtol: f64,
    /// Starting damping, relative to the largest diagonal of `JᵀJ`.
    pub initial_lambda: f64,
}

impl Default for LmOptions {
    fn default() -> Self {
        Self { max_iterations: 200, ftol: 1e-14, xtol: 1e-12, gtol: 1e-12, initial_lambda: 1e-3 }
    }
}

impl LmOptions {
    /// Checks the options.
    ///
    /// # Errors
    /// [`CalibError::InvalidParameter`] for a zero iteration count or a
    /// negative or non-finite tolerance.
    pub fn validate(&self) -> crate::Result<()> {
        if self.max_iterations == 0 {
            return Err(CalibError::InvalidParameter { name: "max_iterations", reason: "must be at least 1".into() });
        }
        for (name, v) in [("ftol", self.ftol), ("xtol", self.xtol), ("gtol", self.gtol)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(CalibError::InvalidParameter { name, reason: format!("{v} is not a tolerance ≥ 0") });
            }
        }
        if !(self.initial_lambda.is_finite() && self.initial_lambda > 0.0) {
            return Err(CalibError::InvalidParameter {
                name: "initial_lambda",
                reason: format!("{} is not a positive damping", self.initial_lambda),
            });
        }
        Ok(())
    }
}

/// Why the solver stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Termination {
    /// The cost is (numerically) zero.
    ZeroResidual,
    /// The relative cost reduction fell below `ftol`.
    SmallReduction,
    /// The step fell below `xtol`.
    SmallStep,
    /// The gradient fell below `gtol`.
    SmallGradient,
    /// The damping grew without finding a better point (converged as far
    /// as floating point allows).
    NoImprovement,
    /// `max_iterations` reached.
    MaxIterations,
}

impl Termination {
    /// Whether this counts as convergence (everything but
    /// [`Termination::MaxIterations`]).
    #[must_use]
    pub fn converged(self) -> bool {
        self != Self::MaxIterations
    }
}

/// The result of [`levenberg_marquardt`].
#[derive(Debug, Clone, PartialEq)]
pub struct LmReport {
    /// The solution.
    pub x: DVector<f64>,
    /// The residuals at the solution.
    pub residuals: DVector<f64>,
    /// The Jacobian at the solution (`m × n`).
    pub jacobian: DMatrix<f64>,
    /// `½‖r‖²` at the start.
    pub initial_cost: f64,
    /// `½‖r‖²` at the solution.
    pub cost: f64,
    /// Outer iterations made.
    pub iterations: usize,
    /// Why it stopped.
    pub termination: Termination,
}

impl LmReport {
    /// The root-mean-square residual `√(‖r‖²/m)`.
    #[must_use]
    pub fn rms(&self) -> f64 {
        let m = self.residuals.len().max(1);
        (2.0 * self.cost / m as f64).sqrt()
    }

    /// The parameter covariance `σ²·(JᵀJ)⁻¹` with `σ² = ‖r‖²/(m − n)`.
    ///
    /// # Errors
    /// [`CalibError::Degenerate`] if `m ≤ n` or `JᵀJ` is singular (a
    /// parameter the data do not determine).
    pub fn covariance(&self) -> crate::Result<DMatrix<f64>> {
        let (m, n) = self.jacobian.shape();
        if m <= n {
            return Err(CalibError::Degenerate {
                view: None,
                reason: format!("{m} residuals for {n} parameters: no redundancy for a covariance"),
            });
        }
        let jtj = self.jacobian.transpose() * &self.jacobian;
        let inv = jtj.cholesky().ok_or_else(|| CalibError::Degenerate {
            view: None,
            reason: "JᵀJ is singular: some parameter is not determined by the data".into(),
        })?;
        let s2 = 2.0 * self.cost / (m - n) as f64;
        Ok(inv.inverse() * s2)
    }

    /// One-sigma standard errors of the parameters (square roots of the
    /// diagonal of [`LmReport::covariance`]).
    ///
    /// # Errors
    /// As [`LmReport::covariance`].
    pub fn std_errors(&self) -> crate::Result<DVector<f64>> {
        Ok(self.covariance()?.diagonal().map(|v| v.max(0.0).sqrt()))
    }
}

fn eval<P: LeastSquaresProblem + ?Sized>(p: &P, x: &DVector<f64>, r: &mut DVector<f64>) -> Option<f64> {
    p.residuals(x, r).ok()?;
    let c = 0.5 * r.norm_squared();
    c.is_finite().then_some(c)
}

/// Minimises `½‖r(x)‖²` from `x0` by Levenberg–Marquardt.
///
/// # Errors
/// [`CalibError::InvalidParameter`] for bad options, an empty `x0`, fewer
/// residuals than parameters or a non-finite start;
/// [`CalibError::NonFinite`] if the residuals or the Jacobian at an
/// accepted point are not finite; whatever the problem returns at `x0`.
pub fn levenberg_marquardt<P: LeastSquaresProblem + ?Sized>(
    problem: &P,
    x0: DVector<f64>,
    opts: &LmOptions,
) -> crate::Result<LmReport> {
    opts.validate()?;
    let n = x0.len();
    let m = problem.num_residuals();
    if n == 0 {
        return Err(CalibError::InvalidParameter { name: "x0", reason: "no parameters to optimise".into() });
    }
    if m < n {
        return Err(CalibError::InvalidParameter {
            name: "x0",
            reason: format!("{m} residuals cannot determine {n} parameters"),
        });
    }
    if x0.iter().any(|v| !v.is_finite()) {
        return Err(CalibError::InvalidParameter { name: "x0", reason: "the starting point is not finite".into() });
    }
    let mut x = x0;
    let mut r = DVector::zeros(m);
    problem.residuals(&x, &mut r)?;
    let mut cost = 0.5 * r.norm_squared();
    if !cost.is_finite() {
        return Err(CalibError::NonFinite { what: "residuals at the starting point", view: None });
    }
    let initial_cost = cost;
    let mut jac = DMatrix::zeros(m, n);
    problem.jacobian(&x, &r, &mut jac)?;
    if jac.iter().any(|v| !v.is_finite()) {
        return Err(CalibError::NonFinite { what: "Jacobian", view: None });
    }
    let mut jtj = jac.tr_mul(&jac);
    let mut g = jac.tr_mul(&r);
    let mut scale = DVector::from_fn(n, |i, _| jtj[(i, i)].max(1e-300));
    let mut lambda = opts.initial_lambda;
    let mut nu = 2.0;
    let mut x_trial = x.clone();
    let mut r_trial = DVector::zeros(m);
    let mut termination = Termination::MaxIterations;
    let mut iterations = 0;
    'outer: while iterations < opts.max_iterations {
        iterations += 1;
        if cost == 0.0 {
            termination = Termination::ZeroResidual;
            break;
        }
        if g.amax() <= opts.gtol {
            termination = Termination::SmallGradient;
            break;
        }
        // Inner loop: grow λ until a step reduces the cost.
        loop {
            let mut a = jtj.clone();
            for i in 0..n {
                a[(i, i)] += lambda * scale[i];
            }
            let step = a.cholesky().map(|c| c.solve(&(-&g)));
            if let Some(delta) = step.filter(|d| d.iter().all(|v| v.is_finite())) {
                if delta.norm() <= opts.xtol * (x.norm() + opts.xtol) {
                    termination = Termination::SmallStep;
                    break 'outer;
                }
                x_trial.copy_from(&x);
                x_trial += &delta;
                if let Some(c_new) = eval(problem, &x_trial, &mut r_trial) {
                    // Predicted reduction of the quadratic model.
                    let pred = -(delta.dot(&g) + 0.5 * delta.dot(&(&jtj * &delta)));
                    let actual = cost - c_new;
                    let rho = if pred > 0.0 { actual / pred } else { -1.0 };
                    if actual > 0.0 && rho > 0.0 {
                        let small = actual <= opts.ftol * cost;
                        std::mem::swap(&mut x, &mut x_trial);
                        std::mem::swap(&mut r, &mut r_trial);
                        cost = c_new;
                        problem.jacobian(&x, &r, &mut jac)?;
                        if jac.iter().any(|v| !v.is_finite()) {
                            return Err(CalibError::NonFinite { what: "Jacobian", view: None });
                        }
                        jtj = jac.tr_mul(&jac);
                        g = jac.tr_mul(&r);
                        for i in 0..n {
                            scale[i] = scale[i].max(jtj[(i, i)]);
                        }
                        lambda *= (1.0 - (2.0 * rho - 1.0).powi(3)).max(1.0 / 3.0);
                        nu = 2.0;
                        if small {
                            termination = Termination::SmallReduction;
                            break 'outer;
                        }
                        break;
                    }
                }
            }
            lambda *= nu;
            nu *= 2.0;
            if !lambda.is_finite() || lambda > 1e32 {
                termination = Termination::NoImprovement;
                break 'outer;
            }
        }
    }
    Ok(LmReport { x, residuals: r, jacobian: jac, initial_cost, cost, iterations, termination })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Rosenbrock as least squares: r = (10(y − x²), 1 − x).
    struct Rosen;
    impl LeastSquaresProblem for Rosen {
        fn num_residuals(&self) -> usize {
            2
        }
        fn residuals(&self, x: &DVector<f64>, r: &mut DVector<f64>) -> crate::Result<()> {
            r[0] = 10.0 * (x[1] - x[0] * x[0]);
            r[1] = 1.0 - x[0];
            Ok(())
        }
    }

    #[test]
    fn rosenbrock_from_standard_start() {
        let rep = levenberg_marquardt(&Rosen, DVector::from_vec(vec![-1.2, 1.0]), &LmOptions::default()).unwrap();
        assert!(rep.termination.converged(), "{:?}", rep.termination);
        assert!((rep.x[0] - 1.0).abs() < 1e-9 && (rep.x[1] - 1.0).abs() < 1e-9, "{}", rep.x);
        assert!(rep.cost < 1e-20);
    }

    /// Linear least squares: the LM answer equals the normal-equation
    /// solution, and the covariance equals σ²(AᵀA)⁻¹.
    struct Linear {
        a: DMatrix<f64>,
        b: DVector<f64>,
    }
    impl LeastSquaresProblem for Linear {
        fn num_residuals(&self) -> usize {
            self.b.len()
        }
        fn residuals(&self, x: &DVector<f64>, r: &mut DVector<f64>) -> crate::Result<()> {
            r.copy_from(&(&self.a * x - &self.b));
            Ok(())
        }
    }

    #[test]
    fn linear_matches_normal_equations_and_covariance() {
        let m = 30;
        let a =
            DMatrix::from_fn(m, 3, |i, j| ((i * 7 + j * 13) % 11) as f64 / 5.0 + if i % 3 == j { 1.0 } else { 0.0 });
        let b = DVector::from_fn(m, |i, _| (i as f64 * 0.37).sin());
        let p = Linear { a: a.clone(), b: b.clone() };
        let rep = levenberg_marquardt(&p, DVector::zeros(3), &LmOptions::default()).unwrap();
        let ata = a.transpose() * &a;
        let x = ata.clone().cholesky().unwrap().solve(&(a.transpose() * &b));
        assert!((&rep.x - &x).amax() < 1e-9, "{} vs {}", rep.x, x);
        let res = &a * &x - &b;
        let s2 = res.norm_squared() / (m - 3) as f64;
        let cov = ata.try_inverse().unwrap() * s2;
        let got = rep.covariance().unwrap();
        assert!((&got - &cov).amax() < 1e-9 * cov.amax());
        let se = rep.std_errors().unwrap();
        assert!((se[1] - cov[(1, 1)].sqrt()).abs() < 1e-9);
    }

    #[test]
    fn bad_input_is_typed() {
        assert!(matches!(
            levenberg_marquardt(&Rosen, DVector::from_vec(vec![f64::NAN, 1.0]), &LmOptions::default()),
            Err(CalibError::InvalidParameter { name: "x0", .. })
        ));
        assert!(matches!(
            levenberg_marquardt(&Rosen, DVector::from_vec(vec![0.0, 1.0, 2.0]), &LmOptions::default()),
            Err(CalibError::InvalidParameter { .. })
        ));
        let bad = LmOptions { max_iterations: 0, ..LmOptions::default() };
        assert!(levenberg_marquardt(&Rosen, DVector::from_vec(vec![0.0, 1.0]), &bad).is_err());
    }

    /// A trial point that fails to evaluate is rejected, not fatal.
    struct Guarded;
    impl LeastSquaresProblem for Guarded {
        fn num_residuals(&self) -> usize {
            1
        }
        fn residuals(&self, x: &DVector<f64>, r: &mut DVector<f64>) -> crate::Result<()> {
            if x[0] <= 0.0 {
                return Err(CalibError::InvalidParameter { name: "x", reason: "must be positive".into() });
            }
            r[0] = x[0].ln() - 2.0;
            Ok(())
        }
    }

    #[test]
    fn infeasible_trials_are_rejected() {
        let rep = levenberg_marquardt(&Guarded, DVector::from_vec(vec![0.01]), &LmOptions::default()).unwrap();
        assert!((rep.x[0] - 2f64.exp()).abs() < 1e-8, "{}", rep.x[0]);
    }
}
