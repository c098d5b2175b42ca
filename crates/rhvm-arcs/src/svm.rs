//! The SVM engine: an RBF C-SVC solved by SMO with second-order working-set
//! selection (Fan, Chen & Lin 2005, "Working set selection using second order
//! information for training SVM", the algorithm of libsvm), with shrinking
//! and either a dense precomputed kernel or an LRU cache of kernel rows.
//!
//! The dual problem (thesis eq. 6.5 with the kernel of eq. 6.7) is
//!
//! ```text
//! min_α ½ αᵀQα − eᵀα   subject to 0 ≤ α_i ≤ C_i,  yᵀα = 0,
//! Q_ij = y_i y_j K(x_i, x_j),   K(x, z) = exp(−γ‖x − z‖²)
//! ```
//!
//! and the decision function is `f(x) = Σ_i y_i α_i K(x_i, x) − ρ`.
//!
//! Kernel evaluations use precomputed squared norms,
//! `‖x − z‖² = ‖x‖² + ‖z‖² − 2 x·z`, and an `f32` dot product over slices
//! written with 16 independent accumulators so that it auto-vectorises.

use crate::{ArcsError, Result};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// `f32` dot product of two equal-length slices (extra elements of the
/// longer one are ignored), vectorisable: 16 independent partial sums.
#[must_use]
#[inline]
pub fn dot(a: &[f32], b: &[f32]) -> f32 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let ca = a.chunks_exact(16);
    let cb = b.chunks_exact(16);
    let (ra, rb) = (ca.remainder(), cb.remainder());
    let mut acc = [0.0f32; 16];
    for (x, y) in ca.zip(cb) {
        for k in 0..16 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut tail = 0.0f32;
    for (x, y) in ra.iter().zip(rb) {
        tail += x * y;
    }
    let mut s = 0.0f32;
    for v in acc {
        s += v;
    }
    s + tail
}

/// Four dot products of `a` against `b0..b3` in one pass (shares the loads
/// of `a`); all slices have the length of `a`.
#[inline]
fn dot4(a: &[f32], b0: &[f32], b1: &[f32], b2: &[f32], b3: &[f32]) -> [f32; 4] {
    let n = a.len();
    let (b0, b1, b2, b3) = (&b0[..n], &b1[..n], &b2[..n], &b3[..n]);
    let mut acc = [[0.0f32; 8]; 4];
    let chunks = n / 8;
    for c in 0..chunks {
        let o = c * 8;
        let x = &a[o..o + 8];
        let y0 = &b0[o..o + 8];
        let y1 = &b1[o..o + 8];
        let y2 = &b2[o..o + 8];
        let y3 = &b3[o..o + 8];
        for k in 0..8 {
            acc[0][k] += x[k] * y0[k];
            acc[1][k] += x[k] * y1[k];
            acc[2][k] += x[k] * y2[k];
            acc[3][k] += x[k] * y3[k];
        }
    }
    let mut out = [0.0f32; 4];
    for (m, o) in out.iter_mut().enumerate() {
        let mut s = 0.0f32;
        for v in acc[m] {
            s += v;
        }
        *o = s;
    }
    for i in chunks * 8..n {
        out[0] += a[i] * b0[i];
        out[1] += a[i] * b1[i];
        out[2] += a[i] * b2[i];
        out[3] += a[i] * b3[i];
    }
    out
}

/// Squared norms of the rows of a row-major `n × dim` matrix.
#[must_use]
pub fn row_sq_norms(data: &[f32], dim: usize) -> Vec<f32> {
    if dim == 0 {
        return vec![0.0; 0];
    }
    data.chunks_exact(dim).map(|r| dot(r, r)).collect()
}

/// Rows per cache block of [`sq_distance_matrix`]: a block of 32 rows of
/// 1680 `f32` (215 KB) stays in L2 while 32 other rows stream past it.
const BLOCK: usize = 32;

