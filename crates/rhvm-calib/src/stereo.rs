//! Stereo calibration and Bouguet rectification (thesis §3.2.2; Bradski &
//! Kaehler, *Learning OpenCV*, ch. 12), for cameras of any two sizes and
//! aspect ratios (a 4:3 thermal camera beside a 16:9 HD camera, thesis
//! Fig. 3.11).
//!
//! **Calibration.** Each camera is calibrated alone ([`calibrate_camera`]).
//! Each view then gives `R_k = R2_k·R1_kᵀ`, `t_k = t2_k − R_k·t1_k`; the
//! start is the median rotation vector and translation. A joint
//! Levenberg–Marquardt refinement over `R`, `T` and the left board poses
//! (intrinsics fixed, OpenCV's `CALIB_FIX_INTRINSIC`) minimises the
//! reprojection error in both cameras. The convention is OpenCV's and the
//! simulator's: `X_right = R·X_left + T`.
//!
//! **Rectification** (Bouguet): each camera is turned by half of `R`
//! (`r_r = rodrigues(−om/2)`, `R1 = W·r_rᵀ`... in OpenCV's notation
//! `R1 = W·r_r⁻¹`, `R2 = W·r_r`), then both by the `W` that takes the
//! baseline onto the x axis (or the y axis for a vertical rig). Both
//! rectified cameras get the same focal length `f` ([`RectifyOptions`]) and
//! the same `cy` (`cx` for a vertical rig), so that a scene point has the
//! same row in both. The common rows are those both cameras see (the
//! overlap of their rectified vertical extents); the columns of each
//! rectified image cover its own camera's horizontal extent, so two
//! cameras of different aspect ratios keep their own widths.

use crate::error::CalibError;
use crate::lm::{LeastSquaresProblem, levenberg_marquardt};
use crate::zhang::{
    BoardPose, Calibration, CalibrationOptions, Intr, PlanarView, calibrate_camera, check_views, intr_from_camera,
    project, rodrigues,
};
use rhvm_core::CameraIntrinsics;
use rhvm_core::nalgebra::{DMatrix, DVector, Matrix3, Matrix3x4, Matrix4, Point2, Rotation3, Vector3};

/// The result of [`calibrate_stereo`].
#[derive(Debug, Clone, PartialEq)]
pub struct StereoCalibration {
    /// The left camera's own calibration.
    pub left: Calibration,
    /// The right camera's own calibration.
    pub right: Calibration,
    /// `R` with `X_right = R·X_left + T`.
    pub rotation: Matrix3<f64>,
    /// `T`, in the unit of the object points.
    pub translation: Vector3<f64>,
    /// RMS reprojection error over both cameras after the joint refinement
    /// (OpenCV's definition), pixels.
    pub rms_px: f64,
    /// The refined left board poses.
    pub poses: Vec<BoardPose>,
}

struct Joint<'a> {
    left: &'a [PlanarView],
    right: &'a [PlanarView],
    kl: Intr,
    kr: Intr,
    offsets: Vec<usize>,
}

impl Joint<'_> {
    fn view(&self, v: usize, rt: &[f64], pose: &[f64], out: &mut [f64]) -> crate::Result<()> {
        let r1 = rodrigues(&pose[..3]);
        let t1 = Vector3::new(pose[3], pose[4], pose[5]);
        let rs = rodrigues(&rt[..3]);
        let r2 = rs * r1;
        let t2 = rs * t1 + Vector3::new(rt[3], rt[4], rt[5]);
        let mut k = 0;
        let behind = || CalibError::Degenerate { view: Some(v), reason: "a board point fell behind a camera".into() };
        for (intr, r, t, view) in [(&self.kl, &r1, t1, &self.left[v]), (&self.kr, &r2, t2, &self.right[v])] {
            let t = [t.x, t.y, t.z];
            for (o, im) in view.object.iter().zip(&view.image) {
                let p = project(intr, r, &t, *o).ok_or_else(behind)?;
                out[k] = p[0] - im[0];
                out[k + 1] = p[1] - im[1];
                k += 2;
            }
        }
        Ok(())
    }
}

