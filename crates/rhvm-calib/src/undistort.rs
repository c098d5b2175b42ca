//! Undistortion and rectification maps, bilinear remapping, and a measure
//! of how well an estimated lens model matches another.
//!
//! A [`RemapTable`] stores, for every pixel of the output image, where to
//! sample the source image (OpenCV's `initUndistortRectifyMap`): the output
//! pixel is back-projected through the new (distortion-free) camera,
//! rotated by `Rᵀ` into the source camera (identity for plain undistortion,
//! the rectifying rotation for stereo), distorted and projected with the
//! source camera. [`RemapTable::remap_into`] then samples bilinearly.

use crate::error::CalibError;
use crate::homography::{apply_homography, find_homography};
use rhvm_core::nalgebra::{Matrix3, Point2, Vector3};
use rhvm_core::{CameraIntrinsics, GrayImage};

/// A per-pixel sampling map (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct RemapTable {
    width: u32,
    height: u32,
    /// Source x per output pixel (NaN: outside the source camera's view).
    map_x: Vec<f32>,
    /// Source y per output pixel.
    map_y: Vec<f32>,
}

impl RemapTable {
    /// The map that undistorts `camera` into `new_camera` (no distortion is
    /// used from `new_camera`; its size is the output size).
    ///
    /// # Errors
    /// Core errors for invalid intrinsics.
    pub fn undistort(camera: &CameraIntrinsics, new_camera: &CameraIntrinsics) -> crate::Result<Self> {
        Self::rectify(camera, &Matrix3::identity(), new_camera)
    }

    /// The map for a rectified view: output pixel → ray in the rectified
    /// frame → `Rᵀ·ray` in `camera`'s frame → distorted source pixel.
    ///
    /// # Errors
    /// Core errors for invalid intrinsics; [`CalibError::NonFinite`] for a
    /// non-finite rotation.
    pub fn rectify(
        camera: &CameraIntrinsics,
        rotation: &Matrix3<f64>,
        new_camera: &CameraIntrinsics,
    ) -> crate::Result<Self> {
        camera.validate()?;
        new_camera.validate()?;
        if rotation.iter().any(|v| !v.is_finite()) {
            return Err(CalibError::NonFinite { what: "rectifying rotation", view: None });
        }
        let rt = rotation.transpose();
        let (w, h) = (new_camera.width, new_camera.height);
        let n = (w as usize) * (h as usize);
        let mut map_x = Vec::with_capacity(n);
        let mut map_y = Vec::with_capacity(n);
        for v in 0..h {
            let y = (f64::from(v) - new_camera.cy) / new_camera.fy;
            for u in 0..w {
                let x = (f64::from(u) - new_camera.cx) / new_camera.fx;
                let r = rt * Vector3::new(x, y, 1.0);
                if r.z <= 1e-9 {
                    map_x.push(f32::NAN);
                    map_y.push(f32::NAN);
                    continue;
                }
                let p = camera.pixel_from_normalized(Point2::new(r.x / r.z, r.y / r.z));
                map_x.push(p.x as f32);
                map_y.push(p.y as f32);
            }
        }
        Ok(Self { width: w, height: h, map_x, map_y })
    }

    /// Output size `(width, height)`.
    #[must_use]
    pub fn dimensions(&self) -> (u32, u32) {
        (self.width, self.height)
    }

    /// The source position sampled for output pixel `(u, v)` (NaN outside).
    ///
    /// # Panics
    /// If `(u, v)` is outside the map (a programmer error).
    #[must_use]
    pub fn source_of(&self, u: u32, v: u32) -> [f32; 2] {
        let i = (v as usize) * (self.width as usize) + u as usize;
        [self.map_x[i], self.map_y[i]]
    }

    /// Remaps `src` into `dst` (of the map's size) by bilinear sampling;
    /// pixels whose source is outside `src` get `fill`.
    ///
    /// # Errors
    /// [`CalibError::InvalidImage`] if `dst` is not the map's size or `src`
    /// is empty.
    pub fn remap_into(&self, src: &GrayImage, dst: &mut GrayImage, fill: u8) -> crate::Result<()> {
        if dst.dimensions() != (self.width, self.height) {
            let (w, h) = dst.dimensions();
            return Err(CalibError::InvalidImage {
                view: None,
                width: w,
                height: h,
                reason: "output is not the map's size",
            });
        }
        let (sw, sh) = src.dimensions();
        if sw < 2 || sh < 2 {
            return Err(CalibError::InvalidImage {
                view: None,
                width: sw,
                height: sh,
                reason: "source smaller than 2×2",
            });
        }
        let s: &[u8] = src.as_raw();
        let out: &mut [u8] = dst.as_mut();
        let (swf, shf) = ((sw - 1) as f32, (sh - 1) as f32);
        let stride = sw as usize;
        for ((o, &x), &y) in out.iter_mut().zip(&self.map_x).zip(&self.map_y) {
            if !(x >= 0.0 && y >= 0.0 && x <= swf && y <= shf) {
                *o = fill;
                continue;
            }
            let x0 = (x as usize).min(sw as usize - 2);
            let y0 = (y as usize).min(sh as usize - 2);
            let (fx, fy) = (x - x0 as f32, y - y0 as f32);
            let i = y0 * stride + x0;
            let (a, b, c, d) =
                (f32::from(s[i]), f32::from(s[i + 1]), f32::from(s[i + stride]), f32::from(s[i + stride + 1]));
            let top = a + (b - a) * fx;
            let bot = c + (d - c) * fx;
            *o = (top + (bot - top) * fy + 0.5).clamp(0.0, 255.0) as u8;
        }
        Ok(())
    }