/// Full symmetric matrix of squared Euclidean distances between the rows of
/// a row-major `n × dim` matrix (`n × n`, row-major, zero diagonal), by the
/// Gram identity `‖a − b‖² = ‖a‖² + ‖b‖² − 2 a·b`, with cache blocking
/// (blocks of 32 rows) and 4-way dot products sharing the loads of `a`.
#[must_use]
pub fn sq_distance_matrix(data: &[f32], dim: usize) -> Vec<f32> {
    if dim == 0 {
        return Vec::new();
    }
    let n = data.len() / dim;
    let norms = row_sq_norms(data, dim);
    let mut d = vec![0.0f32; n * n];
    let row = |i: usize| &data[i * dim..(i + 1) * dim];
    for ib in (0..n).step_by(BLOCK) {
        let ie = (ib + BLOCK).min(n);
        for jb in (ib..n).step_by(BLOCK) {
            let je = (jb + BLOCK).min(n);
            for i in ib..ie {
                let a = row(i);
                let mut j = jb.max(i + 1);
                while j + 4 <= je {
                    let p = dot4(a, row(j), row(j + 1), row(j + 2), row(j + 3));
                    for (m, pm) in p.iter().enumerate() {
                        d[i * n + j + m] = (norms[i] + norms[j + m] - 2.0 * pm).max(0.0);
                    }
                    j += 4;
                }
                while j < je {
                    d[i * n + j] = (norms[i] + norms[j] - 2.0 * dot(a, row(j))).max(0.0);
                    j += 1;
                }
            }
        }
    }
    // Mirror the upper triangle.
    for i in 0..n {
        for j in 0..i {
            d[i * n + j] = d[j * n + i];
        }
    }
    d
}

/// Reference implementation of [`sq_distance_matrix`]: direct sums of
/// squared differences in `f64` (slow; for tests).
#[must_use]
pub fn sq_distance_matrix_naive(data: &[f32], dim: usize) -> Vec<f32> {
    if dim == 0 {
        return Vec::new();
    }
    let n = data.len() / dim;
    let mut d = vec![0.0f32; n * n];
    for i in 0..n {
        for j in 0..n {
            let s: f64 = data[i * dim..(i + 1) * dim]
                .iter()
                .zip(&data[j * dim..(j + 1) * dim])
                .map(|(a, b)| (f64::from(*a) - f64::from(*b)).powi(2))
                .sum();
            d[i * n + j] = s as f32;
        }
    }
    d
}

/// Squared distances from `x` to every row of `data` (row-major, `dim`
/// columns), given the rows' squared norms; written into `out`.
pub fn sq_distances_into(x: &[f32], data: &[f32], norms: &[f32], dim: usize, out: &mut Vec<f32>) {
    out.clear();
    if dim == 0 {
        return;
    }
    let n = data.len() / dim;
    let xn = dot(x, x);
    let row = |i: usize| &data[i * dim..(i + 1) * dim];
    let mut j = 0;
    while j + 4 <= n {
        let p = dot4(x, row(j), row(j + 1), row(j + 2), row(j + 3));
        for (m, pm) in p.iter().enumerate() {
            out.push((xn + norms[j + m] - 2.0 * pm).max(0.0));
        }
        j += 4;
    }
    while j < n {
        out.push((xn + norms[j] - 2.0 * dot(x, row(j))).max(0.0));
        j += 1;
    }
}

/// Access to the rows of a kernel matrix `K` for the SMO solver.
pub trait KernelRows {
    /// Number of training samples.
    fn len(&self) -> usize;
    /// Whether there are no samples.
    fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// `K(x_i, x_i)`.
    fn diag(&self, i: usize) -> f64;
    /// Row `i` of `K` (all `len()` entries).
    fn row(&mut self, i: usize) -> &[f32];
}

/// A dense, precomputed `n × n` kernel matrix.
#[derive(Debug, Clone)]
pub struct DenseKernel {
    n: usize,
    k: Vec<f32>,
}