impl LeastSquaresProblem for Joint<'_> {
    fn num_residuals(&self) -> usize {
        self.offsets[self.left.len()]
    }

    fn residuals(&self, x: &DVector<f64>, r: &mut DVector<f64>) -> crate::Result<()> {
        let xs = x.as_slice();
        for v in 0..self.left.len() {
            let (a, b) = (self.offsets[v], self.offsets[v + 1]);
            self.view(v, &xs[..6], &xs[6 + 6 * v..12 + 6 * v], &mut r.as_mut_slice()[a..b])?;
        }
        Ok(())
    }

    fn jacobian(&self, x: &DVector<f64>, _r: &DVector<f64>, jac: &mut DMatrix<f64>) -> crate::Result<()> {
        jac.fill(0.0);
        let mut xs = x.as_slice().to_vec();
        let mut bp = Vec::new();
        let mut bm = Vec::new();
        for v in 0..self.left.len() {
            let (a, b) = (self.offsets[v], self.offsets[v + 1]);
            bp.resize(b - a, 0.0);
            bm.resize(b - a, 0.0);
            for q in (0..6).chain(6 + 6 * v..12 + 6 * v) {
                let h = 1e-7 * xs[q].abs().max(1e-2);
                let orig = xs[q];
                xs[q] = orig + h;
                self.view(v, &xs[..6], &xs[6 + 6 * v..12 + 6 * v], &mut bp)?;
                xs[q] = orig - h;
                self.view(v, &xs[..6], &xs[6 + 6 * v..12 + 6 * v], &mut bm)?;
                xs[q] = orig;
                for i in 0..b - a {
                    jac[(a + i, q)] = (bp[i] - bm[i]) / (2.0 * h);
                }
            }
        }
        Ok(())
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Calibrates a stereo pair from views of the same board in both cameras
/// (view `k` of `left` and of `right` taken at the same time).
///
/// # Errors
/// [`CalibError::InvalidParameter`] if the view lists differ in length;
/// anything [`calibrate_camera`] returns for either camera.
pub fn calibrate_stereo(
    left: &[PlanarView],
    right: &[PlanarView],
    left_size: (u32, u32),
    right_size: (u32, u32),
    opts: &CalibrationOptions,
) -> crate::Result<StereoCalibration> {
    if left.len() != right.len() {
        return Err(CalibError::InvalidParameter {
            name: "views",
            reason: format!("{} left views but {} right views", left.len(), right.len()),
        });
    }
    check_views(left, 2)?;
    check_views(right, 2)?;
    let cl = calibrate_camera(left, left_size.0, left_size.1, opts)?;
    let cr = calibrate_camera(right, right_size.0, right_size.1, opts)?;
    let mut rv = [Vec::new(), Vec::new(), Vec::new()];
    let mut tv = [Vec::new(), Vec::new(), Vec::new()];
    for (pl, pr) in cl.poses.iter().zip(&cr.poses) {
        let r = pr.rotation_matrix() * pl.rotation_matrix().transpose();
        let t = Vector3::from(pr.translation) - r * Vector3::from(pl.translation);
        let om = Rotation3::from_matrix_unchecked(r).scaled_axis();
        for c in 0..3 {
            rv[c].push(om[c]);
            tv[c].push(t[c]);
        }
    }
    let mut x0: Vec<f64> = rv.into_iter().map(median).collect();
    x0.extend(tv.into_iter().map(median));
    for p in &cl.poses {
        x0.extend(p.rotation.iter().chain(&p.translation));
    }
    let mut offsets = vec![0];
    for (l, r) in left.iter().zip(right) {
        offsets.push(offsets[offsets.len() - 1] + 2 * (l.object.len() + r.object.len()));
    }
    let problem = Joint { left, right, kl: intr_from_camera(&cl.camera), kr: intr_from_camera(&cr.camera), offsets };
    let rep = levenberg_marquardt(&problem, DVector::from_vec(x0), &opts.lm)?;
    let x = rep.x.as_slice();
    let rotation = rodrigues(&x[..3]);
    let translation = Vector3::new(x[3], x[4], x[5]);
    let poses = (0..left.len())
        .map(|v| {
            let p = &x[6 + 6 * v..12 + 6 * v];
            BoardPose { rotation: [p[0], p[1], p[2]], translation: [p[3], p[4], p[5]] }
        })
        .collect();
    let n_pts = rep.residuals.len() / 2;
    let rms_px = (rep.residuals.norm_squared() / n_pts as f64).sqrt();
    Ok(StereoCalibration { left: cl, right: cr, rotation, translation, rms_px, poses })
}

/// The focal length of the rectified cameras.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum RectifiedFocal {
    /// The smallest of the four focal lengths (no camera is upsampled;
    /// OpenCV's choice).
    #[default]
    Min,
    /// The largest (no camera loses resolution).
    Max,
    /// A given focal length, pixels.
    Fixed(f64),
}

/// Rectification options.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RectifyOptions {
    /// The rectified focal length.
    pub focal: RectifiedFocal,
}

