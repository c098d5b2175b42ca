//! Circle-grid detection: symmetric and asymmetric grids, either polarity,
//! in OpenCV's conventions.
//!
//! **Pattern size and order.** A pattern has `rows × cols` circles, listed
//! row by row (`i` outer, `j` inner), exactly as
//! the simulator's `CircleGrid::points` and OpenCV's samples
//! build their object points: symmetric `(j·s, i·s, 0)`, asymmetric
//! `((2j + i mod 2)·s, i·s, 0)`. (OpenCV's `patternSize` is
//! `(cols, rows)` = points per row, number of rows.)
//!
//! **Ordering.** The blob centres ([`crate::blob`]) are organised into a
//! lattice by region growing: from a seed blob with two nearly orthogonal
//! nearest-neighbour vectors, each new neighbour is predicted by continuing
//! the step from the opposite neighbour (so the step follows the
//! perspective), and accepted if a blob lies within 35% of the step. Any
//! basis of the lattice is accepted; the lattice coordinates are then
//! matched against the pattern under every integer change of basis made of
//! short lattice vectors, and every translation. A placement is accepted
//! only if every pattern circle is present; blobs outside it (spurious
//! blobs, background) are ignored. Mirror placements are rejected: the
//! board is seen from its front, so the pattern's `x → y` turn has the
//! image's orientation. If the pattern has a symmetry (a symmetric grid,
//! or an asymmetric grid with an even number of rows, is unchanged by a
//! 180° turn), the placement whose first point is nearest the image's
//! top-left corner (smallest `u + v`) is chosen, which is OpenCV's
//! behaviour in practice and keeps both cameras of a stereo pair
//! consistent. Finally the points must fit one plane homography to better
//! than 15% of the circle spacing (lens distortion included).

use crate::blob::{Blob, BlobParams, BlobWorkspace, Polarity, detect_blobs_into};
use crate::error::{CalibError, GridFailure};
use crate::homography::{find_homography, homography_rms};
use rhvm_core::GrayImage;
use std::collections::HashMap;

/// Layout of a circle grid.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PatternKind {
    /// `circles`: circle `(i, j)` at `(j·s, i·s)`.
    Symmetric,
    /// `acircles`: circle `(i, j)` at `((2j + i mod 2)·s, i·s)`.
    Asymmetric,
}

/// A circle-grid calibration pattern.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pattern {
    /// Layout.
    pub kind: PatternKind,
    /// Number of rows of circles.
    pub rows: u32,
    /// Circles per row.
    pub cols: u32,
    /// Spacing `s`, metres (any unit works; the poses come out in it).
    pub spacing: f64,
}

impl Pattern {
    /// A validated pattern.
    ///
    /// # Errors
    /// [`CalibError::InvalidParameter`] for fewer than 2 rows or columns,
    /// fewer than 6 circles, or a non-positive spacing.
    pub fn new(kind: PatternKind, rows: u32, cols: u32, spacing: f64) -> crate::Result<Self> {
        let p = Self { kind, rows, cols, spacing };
        p.validate()?;
        Ok(p)
    }

    /// Checks the pattern.
    ///
    /// # Errors
    /// As [`Pattern::new`].
    pub fn validate(&self) -> crate::Result<()> {
        if self.rows < 2 || self.cols < 2 || self.rows * self.cols < 6 || self.rows > 1000 || self.cols > 1000 {
            return Err(CalibError::InvalidParameter {
                name: "rows/cols",
                reason: format!("{}×{} is not a usable grid (need ≥ 2 × 2 and ≥ 6 circles)", self.rows, self.cols),
            });
        }
        if !(self.spacing.is_finite() && self.spacing > 0.0) {
            return Err(CalibError::InvalidParameter {
                name: "spacing",
                reason: format!("{} is not a positive spacing", self.spacing),
            });
        }
        Ok(())
    }

    /// Number of circles.
    #[must_use]
    pub fn len(&self) -> usize {
        (self.rows * self.cols) as usize
    }

