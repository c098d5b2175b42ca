//! The z-score scaler (thesis eq. 6.6), the RBF SVC decision function and
//! the saved ARCS model (scaler + SVM + parameters + feature names +
//! format version) as JSON.

use crate::svm::{CachedRbfKernel, DenseKernel, SmoOptions, dot, row_sq_norms, solve_smo, sq_distance_matrix};
use crate::{ArcsError, Result};
use serde::{Deserialize, Serialize};

/// Version of the model JSON format written by [`ArcsModel::to_json`].
pub const MODEL_FORMAT_VERSION: u64 = 1;
/// Value of the `format` field of a model file.
pub const MODEL_FORMAT_NAME: &str = "rhvm-arcs-model";

/// Per-column z-score normalisation `x̂ = (x − μ) / σ` (thesis eq. 6.6),
/// fitted on the training data and stored with the model. Columns with zero
/// spread get `σ = 1` (they are then constant zero after scaling).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Scaler {
    /// Column means μ.
    pub mean: Vec<f32>,
    /// Column standard deviations σ (population, `> 0`).
    pub std: Vec<f32>,
}

impl Scaler {
    /// Fits the scaler to a row-major `n × dim` matrix (f64 accumulation).
    ///
    /// # Errors
    /// [`ArcsError::EmptyData`] for no rows, [`ArcsError::RaggedRow`] if the
    /// length is not a multiple of `dim`, [`ArcsError::NonFinite`] for NaN/∞.
    pub fn fit(data: &[f32], dim: usize) -> Result<Self> {
        if dim == 0 || data.is_empty() {
            return Err(ArcsError::EmptyData { what: "scaler training data" });
        }
        if !data.len().is_multiple_of(dim) {
            return Err(ArcsError::RaggedRow { row: data.len() / dim, found: data.len() % dim, expected: dim });
        }
        let n = data.len() / dim;
        let mut sum = vec![0.0f64; dim];
        for (r, row) in data.chunks_exact(dim).enumerate() {
            for (c, (&v, s)) in row.iter().zip(sum.iter_mut()).enumerate() {
                if !v.is_finite() {
                    return Err(ArcsError::NonFinite { row: r, col: c });
                }
                *s += f64::from(v);
            }
        }
        let mean: Vec<f64> = sum.iter().map(|s| s / n as f64).collect();
        let mut var = vec![0.0f64; dim];
        for row in data.chunks_exact(dim) {
            for ((&v, m), s) in row.iter().zip(&mean).zip(var.iter_mut()) {
                let d = f64::from(v) - m;
                *s += d * d;
            }
        }
        let std = var
            .iter()
            .map(|v| {
                let s = (v / n as f64).sqrt() as f32;
                if s > f32::EPSILON && s.is_finite() { s } else { 1.0 }
            })
            .collect();
        Ok(Self { mean: mean.iter().map(|&m| m as f32).collect(), std })
    }

    /// Number of columns.
    #[must_use]
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// Scales `x` into `out` (resized to the dimension).
    ///
    /// # Errors
    /// [`ArcsError::DimensionMismatch`] for a wrong length,
    /// [`ArcsError::NonFinite`] (row 0) for NaN/∞ inputs.
    pub fn transform_into(&self, x: &[f32], out: &mut Vec<f32>) -> Result<()> {
        if x.len() != self.dim() {
            return Err(ArcsError::DimensionMismatch { expected: self.dim(), found: x.len() });
        }
        out.clear();
        for (c, ((&v, &m), &s)) in x.iter().zip(&self.mean).zip(&self.std).enumerate() {
            if !v.is_finite() {
                return Err(ArcsError::NonFinite { row: 0, col: c });
            }
            out.push((v - m) / s);
        }
        Ok(())
    }

    /// Scales a row-major matrix in place (no validation beyond lengths).
    ///
    /// # Errors
    /// [`ArcsError::DimensionMismatch`] if the length is not a multiple of the dimension.
    pub fn transform_rows_in_place(&self, data: &mut [f32]) -> Result<()> {
        let d = self.dim();
        if d == 0 || !data.len().is_multiple_of(d) {
            return Err(ArcsError::DimensionMismatch { expected: d, found: data.len() });
        }
        for row in data.chunks_exact_mut(d) {
            for ((v, &m), &s) in row.iter_mut().zip(&self.mean).zip(&self.std) {
                *v = (*v - m) / s;
            }
        }
        Ok(())
    }