impl DenseKernel {
    /// RBF kernel matrix `exp(−γ d²)` from a row-major `n × n` matrix of
    /// squared distances.
    ///
    /// # Errors
    /// [`ArcsError::DimensionMismatch`] if `sq_dist` is not square `n × n`.
    pub fn rbf_from_sq_distances(sq_dist: &[f32], n: usize, gamma: f64) -> Result<Self> {
        if sq_dist.len() != n * n {
            return Err(ArcsError::DimensionMismatch { expected: n * n, found: sq_dist.len() });
        }
        let g = gamma as f32;
        let k = sq_dist.iter().map(|&d| (-g * d).exp()).collect();
        Ok(Self { n, k })
    }

    /// RBF kernel matrix over the subset `idx` of a larger row-major
    /// `m × m` squared-distance matrix.
    #[must_use]
    pub fn rbf_from_subset(sq_dist: &[f32], m: usize, idx: &[usize], gamma: f64) -> Self {
        let n = idx.len();
        let g = gamma as f32;
        let mut k = Vec::with_capacity(n * n);
        for &a in idx {
            let row = &sq_dist[a * m..(a + 1) * m];
            k.extend(idx.iter().map(|&b| (-g * row[b]).exp()));
        }
        Self { n, k }
    }
}

impl DenseKernel {
    /// The sub-matrix `K[idx, idx]` of a row-major `m × m` kernel matrix.
    #[must_use]
    pub fn subset_of(k: &[f32], m: usize, idx: &[usize]) -> Self {
        let n = idx.len();
        let mut out = Vec::with_capacity(n * n);
        for &a in idx {
            let row = &k[a * m..(a + 1) * m];
            out.extend(idx.iter().map(|&b| row[b]));
        }
        Self { n, k: out }
    }
}

impl KernelRows for DenseKernel {
    fn len(&self) -> usize {
        self.n
    }
    fn diag(&self, i: usize) -> f64 {
        f64::from(self.k[i * self.n + i])
    }
    fn row(&mut self, i: usize) -> &[f32] {
        &self.k[i * self.n..(i + 1) * self.n]
    }
}

/// RBF kernel rows computed on demand from the data, kept in an LRU cache
/// bounded in bytes (libsvm's `Cache`).
#[derive(Debug)]
pub struct CachedRbfKernel<'a> {
    data: &'a [f32],
    dim: usize,
    n: usize,
    norms: Vec<f32>,
    gamma: f32,
    /// Slot of each row in `store`, if cached.
    slot_of: Vec<Option<usize>>,
    /// Row held by each slot.
    row_of_slot: Vec<usize>,
    store: Vec<f32>,
    capacity: usize,
    /// Slots in least-recently-used order (front = oldest).
    lru: VecDeque<usize>,
    scratch: Vec<f32>,
    /// Number of kernel rows computed (cache misses).
    pub misses: usize,
}

impl<'a> CachedRbfKernel<'a> {
    /// A cached RBF kernel over the rows of `data` (row-major, `dim`
    /// columns), holding at most `cache_bytes` of rows (at least two rows).
    ///
    /// # Errors
    /// [`ArcsError::InvalidParameter`] if `dim == 0` or `data.len()` is not a
    /// multiple of `dim`.
    pub fn new(data: &'a [f32], dim: usize, gamma: f64, cache_bytes: usize) -> Result<Self> {
        if dim == 0 || !data.len().is_multiple_of(dim) {
            return Err(ArcsError::InvalidParameter {
                name: "dim",
                reason: format!("data length {} is not a multiple of {dim}", data.len()),
            });
        }
        let n = data.len() / dim;
        let capacity = (cache_bytes / (4 * n.max(1))).clamp(2, n.max(2));
        Ok(Self {
            data,
            dim,
            n,
            norms: row_sq_norms(data, dim),
            gamma: gamma as f32,
            slot_of: vec![None; n],
            row_of_slot: Vec::with_capacity(capacity),
            store: Vec::with_capacity(capacity * n),
            capacity,
            lru: VecDeque::with_capacity(capacity),
            scratch: Vec::with_capacity(n),
            misses: 0,
        })
    }
}