    /// Always false for a validated pattern.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Integer grid coordinates `(X, Y)` (units of `s`) of circle `(i, j)`.
    fn cell(&self, i: u32, j: u32) -> (i32, i32) {
        match self.kind {
            PatternKind::Symmetric => (j as i32, i as i32),
            PatternKind::Asymmetric => ((2 * j + i % 2) as i32, i as i32),
        }
    }

    /// Object points `(X, Y)` in the board plane (`Z = 0`), in pattern order.
    #[must_use]
    pub fn object_points(&self) -> Vec<[f64; 2]> {
        let mut v = Vec::with_capacity(self.len());
        for i in 0..self.rows {
            for j in 0..self.cols {
                let (x, y) = self.cell(i, j);
                v.push([f64::from(x) * self.spacing, f64::from(y) * self.spacing]);
            }
        }
        v
    }
}

/// Grid-detector parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GridParams {
    /// The blob detector's parameters (polarity included).
    pub blob: BlobParams,
    /// Seeds tried before giving up.
    pub max_seeds: usize,
    /// Largest accepted homography RMS, as a fraction of the median circle
    /// spacing in pixels.
    pub max_homography_rms: f64,
}

impl Default for GridParams {
    fn default() -> Self {
        Self { blob: BlobParams::default(), max_seeds: 12, max_homography_rms: 0.15 }
    }
}

impl GridParams {
    /// Parameters for a polarity, the rest default.
    #[must_use]
    pub fn with_polarity(polarity: Polarity) -> Self {
        Self { blob: BlobParams { polarity, ..BlobParams::default() }, ..Self::default() }
    }
}

/// A detected grid.
#[derive(Debug, Clone, PartialEq)]
pub struct GridDetection {
    /// Image points in pattern order (see the module docs), pixels.
    pub points: Vec<[f64; 2]>,
    /// All blobs the detector found (for drawing and diagnosis).
    pub blobs: Vec<Blob>,
    /// RMS distance of the points from the best plane homography, pixels.
    pub homography_rms_px: f64,
}

/// Reusable scratch for [`detect_grid_into`].
#[derive(Debug, Default, Clone)]
pub struct GridWorkspace {
    blob: BlobWorkspace,
    blobs: Vec<Blob>,
}

/// Detects `pattern` in `img`.
///
/// # Errors
/// [`CalibError::PatternNotFound`] (with `view: None`; see
/// [`CalibError::with_view`]) with the [`GridFailure`] reason, and the
/// blob detector's errors for bad parameters or a tiny image.
pub fn detect_grid(img: &GrayImage, pattern: &Pattern, params: &GridParams) -> crate::Result<GridDetection> {
    let mut ws = GridWorkspace::default();
    detect_grid_into(img, pattern, params, &mut ws)
}

/// [`detect_grid`] with reusable scratch.
///
/// # Errors
/// As [`detect_grid`].
pub fn detect_grid_into(
    img: &GrayImage,
    pattern: &Pattern,
    params: &GridParams,
    ws: &mut GridWorkspace,
) -> crate::Result<GridDetection> {
    pattern.validate()?;
    detect_blobs_into(img, &params.blob, &mut ws.blob, &mut ws.blobs)?;
    let centres: Vec<[f64; 2]> = ws.blobs.iter().map(|b| b.centre).collect();
    match order_grid(&centres, pattern, params) {
        Ok((points, rms)) => Ok(GridDetection { points, blobs: ws.blobs.clone(), homography_rms_px: rms }),
        Err(reason) => Err(CalibError::PatternNotFound { view: None, reason }),
    }
}

fn d2(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)
}

fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// Orders unordered centres into `pattern` (see the module docs). Returns
/// the points in pattern order and the homography RMS.
///
/// # Errors
/// The [`GridFailure`] reason.
pub fn order_grid(
    centres: &[[f64; 2]],
    pattern: &Pattern,
    params: &GridParams,
) -> std::result::Result<(Vec<[f64; 2]>, f64), GridFailure> {
    let expected = pattern.len();
    let n = centres.len();
    if n < expected {
        return Err(GridFailure::TooFewBlobs { found: n, expected });
    }
    // k nearest neighbours (brute force: n is a few hundred at most).
    let k = 8.min(n - 1);
    let knn: Vec<Vec<usize>> = (0..n)
        .map(|i| {
            let mut idx: Vec<usize> = (0..n).filter(|&j| j != i).collect();
            idx.sort_by(|&a, &b| d2(centres[i], centres[a]).total_cmp(&d2(centres[i], centres[b])));
            idx.truncate(k);
            idx
        })
        .collect();
    // Seeds: a nearest-neighbour vector a, the most orthogonal of the next
    // few b, and both opposite neighbours present.
    let mut seeds: Vec<(f64, usize, [f64; 2], [f64; 2])> = Vec::new();
    for i in 0..n {
        if knn[i].len() < 4 {
            continue;
        }
        let a = sub(centres[knn[i][0]], centres[i]);
        let la = a[0].hypot(a[1]);
        let mut best: Option<(f64, [f64; 2])> = None;
        for &j in &knn[i][1..] {
            let b = sub(centres[j], centres[i]);
            let lb = b[0].hypot(b[1]);
            let sin = cross(a, b).abs() / (la * lb);
            if sin < 0.55 || lb > 2.5 * la {
                continue;
            }
            let score = sin / lb;
            if best.is_none_or(|(s, _)| score > s) {
                best = Some((score, b));
            }
        }
        let Some((_, b)) = best else { continue };
        let near = |v: [f64; 2]| {
            let p = [centres[i][0] + v[0], centres[i][1] + v[1]];
            let r2 = 0.35f64.powi(2) * (v[0] * v[0] + v[1] * v[1]);
            knn[i].iter().any(|&j| d2(centres[j], p) < r2)
        };
        let opposite = near([-a[0], -a[1]]) && near([-b[0], -b[1]]);
        let lb = b[0].hypot(b[1]);
        let regularity = 1.0 - (la - lb).abs() / (la + lb);
        seeds.push((if opposite { 1.0 + regularity } else { regularity }, i, a, b));
    }
    seeds.sort_by(|x, y| y.0.total_cmp(&x.0));
    let mut last = GridFailure::NoGrid { blobs: n, expected };
    for &(_, seed, a, b) in seeds.iter().take(params.max_seeds.max(1)) {
        let lattice = grow(centres, seed, a, b);
        if lattice.len() < expected {
            continue;
        }
        match place(centres, &lattice, pattern) {
            Some(points) => {
                let obj = pattern.object_points();
                let spacing_px = median_spacing(&points, pattern);
                let Ok(h) = find_homography(&obj, &points) else { continue };
                let rms = homography_rms(&h, &obj, &points);
                if rms <= params.max_homography_rms * spacing_px {
                    return Ok((points, rms));
                }
                last = GridFailure::Inconsistent { rms_px: rms.round() as u32 };
            }
            None => continue,
        }
    }
    Err(last)
}

/// Median image distance between consecutive points of a row.
fn median_spacing(points: &[[f64; 2]], pattern: &Pattern) -> f64 {
    let c = pattern.cols as usize;
    let mut d: Vec<f64> = Vec::new();
    for (k, p) in points.iter().enumerate() {
        if (k + 1) % c != 0 {
            d.push(d2(*p, points[k + 1]).sqrt());
        }
    }
    d.sort_by(f64::total_cmp);
    let per_step = match pattern.kind {
        PatternKind::Symmetric => 1.0,
        PatternKind::Asymmetric => 2.0,
    };
    d.get(d.len() / 2).copied().unwrap_or(0.0) / per_step
}