    /// Undoes the scaling: `x = x̂ σ + μ`.
    ///
    /// # Errors
    /// [`ArcsError::DimensionMismatch`] for a wrong length.
    pub fn inverse_transform(&self, z: &[f32]) -> Result<Vec<f32>> {
        if z.len() != self.dim() {
            return Err(ArcsError::DimensionMismatch { expected: self.dim(), found: z.len() });
        }
        Ok(z.iter().zip(&self.mean).zip(&self.std).map(|((&v, &m), &s)| v * s + m).collect())
    }
}

/// A trained RBF support-vector classifier in scaled feature space:
/// `f(x) = Σ_i coef_i exp(−γ‖sv_i − x‖²) − ρ`, with `coef_i = y_i α_i`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RbfSvc {
    /// Kernel width γ.
    pub gamma: f64,
    /// Offset ρ.
    pub rho: f64,
    /// Columns per support vector.
    pub dim: usize,
    /// Support vectors, row-major `n_sv × dim`.
    pub support_vectors: Vec<f32>,
    /// Dual coefficients `y_i α_i`, one per support vector.
    pub coef: Vec<f64>,
    /// Squared norms of the support vectors (rebuilt on load, not saved).
    #[serde(skip)]
    sv_norms: Vec<f32>,
}

impl RbfSvc {
    /// Builds the classifier from the solved dual: keeps the samples with
    /// `α_i > 0` of the row-major training matrix `data`.
    ///
    /// # Errors
    /// [`ArcsError::DimensionMismatch`] if lengths disagree.
    pub fn from_dual(data: &[f32], dim: usize, labels: &[bool], alpha: &[f64], rho: f64, gamma: f64) -> Result<Self> {
        if dim == 0 || data.len() != labels.len() * dim || alpha.len() != labels.len() {
            return Err(ArcsError::DimensionMismatch { expected: labels.len() * dim, found: data.len() });
        }
        let mut sv = Vec::new();
        let mut coef = Vec::new();
        for (i, (&a, &y)) in alpha.iter().zip(labels).enumerate() {
            if a > 0.0 {
                sv.extend_from_slice(&data[i * dim..(i + 1) * dim]);
                coef.push(if y { a } else { -a });
            }
        }
        Self::new(gamma, rho, dim, sv, coef)
    }

    /// Fits an RBF C-SVC (box `c`, both classes) to a row-major `n × dim`
    /// matrix by [`solve_smo`]: with a precomputed dense kernel when its
    /// `4 n²` bytes fit in `cache_bytes`, otherwise with the LRU row cache
    /// ([`CachedRbfKernel`]) bounded by `cache_bytes`.
    ///
    /// # Errors
    /// [`ArcsError::DimensionMismatch`] / [`ArcsError::NonFinite`] for bad
    /// data, [`ArcsError::InvalidParameter`] for bad `c`, `gamma` or
    /// options, [`ArcsError::NoPositives`] / [`ArcsError::NoNegatives`].
    pub fn fit(
        data: &[f32],
        dim: usize,
        labels: &[bool],
        c: f64,
        gamma: f64,
        opts: &SmoOptions,
        cache_bytes: usize,
    ) -> Result<Self> {
        let n = labels.len();
        if dim == 0 || data.len() != n * dim {
            return Err(ArcsError::DimensionMismatch { expected: n * dim, found: data.len() });
        }
        if let Some(p) = data.iter().position(|v| !v.is_finite()) {
            return Err(ArcsError::NonFinite { row: p / dim, col: p % dim });
        }
        if !(gamma.is_finite() && gamma > 0.0) {
            return Err(ArcsError::InvalidParameter {
                name: "gamma",
                reason: format!("must be finite and > 0, got {gamma}"),
            });
        }
        let sol = if n.saturating_mul(n).saturating_mul(4) <= cache_bytes {
            let d = sq_distance_matrix(data, dim);
            let mut k = DenseKernel::rbf_from_sq_distances(&d, n, gamma)?;
            solve_smo(&mut k, labels, c, c, opts)?
        } else {
            let mut k = CachedRbfKernel::new(data, dim, gamma, cache_bytes)?;
            solve_smo(&mut k, labels, c, c, opts)?
        };
        Self::from_dual(data, dim, labels, &sol.alpha, sol.rho, gamma)
    }