impl KernelRows for CachedRbfKernel<'_> {
    fn len(&self) -> usize {
        self.n
    }
    fn diag(&self, _i: usize) -> f64 {
        1.0
    }
    fn row(&mut self, i: usize) -> &[f32] {
        let n = self.n;
        if let Some(s) = self.slot_of[i] {
            if let Some(p) = self.lru.iter().position(|&x| x == s) {
                self.lru.remove(p);
            }
            self.lru.push_back(s);
            return &self.store[s * n..(s + 1) * n];
        }
        self.misses += 1;
        let x = &self.data[i * self.dim..(i + 1) * self.dim];
        sq_distances_into(x, self.data, &self.norms, self.dim, &mut self.scratch);
        let g = self.gamma;
        let slot = if self.row_of_slot.len() < self.capacity {
            self.row_of_slot.push(i);
            self.store.resize(self.row_of_slot.len() * n, 0.0);
            self.row_of_slot.len() - 1
        } else {
            let s = self.lru.pop_front().unwrap_or(0);
            self.slot_of[self.row_of_slot[s]] = None;
            self.row_of_slot[s] = i;
            s
        };
        self.slot_of[i] = Some(slot);
        self.lru.push_back(slot);
        let dst = &mut self.store[slot * n..(slot + 1) * n];
        for (o, &d) in dst.iter_mut().zip(&self.scratch) {
            *o = (-g * d).exp();
        }
        dst
    }
}

/// Options of the SMO solver.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SmoOptions {
    /// Stopping tolerance on the maximal KKT violation `m(α) − M(α)`
    /// (libsvm's `-e`, default 1e-3).
    pub tol: f64,
    /// Iteration cap (default 10⁷; never below `100 n`, as libsvm).
    pub max_iter: usize,
    /// Shrink bounded variables out of the active set (libsvm's `-h 1`).
    pub shrinking: bool,
}

impl Default for SmoOptions {
    fn default() -> Self {
        Self { tol: 1e-3, max_iter: 10_000_000, shrinking: true }
    }
}

impl SmoOptions {
    /// Checks the options.
    ///
    /// # Errors
    /// [`ArcsError::InvalidParameter`] if `tol` is not finite and positive or
    /// `max_iter` is zero.
    pub fn validate(&self) -> Result<()> {
        if !(self.tol.is_finite() && self.tol > 0.0) {
            return Err(ArcsError::InvalidParameter {
                name: "tol",
                reason: format!("must be finite and > 0, got {}", self.tol),
            });
        }
        if self.max_iter == 0 {
            return Err(ArcsError::InvalidParameter { name: "max_iter", reason: "must be > 0".into() });
        }
        Ok(())
    }
}

/// The solution of the SVC dual.
#[derive(Debug, Clone, PartialEq)]
pub struct SmoSolution {
    /// Dual variables `α_i ∈ [0, C_i]`.
    pub alpha: Vec<f64>,
    /// Offset `ρ` (the decision function subtracts it).
    pub rho: f64,
    /// Dual objective `½ αᵀQα − eᵀα` at the solution.
    pub objective: f64,
    /// SMO iterations performed.
    pub iterations: usize,
    /// Whether the stopping tolerance was reached before `max_iter`.
    pub converged: bool,
}

const TAU: f64 = 1e-12;