/// Region growing on the lattice spanned by `a`, `b` from `seed`.
fn grow(centres: &[[f64; 2]], seed: usize, a: [f64; 2], b: [f64; 2]) -> HashMap<(i32, i32), usize> {
    let mut at: HashMap<(i32, i32), usize> = HashMap::new();
    let mut used = vec![false; centres.len()];
    // Per node: its local basis.
    let mut basis: HashMap<(i32, i32), ([f64; 2], [f64; 2])> = HashMap::new();
    at.insert((0, 0), seed);
    basis.insert((0, 0), (a, b));
    used[seed] = true;
    let mut queue = std::collections::VecDeque::from([(0i32, 0i32)]);
    while let Some(c) = queue.pop_front() {
        let p = centres[at[&c]];
        let (la, lb) = basis[&c];
        for (dm, dn) in [(1, 0), (-1, 0), (0, 1), (0, -1)] {
            let nc = (c.0 + dm, c.1 + dn);
            if at.contains_key(&nc) {
                continue;
            }
            // Continue the step from the opposite neighbour if there is one.
            let back = (c.0 - dm, c.1 - dn);
            let step = match at.get(&back) {
                Some(&j) => sub(p, centres[j]),
                None => {
                    let s = f64::from(dm + dn);
                    if dm != 0 { [la[0] * s, la[1] * s] } else { [lb[0] * s, lb[1] * s] }
                }
            };
            let pred = [p[0] + step[0], p[1] + step[1]];
            let r2 = 0.35f64.powi(2) * (step[0] * step[0] + step[1] * step[1]);
            let mut best: Option<(f64, usize)> = None;
            for (j, q) in centres.iter().enumerate() {
                if used[j] {
                    continue;
                }
                let e = d2(*q, pred);
                if e < r2 && best.is_none_or(|(be, _)| e < be) {
                    best = Some((e, j));
                }
            }
            if let Some((_, j)) = best {
                used[j] = true;
                at.insert(nc, j);
                let v = sub(centres[j], p);
                let s = f64::from(dm + dn);
                let nb = if dm != 0 { ([v[0] * s, v[1] * s], lb) } else { (la, [v[0] * s, v[1] * s]) };
                basis.insert(nc, nb);
                queue.push_back(nc);
            }
        }
    }
    at
}