    /// A classifier from its parts (checked).
    ///
    /// # Errors
    /// [`ArcsError::ModelCorrupt`] for inconsistent lengths or non-finite values.
    pub fn new(gamma: f64, rho: f64, dim: usize, support_vectors: Vec<f32>, coef: Vec<f64>) -> Result<Self> {
        let bad = |field: &str, reason: String| ArcsError::ModelCorrupt { field: field.into(), reason };
        if !(gamma.is_finite() && gamma > 0.0) {
            return Err(bad("svm.gamma", format!("must be finite and > 0, got {gamma}")));
        }
        if !rho.is_finite() {
            return Err(bad("svm.rho", "not finite".into()));
        }
        if dim == 0 {
            return Err(bad("svm.dim", "must be > 0".into()));
        }
        if support_vectors.len() != coef.len() * dim {
            return Err(bad(
                "svm.support_vectors",
                format!("{} values for {} coefficients of dimension {dim}", support_vectors.len(), coef.len()),
            ));
        }
        if support_vectors.iter().any(|v| !v.is_finite()) {
            return Err(bad("svm.support_vectors", "non-finite value".into()));
        }
        if coef.iter().any(|v| !v.is_finite()) {
            return Err(bad("svm.coef", "non-finite value".into()));
        }
        let sv_norms = row_sq_norms(&support_vectors, dim);
        Ok(Self { gamma, rho, dim, support_vectors, coef, sv_norms })
    }

    /// Number of support vectors.
    #[must_use]
    pub fn n_support(&self) -> usize {
        self.coef.len()
    }

    /// Decision value of an already-scaled vector (no checks beyond length).
    ///
    /// # Errors
    /// [`ArcsError::DimensionMismatch`] for a wrong length.
    pub fn decision_scaled(&self, z: &[f32]) -> Result<f64> {
        if z.len() != self.dim {
            return Err(ArcsError::DimensionMismatch { expected: self.dim, found: z.len() });
        }
        let zn = dot(z, z);
        let g = self.gamma;
        let mut s = 0.0f64;
        for ((sv, &c), &nv) in self.support_vectors.chunks_exact(self.dim).zip(&self.coef).zip(&self.sv_norms) {
            let d2 = f64::from((zn + nv - 2.0 * dot(sv, z)).max(0.0));
            s += c * (-g * d2).exp();
        }
        Ok(s - self.rho)
    }
}

/// A trained ARCS classifier: scaler, SVM, the training parameters, the
/// operating threshold and the descriptor's feature names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArcsModel {
    /// Format name, [`MODEL_FORMAT_NAME`].
    pub format: String,
    /// Format version, [`MODEL_FORMAT_VERSION`].
    pub version: u64,
    /// Names of the descriptor's features (each spans
    /// `n_columns / feature_names.len()` consecutive columns).
    pub feature_names: Vec<String>,
    /// Descriptor length (columns).
    pub n_columns: usize,
    /// The z-score scaler fitted on the training data.
    pub scaler: Scaler,
    /// The SVM in scaled space.
    pub svm: RbfSvc,
    /// Box constraint C used.
    pub c: f64,
    /// Decision threshold of the operating point: `predict` is
    /// `decision_function(x) >= threshold`.
    pub threshold: f64,
    /// Free-form provenance (how the model was made).
    #[serde(default)]
    pub notes: String,
}

impl ArcsModel {
    /// Assembles a model, checking consistency.
    ///
    /// # Errors
    /// [`ArcsError::ModelCorrupt`] if the parts disagree.
    pub fn new(feature_names: Vec<String>, scaler: Scaler, svm: RbfSvc, c: f64, threshold: f64) -> Result<Self> {
        let m = Self {
            format: MODEL_FORMAT_NAME.into(),
            version: MODEL_FORMAT_VERSION,
            feature_names,
            n_columns: scaler.dim(),
            scaler,
            svm,
            c,
            threshold,
            notes: String::new(),
        };
        m.check()?;
        Ok(m)
    }