/// Solves the C-SVC dual by SMO with second-order working-set selection
/// (WSS 2 of Fan, Chen & Lin 2005) and libsvm-style shrinking with gradient
/// reconstruction.
///
/// `y[i]` is `true` for the positive class; `c_pos` and `c_neg` are the box
/// bounds of positive and negative samples.
///
/// # Errors
/// [`ArcsError::DimensionMismatch`] if `y.len() != kernel.len()`,
/// [`ArcsError::InvalidParameter`] for non-positive `C` or bad options,
/// [`ArcsError::NoPositives`] / [`ArcsError::NoNegatives`] for one class.
pub fn solve_smo(
    kernel: &mut dyn KernelRows,
    y: &[bool],
    c_pos: f64,
    c_neg: f64,
    opts: &SmoOptions,
) -> Result<SmoSolution> {
    let n = kernel.len();
    if y.len() != n {
        return Err(ArcsError::DimensionMismatch { expected: n, found: y.len() });
    }
    for (name, c) in [("c_pos", c_pos), ("c_neg", c_neg)] {
        if !(c.is_finite() && c > 0.0) {
            return Err(ArcsError::InvalidParameter { name, reason: format!("must be finite and > 0, got {c}") });
        }
    }
    opts.validate()?;
    if !y.iter().any(|&v| v) {
        return Err(ArcsError::NoPositives);
    }
    if y.iter().all(|&v| v) {
        return Err(ArcsError::NoNegatives);
    }
    let ys: Vec<f64> = y.iter().map(|&v| if v { 1.0 } else { -1.0 }).collect();
    let cb: Vec<f64> = y.iter().map(|&v| if v { c_pos } else { c_neg }).collect();
    let qd: Vec<f64> = (0..n).map(|i| kernel.diag(i)).collect();
    let mut alpha = vec![0.0f64; n];
    let mut g = vec![-1.0f64; n];
    // G_bar_i = Σ_{j at upper bound} C_j Q_ij, for gradient reconstruction.
    let mut g_bar = vec![0.0f64; n];
    let mut active: Vec<usize> = (0..n).collect();
    let mut is_active = vec![true; n];
    let mut qi = vec![0.0f32; n];
    let max_iter = opts.max_iter.max(100 * n);
    let mut iter = 0usize;
    let mut counter = n.min(1000) + 1;
    let mut unshrunk = false;
    let eps = opts.tol;
    let upper = |a: f64, c: f64| a >= c;
    let lower = |a: f64| a <= 0.0;
    let mut converged = false;

    let mut just_unshrunk = false;
    while iter < max_iter {
        if opts.shrinking && !std::mem::take(&mut just_unshrunk) {
            counter -= 1;
            if counter == 0 {
                counter = n.min(1000);
                do_shrinking(kernel, &ys, &cb, &alpha, &mut g, &g_bar, &mut active, &mut is_active, eps, &mut unshrunk);
            }
        }
        // Working-set selection (WSS 2).
        let mut gmax = f64::NEG_INFINITY;
        let mut gmax_idx = usize::MAX;
        for &t in &active {
            if ys[t] > 0.0 {
                if !upper(alpha[t], cb[t]) && -g[t] >= gmax {
                    gmax = -g[t];
                    gmax_idx = t;
                }
            } else if !lower(alpha[t]) && g[t] >= gmax {
                gmax = g[t];
                gmax_idx = t;
            }
        }
        let mut gmax2 = f64::NEG_INFINITY;
        let mut gmin_idx = usize::MAX;
        if gmax_idx != usize::MAX {
            let i = gmax_idx;
            qi.copy_from_slice(kernel.row(i));
            let mut obj_min = f64::INFINITY;
            for &j in &active {
                let kij = f64::from(qi[j]);
                if ys[j] > 0.0 {
                    if !lower(alpha[j]) {
                        let gd = gmax + g[j];
                        if g[j] >= gmax2 {
                            gmax2 = g[j];
                        }
                        if gd > 0.0 {
                            // QD_i + QD_j − 2 y_i Q_ij with Q_ij = y_i y_j K_ij.
                            let quad = qd[i] + qd[j] - 2.0 * kij;
                            let obj = -(gd * gd) / if quad > 0.0 { quad } else { TAU };
                            if obj <= obj_min {
                                gmin_idx = j;
                                obj_min = obj;
                            }
                        }
                    }
                } else if !upper(alpha[j], cb[j]) {
                    let gd = gmax - g[j];
                    if -g[j] >= gmax2 {
                        gmax2 = -g[j];
                    }
                    if gd > 0.0 {
                        let quad = qd[i] + qd[j] - 2.0 * kij;
                        let obj = -(gd * gd) / if quad > 0.0 { quad } else { TAU };
                        if obj <= obj_min {
                            gmin_idx = j;
                            obj_min = obj;
                        }
                    }
                }
            }
        }
        if gmax + gmax2 < eps || gmin_idx == usize::MAX {
            if active.len() < n {
                // Reconstruct the whole gradient and check optimality on all.
                reconstruct_gradient(kernel, &ys, &cb, &alpha, &mut g, &g_bar, &is_active);
                active = (0..n).collect();
                is_active.iter_mut().for_each(|a| *a = true);
                counter = 1;
                just_unshrunk = true;
                continue;
            }
            converged = true;
            break;
        }
        iter += 1;
        let (i, j) = (gmax_idx, gmin_idx);
        // qi holds K row i; fetch row j.
        let kj = kernel.row(j);
        let kij = f64::from(qi[j]);
        let (ci, cj) = (cb[i], cb[j]);
        let (old_ai, old_aj) = (alpha[i], alpha[j]);
        let (mut ai, mut aj) = (old_ai, old_aj);
        if ys[i] != ys[j] {
            // Q_ij = −K_ij.
            let mut quad = qd[i] + qd[j] + 2.0 * (-kij);
            if quad <= 0.0 {
                quad = TAU;
            }
            let delta = (-g[i] - g[j]) / quad;
            let diff = ai - aj;
            ai += delta;
            aj += delta;
            if diff > 0.0 {
                if aj < 0.0 {
                    aj = 0.0;
                    ai = diff;
                }
            } else if ai < 0.0 {
                ai = 0.0;
                aj = -diff;
            }
            if diff > ci - cj {
                if ai > ci {
                    ai = ci;
                    aj = ci - diff;
                }
            } else if aj > cj {
                aj = cj;
                ai = cj + diff;
            }
        } else {
            let mut quad = qd[i] + qd[j] - 2.0 * kij;
            if quad <= 0.0 {
                quad = TAU;
            }
            let delta = (g[i] - g[j]) / quad;
            let sum = ai + aj;
            ai -= delta;
            aj += delta;
            if sum > ci {
                if ai > ci {
                    ai = ci;
                    aj = sum - ci;
                }
            } else if aj < 0.0 {
                aj = 0.0;
                ai = sum;
            }
            if sum > cj {
                if aj > cj {
                    aj = cj;
                    ai = sum - cj;
                }
            } else if ai < 0.0 {
                ai = 0.0;
                aj = sum;
            }
        }
        alpha[i] = ai;
        alpha[j] = aj;
        let dai = (ai - old_ai) * ys[i];
        let daj = (aj - old_aj) * ys[j];
        // G_k += Q_ki Δα_i + Q_kj Δα_j, Q_ki = y_k y_i K_ki.
        for &k in &active {
            g[k] += ys[k] * (f64::from(qi[k]) * dai + f64::from(kj[k]) * daj);
        }
        // Maintain G_bar for variables whose upper-bound status changed.
        let ui_old = upper(old_ai, ci);
        let ui_new = upper(ai, ci);
        let uj_old = upper(old_aj, cj);
        let uj_new = upper(aj, cj);
        if ui_old != ui_new || uj_old != uj_new {
            if ui_old != ui_new {
                let s = if ui_new { ci } else { -ci } * ys[i];
                for k in 0..n {
                    g_bar[k] += ys[k] * f64::from(qi[k]) * s;
                }
            }
            if uj_old != uj_new {
                let s = if uj_new { cj } else { -cj } * ys[j];
                for k in 0..n {
                    g_bar[k] += ys[k] * f64::from(kj[k]) * s;
                }
            }
        }
    }
    if !converged && active.len() < n {
        reconstruct_gradient(kernel, &ys, &cb, &alpha, &mut g, &g_bar, &is_active);
    }
    let rho = compute_rho(&ys, &cb, &alpha, &g);
    let objective = alpha.iter().zip(&g).map(|(a, gi)| a * (gi - 1.0)).sum::<f64>() / 2.0;
    Ok(SmoSolution { alpha, rho, objective, iterations: iter, converged })
}