/// Finds the placement of `pattern` in the lattice (see the module docs).
fn place(centres: &[[f64; 2]], lattice: &HashMap<(i32, i32), usize>, pattern: &Pattern) -> Option<Vec<[f64; 2]>> {
    let (short, det): (&[(i32, i32)], i32) = match pattern.kind {
        PatternKind::Symmetric => (&[(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)], 1),
        PatternKind::Asymmetric => (&[(1, 1), (1, -1), (-1, 1), (-1, -1), (2, 0), (-2, 0), (0, 2), (0, -2)], 2),
    };
    let cells: Vec<(i32, i32)> = (0..pattern.rows)
        .flat_map(|i| (0..pattern.cols).map(move |j| (i, j)))
        .map(|(i, j)| pattern.cell(i, j))
        .collect();
    let c0 = cells[0];
    let last_col = (pattern.cols - 1) as usize;
    let first_of_last_row = ((pattern.rows - 1) * pattern.cols) as usize;
    let mut best: Option<(f64, Vec<[f64; 2]>)> = None;
    let mut seen: Vec<Vec<usize>> = Vec::new();
    for &c1 in short {
        for &c2 in short {
            let d = c1.0 * c2.1 - c1.1 * c2.0;
            if d.abs() != det {
                continue;
            }
            // (X, Y) = m·c1 + n·c2 for lattice (m, n).
            let mapped: HashMap<(i32, i32), usize> =
                lattice.iter().map(|(&(m, n), &idx)| ((m * c1.0 + n * c2.0, m * c1.1 + n * c2.1), idx)).collect();
            for &anchor in mapped.keys() {
                let off = (anchor.0 - c0.0, anchor.1 - c0.1);
                let mut idx = Vec::with_capacity(cells.len());
                for &(x, y) in &cells {
                    match mapped.get(&(x + off.0, y + off.1)) {
                        Some(&k) => idx.push(k),
                        None => break,
                    }
                }
                if idx.len() != cells.len() || seen.contains(&idx) {
                    continue;
                }
                seen.push(idx.clone());
                let pts: Vec<[f64; 2]> = idx.iter().map(|&k| centres[k]).collect();
                // Orientation: pattern x → y turn must match the image's.
                let turn = cross(sub(pts[last_col], pts[0]), sub(pts[first_of_last_row], pts[0]));
                if turn <= 0.0 {
                    continue;
                }
                let key = pts[0][0] + pts[0][1];
                if best.as_ref().is_none_or(|(k, _)| key < *k) {
                    best = Some((key, pts));
                }
            }
        }
    }
    best.map(|(_, p)| p)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rhvm_core::nalgebra::Matrix3;

    fn project(h: &Matrix3<f64>, p: [f64; 2]) -> [f64; 2] {
        crate::homography::apply_homography(h, p)
    }

    fn check(kind: PatternKind, rows: u32, cols: u32, h: &Matrix3<f64>, spurious: &[[f64; 2]]) {
        let pat = Pattern::new(kind, rows, cols, 1.0).unwrap();
        let truth: Vec<[f64; 2]> = pat.object_points().iter().map(|p| project(h, *p)).collect();
        let mut pts = truth.clone();
        pts.extend_from_slice(spurious);
        // Shuffle deterministically.
        let n = pts.len();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by_key(|&i| (i * 7919) % n);
        let shuffled: Vec<[f64; 2]> = order.iter().map(|&i| pts[i]).collect();
        let (got, rms) = order_grid(&shuffled, &pat, &GridParams::default()).unwrap();
        assert!(rms < 1e-6);
        // Up to the pattern's 180° symmetry the order must be the truth's.
        let same = got.iter().zip(&truth).all(|(a, b)| d2(*a, *b) < 1e-12);
        let rev = got.iter().zip(truth.iter().rev()).all(|(a, b)| d2(*a, *b) < 1e-12);
        let symmetric = kind == PatternKind::Symmetric || rows.is_multiple_of(2);
        assert!(same || (symmetric && rev), "{kind:?} {rows}x{cols}: wrong order");
        if !symmetric {
            assert!(same);
        }
    }

    #[test]
    fn orders_grids_under_perspective_with_spurious_blobs() {
        // Strong perspective, rotation, both kinds; spurious points around.
        let hs = [
            Matrix3::new(40.0, 5.0, 100.0, -3.0, 38.0, 80.0, 0.0, 0.0, 1.0),
            Matrix3::new(30.0, -12.0, 300.0, 10.0, 32.0, 60.0, 0.012, -0.008, 1.0),
            Matrix3::new(25.0, 14.0, 200.0, -9.0, 27.0, 250.0, -0.02, 0.01, 1.0),
        ];
        let spurious = [[5.0, 7.0], [600.0, 30.0], [410.0, 470.0], [95.0, 300.0]];
        for h in &hs {
            check(PatternKind::Asymmetric, 4, 11, h, &spurious);
            check(PatternKind::Asymmetric, 11, 4, h, &spurious);
            check(PatternKind::Asymmetric, 5, 6, h, &[]);
            check(PatternKind::Symmetric, 7, 9, h, &spurious);
            check(PatternKind::Symmetric, 6, 6, h, &[]);
        }
    }

    #[test]
    fn failure_reasons() {
        let pat = Pattern::new(PatternKind::Asymmetric, 4, 11, 1.0).unwrap();
        let h = Matrix3::new(40.0, 5.0, 100.0, -3.0, 38.0, 80.0, 0.0, 0.0, 1.0);
        let pts: Vec<[f64; 2]> = pat.object_points().iter().map(|p| project(&h, *p)).collect();
        assert_eq!(
            order_grid(&pts[..30], &pat, &GridParams::default()).unwrap_err(),
            GridFailure::TooFewBlobs { found: 30, expected: 44 }
        );
        // Partial pattern plus clutter: enough blobs but no full grid.
        let mut partial = pts[..40].to_vec();
        partial.extend([[900.0, 900.0], [950.0, 20.0], [10.0, 990.0], [500.0, 999.0], [999.0, 500.0]]);
        assert!(matches!(order_grid(&partial, &pat, &GridParams::default()), Err(GridFailure::NoGrid { .. })));
        assert!(Pattern::new(PatternKind::Symmetric, 1, 5, 1.0).is_err());
        assert!(Pattern::new(PatternKind::Symmetric, 3, 5, -1.0).is_err());
    }
}