    /// [`RemapTable::remap_into`] into a new image.
    ///
    /// # Errors
    /// As [`RemapTable::remap_into`].
    pub fn remap(&self, src: &GrayImage, fill: u8) -> crate::Result<GrayImage> {
        let mut dst = GrayImage::new(self.width, self.height);
        self.remap_into(src, &mut dst, fill)?;
        Ok(dst)
    }
}

/// How far an estimated lens model is from a reference one, over the
/// whole image: both undistort a grid of pixels (every `step_px`); the
/// best homography between the two undistorted sets is removed (a
/// difference of `K`, or of the camera's orientation, is projective and
/// harmless once undistorted) and the residual is returned as
/// `(rms_px, max_px)` in the reference's undistorted pixels.
///
/// # Errors
/// [`CalibError::InvalidParameter`] for different image sizes or a step
/// below 1; core errors if a pixel cannot be undistorted.
pub fn undistortion_residual(
    estimate: &CameraIntrinsics,
    reference: &CameraIntrinsics,
    step_px: u32,
) -> crate::Result<(f64, f64)> {
    let roi = [0.0, 0.0, f64::from(reference.width), f64::from(reference.height)];
    undistortion_residual_in(estimate, reference, step_px, roi)
}

/// [`undistortion_residual`] over the pixels inside `roi = [x0, y0, x1, y1]`
/// only (for example the part of the image the calibration views covered).
///
/// # Errors
/// As [`undistortion_residual`], and [`CalibError::InvalidParameter`] if
/// fewer than 4 grid pixels fall inside `roi`.
pub fn undistortion_residual_in(
    estimate: &CameraIntrinsics,
    reference: &CameraIntrinsics,
    step_px: u32,
    roi: [f64; 4],
) -> crate::Result<(f64, f64)> {
    if (estimate.width, estimate.height) != (reference.width, reference.height) || step_px == 0 {
        return Err(CalibError::InvalidParameter {
            name: "undistortion_residual",
            reason: "the cameras must have the same size and the step must be ≥ 1".into(),
        });
    }
    let mut a = Vec::new();
    let mut b = Vec::new();
    let mut v = 0;
    while v < reference.height {
        let mut u = 0;
        while u < reference.width {
            let p = Point2::new(f64::from(u), f64::from(v));
            if p.x < roi[0] || p.y < roi[1] || p.x > roi[2] || p.y > roi[3] {
                u += step_px;
                continue;
            }
            let e = estimate.undistort_pixel(p)?;
            let r = reference.undistort_pixel(p)?;
            a.push([e.x, e.y]);
            b.push([r.x, r.y]);
            u += step_px;
        }
        v += step_px;
    }
    if a.len() < 4 {
        return Err(CalibError::InvalidParameter { name: "roi", reason: "fewer than 4 grid pixels inside".into() });
    }
    let h = find_homography(&a, &b)?;
    let mut s2 = 0.0;
    let mut mx: f64 = 0.0;
    for (p, q) in a.iter().zip(&b) {
        let m = apply_homography(&h, *p);
        let e = (m[0] - q[0]).hypot(m[1] - q[1]);
        s2 += e * e;
        mx = mx.max(e);
    }
    Ok(((s2 / a.len() as f64).sqrt(), mx))
}

#[cfg(test)]
mod tests {
    use super::*;
    use rhvm_core::Distortion;

    #[test]
    fn undistort_map_inverts_distortion() {
        let cam = CameraIntrinsics::with_distortion(
            300.0,
            300.0,
            80.0,
            60.0,
            160,
            120,
            Distortion { k1: -0.3, k2: 0.1, p1: 0.001, p2: 0.0, k3: 0.0 },
        )
        .unwrap();
        let ideal = CameraIntrinsics::new(300.0, 300.0, 80.0, 60.0, 160, 120).unwrap();
        let map = RemapTable::undistort(&cam, &ideal).unwrap();
        // A point drawn where the distorted camera sees it lands, after
        // remapping, where the ideal camera would see it.
        for (u, v) in [(10u32, 12u32), (150, 100), (80, 60), (3, 110)] {
            let s = map.source_of(u, v);
            let back = cam.undistort_pixel(Point2::new(f64::from(s[0]), f64::from(s[1]))).unwrap();
            assert!((back.x - f64::from(u)).abs() < 1e-3 && (back.y - f64::from(v)).abs() < 1e-3);
        }
        // Remap of a constant image is constant where sampled inside.
        let src = GrayImage::from_pixel(160, 120, rhvm_core::image::Luma([77]));
        let out = map.remap(&src, 0).unwrap();
        assert_eq!(out.get_pixel(80, 60)[0], 77);
        assert!(map.remap_into(&src, &mut GrayImage::new(3, 3), 0).is_err());
    }

    #[test]
    fn residual_is_zero_for_projectively_equal_models() {
        let d = Distortion { k1: -0.15, k2: 0.05, p1: 0.0, p2: 0.0, k3: 0.0 };
        let a = CameraIntrinsics::with_distortion(500.0, 500.0, 320.0, 240.0, 640, 480, d).unwrap();
        let (rms, mx) = undistortion_residual(&a, &a, 16).unwrap();
        assert!(rms < 1e-9 && mx < 1e-9);
        let b = CameraIntrinsics::with_distortion(500.0, 500.0, 320.0, 240.0, 640, 480, Distortion { k1: -0.10, ..d })
            .unwrap();
        let (rms, mx) = undistortion_residual(&b, &a, 16).unwrap();
        assert!(rms > 0.5 && mx > rms, "{rms} {mx}");
    }
}