/// libsvm's `be_shrunk` test and shrinking step.
#[allow(clippy::too_many_arguments)]
fn do_shrinking(
    kernel: &mut dyn KernelRows,
    ys: &[f64],
    cb: &[f64],
    alpha: &[f64],
    g: &mut [f64],
    g_bar: &[f64],
    active: &mut Vec<usize>,
    is_active: &mut [bool],
    eps: f64,
    unshrunk: &mut bool,
) {
    let mut gmax1 = f64::NEG_INFINITY; // max { −y_i G_i | i ∈ I_up }
    let mut gmax2 = f64::NEG_INFINITY; // max { y_i G_i | i ∈ I_low }
    for &t in active.iter() {
        let up = alpha[t] >= cb[t];
        let lo = alpha[t] <= 0.0;
        if ys[t] > 0.0 {
            if !up && -g[t] >= gmax1 {
                gmax1 = -g[t];
            }
            if !lo && g[t] >= gmax2 {
                gmax2 = g[t];
            }
        } else {
            if !up && -g[t] >= gmax2 {
                gmax2 = -g[t];
            }
            if !lo && g[t] >= gmax1 {
                gmax1 = g[t];
            }
        }
    }
    if !*unshrunk && gmax1 + gmax2 <= eps * 10.0 {
        *unshrunk = true;
        reconstruct_gradient(kernel, ys, cb, alpha, g, g_bar, is_active);
        active.clear();
        active.extend(0..ys.len());
        is_active.iter_mut().for_each(|a| *a = true);
    }
    let be_shrunk = |t: usize| -> bool {
        let up = alpha[t] >= cb[t];
        let lo = alpha[t] <= 0.0;
        if up {
            if ys[t] > 0.0 { -g[t] > gmax1 } else { -g[t] > gmax2 }
        } else if lo {
            if ys[t] > 0.0 { g[t] > gmax2 } else { g[t] > gmax1 }
        } else {
            false
        }
    };
    active.retain(|&t| {
        let keep = !be_shrunk(t);
        if !keep {
            is_active[t] = false;
        }
        keep
    });
}

