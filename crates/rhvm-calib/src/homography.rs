//! Plane-to-image homographies by the normalised DLT (Hartley 1997).
//!
//! Both point sets are translated to their centroid and scaled to a mean
//! distance of √2; the 2N×9 DLT system `A·h = 0` is solved by the right
//! singular vector of the smallest singular value; the result is
//! denormalised and scaled to `H[2][2] = 1` where possible.

use crate::error::CalibError;
use rhvm_core::nalgebra::{DMatrix, Matrix3, Vector3};

/// The similarity that moves `pts` to zero mean and √2 mean distance.
fn normaliser(pts: &[[f64; 2]]) -> Option<Matrix3<f64>> {
    let n = pts.len() as f64;
    let (mx, my) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p[0], a.1 + p[1]));
    let (mx, my) = (mx / n, my / n);
    let d = pts.iter().map(|p| (p[0] - mx).hypot(p[1] - my)).sum::<f64>() / n;
    if !(d > 1e-12 && d.is_finite()) {
        return None;
    }
    let s = std::f64::consts::SQRT_2 / d;
    Some(Matrix3::new(s, 0.0, -s * mx, 0.0, s, -s * my, 0.0, 0.0, 1.0))
}

fn apply(t: &Matrix3<f64>, p: [f64; 2]) -> [f64; 2] {
    let v = t * Vector3::new(p[0], p[1], 1.0);
    [v.x / v.z, v.y / v.z]
}

/// The homography `H` with `dst ≃ H·src` (normalised DLT, ≥ 4 points).
///
/// # Errors
/// [`CalibError::TooFewViews`]-style [`CalibError::Degenerate`] for fewer
/// than 4 points, coincident or collinear points, or non-finite input.
pub fn find_homography(src: &[[f64; 2]], dst: &[[f64; 2]]) -> crate::Result<Matrix3<f64>> {
    if src.len() != dst.len() || src.len() < 4 {
        return Err(CalibError::Degenerate {
            view: None,
            reason: format!("a homography needs ≥ 4 point pairs, got {} and {}", src.len(), dst.len()),
        });
    }
    if src.iter().chain(dst).any(|p| !(p[0].is_finite() && p[1].is_finite())) {
        return Err(CalibError::NonFinite { what: "point coordinates", view: None });
    }
    let degenerate = || CalibError::Degenerate { view: None, reason: "coincident or collinear points".into() };
    let ts = normaliser(src).ok_or_else(degenerate)?;
    let td = normaliser(dst).ok_or_else(degenerate)?;
    let n = src.len();
    let mut a = DMatrix::zeros(2 * n, 9);
    for (i, (s, d)) in src.iter().zip(dst).enumerate() {
        let [x, y] = apply(&ts, *s);
        let [u, v] = apply(&td, *d);
        let r = 2 * i;
        a.row_mut(r).copy_from_slice(&[-x, -y, -1.0, 0.0, 0.0, 0.0, u * x, u * y, u]);
        a.row_mut(r + 1).copy_from_slice(&[0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v]);
    }
    // Smallest eigenvector of AᵀA (9×9): cheaper than the SVD of A.
    let ata = a.tr_mul(&a);
    let eig = ata.symmetric_eigen();
    let (imin, _) =
        eig.eigenvalues.iter().enumerate().fold((0, f64::INFINITY), |b, (i, &v)| if v < b.1 { (i, v) } else { b });
    let mut sorted: Vec<f64> = eig.eigenvalues.iter().copied().collect();
    sorted.sort_by(f64::total_cmp);
    // A second (near-)zero eigenvalue means the points do not fix H.
    if sorted[1] <= 1e-10 * sorted[8].max(1e-300) {
        return Err(degenerate());
    }
    let h = eig.eigenvectors.column(imin);
    let hn = Matrix3::new(h[0], h[1], h[2], h[3], h[4], h[5], h[6], h[7], h[8]);
    let tdi = td.try_inverse().ok_or_else(degenerate)?;
    let mut hm = tdi * hn * ts;
    let s = if hm[(2, 2)].abs() > 1e-12 { hm[(2, 2)] } else { hm.norm() };
    hm /= s;
    if hm.iter().any(|v| !v.is_finite()) {
        return Err(degenerate());
    }
    Ok(hm)
}

/// Maps `p` through `h`.
#[must_use]
pub fn apply_homography(h: &Matrix3<f64>, p: [f64; 2]) -> [f64; 2] {
    apply(h, p)
}

/// RMS transfer error `√(Σ‖dst − H·src‖²/N)` in `dst` units.
#[must_use]
pub fn homography_rms(h: &Matrix3<f64>, src: &[[f64; 2]], dst: &[[f64; 2]]) -> f64 {
    let n = src.len().max(1) as f64;
    let s: f64 = src
        .iter()
        .zip(dst)
        .map(|(s, d)| {
            let q = apply(h, *s);
            (q[0] - d[0]).powi(2) + (q[1] - d[1]).powi(2)
        })
        .sum();
    (s / n).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_exact_homography() {
        let h = Matrix3::new(1.2, 0.1, 300.0, -0.05, 0.9, 200.0, 1e-4, -2e-4, 1.0);
        let src: Vec<[f64; 2]> = (0..20).map(|i| [f64::from(i % 5) * 10.0, f64::from(i / 5) * 10.0]).collect();
        let dst: Vec<[f64; 2]> = src.iter().map(|p| apply(&h, *p)).collect();
        let est = find_homography(&src, &dst).unwrap();
        assert!((est - h).amax() < 1e-9 * h.amax(), "{est}");
        assert!(homography_rms(&est, &src, &dst) < 1e-9);
    }

    #[test]
    fn degenerate_inputs() {
        let line: Vec<[f64; 2]> = (0..6).map(|i| [f64::from(i), 2.0 * f64::from(i)]).collect();
        assert!(matches!(find_homography(&line, &line), Err(CalibError::Degenerate { .. })));
        assert!(find_homography(&line[..3], &line[..3]).is_err());
        let mut bad = line.clone();
        bad[0][0] = f64::NAN;
        assert!(matches!(find_homography(&bad, &line), Err(CalibError::NonFinite { .. })));
    }
}