/// The result of [`rectify_stereo`].
#[derive(Debug, Clone, PartialEq)]
pub struct Rectification {
    /// Rotation from the left camera to the left rectified frame.
    pub r1: Matrix3<f64>,
    /// Rotation from the right camera to the right rectified frame.
    pub r2: Matrix3<f64>,
    /// The rectified left camera (no distortion; its own size).
    pub left: CameraIntrinsics,
    /// The rectified right camera.
    pub right: CameraIntrinsics,
    /// `P1 = K1'·[I | 0]`.
    pub p1: Matrix3x4<f64>,
    /// `P2 = K2'·[I | R2·T]`.
    pub p2: Matrix3x4<f64>,
    /// Homography on *undistorted* left pixels: `K1'·R1·K1⁻¹`.
    pub h1: Matrix3<f64>,
    /// Homography on undistorted right pixels: `K2'·R2·K2⁻¹`.
    pub h2: Matrix3<f64>,
    /// Disparity-to-depth matrix (horizontal rigs): `[u, v, d, 1] ↦ X·w`
    /// with `d = u_left − u_right`.
    pub q: Matrix4<f64>,
    /// True for a vertical rig (columns agree instead of rows).
    pub vertical: bool,
}

impl Rectification {
    /// The rectified pixel of a (distorted) pixel of the left (`true`) or
    /// right camera, through its original calibration.
    ///
    /// # Errors
    /// Core errors if the pixel cannot be undistorted;
    /// [`CalibError::Degenerate`] if it maps behind the rectified camera.
    pub fn rectify_point(&self, camera: &CameraIntrinsics, left: bool, px: [f64; 2]) -> crate::Result<[f64; 2]> {
        let ray = camera.ray_from_pixel(Point2::new(px[0], px[1]))?;
        let (r, k) = if left { (&self.r1, &self.left) } else { (&self.r2, &self.right) };
        let q = r * ray;
        if q.z <= 0.0 {
            return Err(CalibError::Degenerate { view: None, reason: "point maps behind the rectified camera".into() });
        }
        Ok([k.fx * q.x / q.z + k.cx, k.fy * q.y / q.z + k.cy])
    }
}

/// Rectified normalised extent `[x0, y0, x1, y1]` of a camera's image
/// border, seen through rotation `r`.
fn extent(camera: &CameraIntrinsics, r: &Matrix3<f64>) -> crate::Result<[f64; 4]> {
    let (w, h) = (f64::from(camera.width) - 1.0, f64::from(camera.height) - 1.0);
    let mut e = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];
    let n = 16;
    for k in 0..=n {
        let s = f64::from(k) / f64::from(n);
        for (u, v) in [(s * w, 0.0), (s * w, h), (0.0, s * h), (w, s * h)] {
            let q = r * camera.ray_from_pixel(Point2::new(u, v))?;
            if q.z <= 1e-6 {
                return Err(CalibError::Degenerate {
                    view: None,
                    reason: "the cameras are turned too far apart to rectify".into(),
                });
            }
            let (x, y) = (q.x / q.z, q.y / q.z);
            e = [e[0].min(x), e[1].min(y), e[2].max(x), e[3].max(y)];
        }
    }
    Ok(e)
}