/// Recomputes `G` of the inactive variables from `G_bar` and the free
/// variables: `G_i = G_bar_i − 1 + Σ_{j free} α_j Q_ij`.
fn reconstruct_gradient(
    kernel: &mut dyn KernelRows,
    ys: &[f64],
    cb: &[f64],
    alpha: &[f64],
    g: &mut [f64],
    g_bar: &[f64],
    is_active: &[bool],
) {
    let n = ys.len();
    if is_active.iter().all(|&a| a) {
        return;
    }
    for k in 0..n {
        if !is_active[k] {
            g[k] = g_bar[k] - 1.0;
        }
    }
    // Free variables are never shrunk, so they are all active.
    for j in 0..n {
        if alpha[j] > 0.0 && alpha[j] < cb[j] {
            let row = kernel.row(j);
            let s = alpha[j] * ys[j];
            for k in 0..n {
                if !is_active[k] {
                    g[k] += ys[k] * f64::from(row[k]) * s;
                }
            }
        }
    }
}

fn compute_rho(ys: &[f64], cb: &[f64], alpha: &[f64], g: &[f64]) -> f64 {
    let mut ub = f64::INFINITY;
    let mut lb = f64::NEG_INFINITY;
    let mut nr_free = 0usize;
    let mut sum_free = 0.0;
    for i in 0..ys.len() {
        let yg = ys[i] * g[i];
        if alpha[i] >= cb[i] {
            if ys[i] < 0.0 {
                ub = ub.min(yg);
            } else {
                lb = lb.max(yg);
            }
        } else if alpha[i] <= 0.0 {
            if ys[i] > 0.0 {
                ub = ub.min(yg);
            } else {
                lb = lb.max(yg);
            }
        } else {
            nr_free += 1;
            sum_free += yg;
        }
    }
    if nr_free > 0 { sum_free / nr_free as f64 } else { (ub + lb) / 2.0 }
}