    fn check(&self) -> Result<()> {
        let bad = |field: &str, reason: String| ArcsError::ModelCorrupt { field: field.into(), reason };
        if self.format != MODEL_FORMAT_NAME {
            return Err(bad("format", format!("expected \"{MODEL_FORMAT_NAME}\", got \"{}\"", self.format)));
        }
        if self.n_columns == 0 {
            return Err(bad("n_columns", "must be > 0".into()));
        }
        if self.scaler.mean.len() != self.n_columns || self.scaler.std.len() != self.n_columns {
            return Err(bad(
                "scaler",
                format!(
                    "{} means and {} deviations for {} columns",
                    self.scaler.mean.len(),
                    self.scaler.std.len(),
                    self.n_columns
                ),
            ));
        }
        if self.scaler.mean.iter().any(|v| !v.is_finite()) {
            return Err(bad("scaler.mean", "non-finite value".into()));
        }
        if self.scaler.std.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(bad("scaler.std", "values must be finite and > 0".into()));
        }
        if self.svm.dim != self.n_columns {
            return Err(bad("svm.dim", format!("{} but n_columns is {}", self.svm.dim, self.n_columns)));
        }
        if self.feature_names.is_empty() || !self.n_columns.is_multiple_of(self.feature_names.len()) {
            return Err(bad(
                "feature_names",
                format!("{} names do not divide {} columns", self.feature_names.len(), self.n_columns),
            ));
        }
        if !(self.c.is_finite() && self.c > 0.0) {
            return Err(bad("c", format!("must be finite and > 0, got {}", self.c)));
        }
        if !self.threshold.is_finite() {
            return Err(bad("threshold", "not finite".into()));
        }
        Ok(())
    }

    /// Columns per named feature (frames per feature, 48 in the thesis).
    #[must_use]
    pub fn frames_per_feature(&self) -> usize {
        self.n_columns / self.feature_names.len().max(1)
    }

    /// Decision value `f(x)` of a raw (unscaled) descriptor: positive side =
    /// blow. Compare with [`ArcsModel::threshold`], or use [`ArcsModel::predict`].
    ///
    /// # Errors
    /// [`ArcsError::DimensionMismatch`] for a wrong length,
    /// [`ArcsError::NonFinite`] for NaN/∞ features.
    pub fn decision_function(&self, x: &[f32]) -> Result<f64> {
        let mut z = Vec::with_capacity(self.n_columns);
        self.decision_function_with(x, &mut z)
    }

    /// As [`ArcsModel::decision_function`], with a reusable scratch buffer
    /// (no allocation once `scratch` has grown to the descriptor length).
    ///
    /// # Errors
    /// As [`ArcsModel::decision_function`].
    pub fn decision_function_with(&self, x: &[f32], scratch: &mut Vec<f32>) -> Result<f64> {
        self.scaler.transform_into(x, scratch)?;
        self.svm.decision_scaled(scratch)
    }

    /// Whether `x` is classified as a blow at the model's operating point.
    ///
    /// # Errors
    /// As [`ArcsModel::decision_function`].
    pub fn predict(&self, x: &[f32]) -> Result<bool> {
        Ok(self.decision_function(x)? >= self.threshold)
    }

    /// Serialises the model as JSON.
    ///
    /// # Errors
    /// [`ArcsError::ModelJson`] if serialisation fails (it does not for a
    /// checked model).
    pub fn to_json(&self) -> Result<String> {
        serde_json::to_string(self).map_err(|e| ArcsError::ModelJson(e.to_string()))
    }

    /// Parses and checks a model written by [`ArcsModel::to_json`].
    ///
    /// # Errors
    /// [`ArcsError::ModelJson`] for invalid JSON, [`ArcsError::ModelVersion`]
    /// for another format version, [`ArcsError::ModelCorrupt`] for a missing,
    /// mistyped or inconsistent field.
    pub fn from_json(text: &str) -> Result<Self> {
        let value: serde_json::Value = serde_json::from_str(text).map_err(|e| ArcsError::ModelJson(e.to_string()))?;
        let obj = value.as_object().ok_or_else(|| ArcsError::ModelJson("top level is not an object".into()))?;
        match obj.get("format").and_then(serde_json::Value::as_str) {
            Some(MODEL_FORMAT_NAME) => {}
            other => {
                return Err(ArcsError::ModelCorrupt {
                    field: "format".into(),
                    reason: format!("expected \"{MODEL_FORMAT_NAME}\", got {other:?}"),
                });
            }
        }
        let version = obj.get("version").and_then(serde_json::Value::as_u64);
        if version != Some(MODEL_FORMAT_VERSION) {
            return Err(ArcsError::ModelVersion { found: version.unwrap_or(0), expected: MODEL_FORMAT_VERSION });
        }
        let mut model: Self = serde_json::from_value(value).map_err(|e| {
            let msg = e.to_string();
            // serde_json names the field in messages like "missing field `x`"
            // or "invalid type: ..., expected ... at ..."; keep the message.
            let field = msg.split('`').nth(1).map_or_else(|| "?".to_string(), str::to_string);
            ArcsError::ModelCorrupt { field, reason: msg }
        })?;
        model.svm = RbfSvc::new(
            model.svm.gamma,
            model.svm.rho,
            model.svm.dim,
            std::mem::take(&mut model.svm.support_vectors),
            std::mem::take(&mut model.svm.coef),
        )?;
        model.check()?;
        Ok(model)
    }
}