/// Bouguet rectification (see the module docs) of two calibrated cameras
/// with `X_right = R·X_left + T`.
///
/// # Errors
/// [`CalibError::Degenerate`] for a zero baseline, cameras whose views do
/// not overlap or that cannot be turned parallel; core errors for invalid
/// intrinsics; [`CalibError::InvalidParameter`] for a bad fixed focal.
pub fn rectify_stereo(
    left: &CameraIntrinsics,
    right: &CameraIntrinsics,
    rotation: &Matrix3<f64>,
    translation: &Vector3<f64>,
    opts: &RectifyOptions,
) -> crate::Result<Rectification> {
    left.validate()?;
    right.validate()?;
    if rotation.iter().chain(translation.iter()).any(|v| !v.is_finite()) {
        return Err(CalibError::NonFinite { what: "R or T", view: None });
    }
    let nt = translation.norm();
    if nt <= 1e-12 {
        return Err(CalibError::Degenerate { view: None, reason: "zero baseline".into() });
    }
    let om = Rotation3::from_matrix_unchecked(*rotation).scaled_axis();
    let r_r = rodrigues(&[-0.5 * om.x, -0.5 * om.y, -0.5 * om.z]);
    let t = r_r * translation;
    let vertical = t.y.abs() > t.x.abs();
    let idx = usize::from(vertical);
    let c = t[idx];
    let mut uu = Vector3::zeros();
    uu[idx] = if c > 0.0 { 1.0 } else { -1.0 };
    let ww = t.cross(&uu);
    let nw = ww.norm();
    let w_r = if nw > 0.0 {
        rodrigues((ww * ((c.abs() / nt).clamp(-1.0, 1.0).acos() / nw)).as_slice())
    } else {
        Matrix3::identity()
    };
    let r1 = w_r * r_r.transpose();
    let r2 = w_r * r_r;
    let f = match opts.focal {
        RectifiedFocal::Min => left.fx.min(left.fy).min(right.fx).min(right.fy),
        RectifiedFocal::Max => left.fx.max(left.fy).max(right.fx).max(right.fy),
        RectifiedFocal::Fixed(f) => {
            if !(f.is_finite() && f > 0.0) {
                return Err(CalibError::InvalidParameter {
                    name: "focal",
                    reason: format!("{f} is not a focal length"),
                });
            }
            f
        }
    };
    let el = extent(left, &r1)?;
    let er = extent(right, &r2)?;
    // Common axis (y for horizontal rigs): the overlap of both extents.
    let (a, b) = if vertical { (0, 2) } else { (1, 3) };
    let lo = el[a].max(er[a]);
    let hi = el[b].min(er[b]);
    if hi <= lo {
        return Err(CalibError::Degenerate { view: None, reason: "the rectified views do not overlap".into() });
    }
    let common_len = ((hi - lo) * f).ceil().max(1.0);
    let common_c = -lo * f;
    let make = |e: &[f64; 4]| -> crate::Result<CameraIntrinsics> {
        let (oa, ob) = if vertical { (1, 3) } else { (0, 2) };
        let own_len = ((e[ob] - e[oa]) * f).ceil().clamp(1.0, 65535.0);
        let own_c = -e[oa] * f;
        let cl = common_len.min(65535.0);
        let k = if vertical {
            CameraIntrinsics::new(f, f, common_c, own_c, cl as u32, own_len as u32)?
        } else {
            CameraIntrinsics::new(f, f, own_c, common_c, own_len as u32, cl as u32)?
        };
        Ok(k)
    };
    let kl = make(&el)?;
    let kr = make(&er)?;
    let t2 = r2 * translation;
    let mut p1 = Matrix3x4::zeros();
    p1.fixed_view_mut::<3, 3>(0, 0).copy_from(&kl.matrix());
    let mut p2 = Matrix3x4::zeros();
    p2.fixed_view_mut::<3, 3>(0, 0).copy_from(&kr.matrix());
    p2.set_column(3, &(kr.matrix() * t2));
    let inv = |k: &CameraIntrinsics| k.matrix().try_inverse().unwrap_or_else(Matrix3::identity);
    let h1 = kl.matrix() * r1 * inv(left);
    let h2 = kr.matrix() * r2 * inv(right);
    let tx = t2[idx];
    let q = Matrix4::new(
        1.0,
        0.0,
        0.0,
        -kl.cx,
        0.0,
        1.0,
        0.0,
        -kl.cy,
        0.0,
        0.0,
        0.0,
        f,
        0.0,
        0.0,
        -1.0 / tx,
        (kl.cx - kr.cx) / tx,
    );
    Ok(Rectification { r1, r2, left: kl, right: kr, p1, p2, h1, h2, q, vertical })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rhvm_core::Distortion;

    #[test]
    fn rectified_rows_agree_for_exact_rig_of_different_sizes() {
        let l = CameraIntrinsics::with_distortion(
            1100.0,
            1100.0,
            640.0,
            360.0,
            1280,
            720,
            Distortion { k1: -0.1, ..Distortion::NONE },
        )
        .unwrap();
        let r = CameraIntrinsics::with_distortion(
            520.0,
            518.0,
            318.0,
            243.0,
            640,
            480,
            Distortion { k1: -0.2, k2: 0.05, ..Distortion::NONE },
        )
        .unwrap();
        let rot = rodrigues(&[0.01, -0.05, 0.02]);
        let t = Vector3::new(-0.3, 0.01, 0.005);
        let rect = rectify_stereo(&l, &r, &rot, &t, &RectifyOptions::default()).unwrap();
        assert!(!rect.vertical);
        assert_eq!(rect.left.height, rect.right.height);
        assert!(rect.left.width != rect.right.width);
        for k in 0..50 {
            let a = f64::from(k);
            let x = Vector3::new(-0.5 + 0.02 * a, -0.3 + 0.013 * a, 3.0 + 0.1 * a);
            let xr = rot * x + t;
            let pl = l.project(&x).unwrap();
            let pr = r.project(&xr).unwrap();
            let ql = rect.rectify_point(&l, true, [pl.x, pl.y]).unwrap();
            let qr = rect.rectify_point(&r, false, [pr.x, pr.y]).unwrap();
            assert!((ql[1] - qr[1]).abs() < 1e-6, "rows {} vs {}", ql[1], qr[1]);
        }
        assert!(rectify_stereo(&l, &r, &rot, &Vector3::zeros(), &RectifyOptions::default()).is_err());
    }
}
