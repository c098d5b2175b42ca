//! The quick pin-hole calibration of thesis §3.2.1.1 (eqs. 3.1–3.6): two or
//! three red targets (or red LEDs) of known separation `X` at a known
//! distance `Z`.
//!
//! Each target is found by seeded region growing on colour distance: the
//! seed is the pixel whose RGB vector is closest to pure red; the region
//! grows over 4-connected pixels whose distance to red is below
//! [`RedTargetParams::max_colour_distance`]; its centre of mass is the
//! target's centre. The region is then excluded and the search repeated.
//!
//! With the centres' pixel separation `x_px` (eq. 3.3), the focal length in
//! pixels is `f = x_px·Z/X` (eqs. 3.1, 3.4 with `D_mm/D_px` cancelled) and
//! the field of view across a span of `D_px` pixels is
//! `FOV = 2·atan(D_px·X / (2·x_px·Z))` (eq. 3.6). With three targets the
//! three pair separations are averaged.

use crate::error::CalibError;
use rhvm_core::RgbImage;

/// Parameters of the red-target finder.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RedTargetParams {
    /// Number of targets to find (2 or 3).
    pub count: usize,
    /// Largest Euclidean RGB distance to pure red `(255, 0, 0)` of a target
    /// pixel.
    pub max_colour_distance: f64,
    /// Smallest region, pixels.
    pub min_area: usize,
}

impl Default for RedTargetParams {
    fn default() -> Self {
        Self { count: 3, max_colour_distance: 120.0, min_area: 4 }
    }
}

/// The result of [`pinhole_from_red_targets`].
#[derive(Debug, Clone, PartialEq)]
pub struct PinholeEstimate {
    /// Target centres, pixels, in the order found.
    pub centres: Vec<[f64; 2]>,
    /// Mean pixel separation `x_px` (eq. 3.3).
    pub separation_px: f64,
    /// Focal length, pixels (eq. 3.4).
    pub focal_px: f64,
    /// `[horizontal, vertical, diagonal]` FOV, radians (eq. 3.6).
    pub fov: [f64; 3],
}

fn red_distance(p: &[u8]) -> f64 {
    let (r, g, b) = (f64::from(p[0]), f64::from(p[1]), f64::from(p[2]));
    ((255.0 - r).powi(2) + g * g + b * b).sqrt()
}

/// Finds the red targets' centres (see the module docs).
///
/// # Errors
/// [`CalibError::InvalidParameter`] for a count outside 2–3 or a bad
/// distance; [`CalibError::InvalidImage`] for an empty image;
/// [`CalibError::PatternNotFound`]-like [`CalibError::Degenerate`] if fewer
/// targets than asked are found.
pub fn find_red_targets(img: &RgbImage, params: &RedTargetParams) -> crate::Result<Vec<[f64; 2]>> {
    if !(2..=3).contains(&params.count) {
        return Err(CalibError::InvalidParameter { name: "count", reason: "2 or 3 targets".into() });
    }
    if !(params.max_colour_distance > 0.0 && params.max_colour_distance.is_finite()) {
        return Err(CalibError::InvalidParameter { name: "max_colour_distance", reason: "must be positive".into() });
    }
    let (w, h) = img.dimensions();
    if w == 0 || h == 0 {
        return Err(CalibError::InvalidImage { view: None, width: w, height: h, reason: "empty image" });
    }
    let (wu, hu) = (w as usize, h as usize);
    let raw: &[u8] = img.as_raw();
    let dist: Vec<f64> = raw.chunks_exact(3).map(red_distance).collect();
    let mut taken = vec![false; wu * hu];
    let mut centres = Vec::new();
    let mut stack = Vec::new();
    while centres.len() < params.count {
        let seed = (0..wu * hu).filter(|&i| !taken[i]).min_by(|&a, &b| dist[a].total_cmp(&dist[b]));
        let Some(seed) = seed.filter(|&s| dist[s] <= params.max_colour_distance) else {
            return Err(CalibError::Degenerate {
                view: None,
                reason: format!("found {} red targets, expected {}", centres.len(), params.count),
            });
        };
        let (mut n, mut sx, mut sy) = (0usize, 0.0, 0.0);
        stack.clear();
        stack.push(seed);
        taken[seed] = true;
        while let Some(i) = stack.pop() {
            n += 1;
            sx += (i % wu) as f64;
            sy += (i / wu) as f64;
            let (x, y) = (i % wu, i / wu);
            let mut push = |j: usize| {
                if !taken[j] && dist[j] <= params.max_colour_distance {
                    taken[j] = true;
                    stack.push(j);
                }
            };
            if x > 0 {
                push(i - 1);
            }
            if x + 1 < wu {
                push(i + 1);
            }
            if y > 0 {
                push(i - wu);
            }
            if y + 1 < hu {
                push(i + wu);
            }
        }
        if n >= params.min_area {
            centres.push([sx / n as f64, sy / n as f64]);
        }
    }
    Ok(centres)
}

/// Eq. 3.4 in pixels: `f = x_px·Z/X`.
#[must_use]
pub fn focal_from_separation(separation_px: f64, separation_m: f64, distance_m: f64) -> f64 {
    separation_px * distance_m / separation_m
}

/// Eq. 3.6: `FOV = 2·atan(D_px·X / (2·x_px·Z))`, radians.
#[must_use]
pub fn fov_from_separation(span_px: f64, separation_px: f64, separation_m: f64, distance_m: f64) -> f64 {
    2.0 * (span_px * separation_m / (2.0 * separation_px * distance_m)).atan()
}

/// The quick pin-hole calibration from an image of the red targets.
///
/// # Errors
/// As [`find_red_targets`], and [`CalibError::InvalidParameter`] for a
/// non-positive separation or distance, [`CalibError::Degenerate`] for
/// coincident centres.
pub fn pinhole_from_red_targets(
    img: &RgbImage,
    separation_m: f64,
    distance_m: f64,
    params: &RedTargetParams,
) -> crate::Result<PinholeEstimate> {
    for (name, v) in [("separation_m", separation_m), ("distance_m", distance_m)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(CalibError::InvalidParameter { name, reason: format!("{v} must be positive") });
        }
    }
    let centres = find_red_targets(img, params)?;
    let mut seps = Vec::new();
    for i in 0..centres.len() {
        for j in i + 1..centres.len() {
            seps.push((centres[i][0] - centres[j][0]).hypot(centres[i][1] - centres[j][1]));
        }
    }
    let separation_px = seps.iter().sum::<f64>() / seps.len() as f64;
    if separation_px < 1.0 {
        return Err(CalibError::Degenerate { view: None, reason: "the targets coincide".into() });
    }
    let (w, h) = img.dimensions();
    let (w, h) = (f64::from(w), f64::from(h));
    let fov = [w, h, w.hypot(h)].map(|d| fov_from_separation(d, separation_px, separation_m, distance_m));
    Ok(PinholeEstimate {
        centres,
        separation_px,
        focal_px: focal_from_separation(separation_px, separation_m, distance_m),
        fov,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equations_agree() {
        // f = D/(2 tan(FOV/2)) must hold between eqs. 3.4 and 3.6.
        let f = focal_from_separation(44.0, 0.0254, 1.0);
        let fov = fov_from_separation(1280.0, 44.0, 0.0254, 1.0);
        assert!((1280.0 / (2.0 * (0.5 * fov).tan()) - f).abs() < 1e-9);
    }

    #[test]
    fn bad_input() {
        let img = RgbImage::from_pixel(32, 32, rhvm_core::image::Rgb([40, 40, 40]));
        assert!(matches!(find_red_targets(&img, &RedTargetParams::default()), Err(CalibError::Degenerate { .. })));
        assert!(pinhole_from_red_targets(&img, -1.0, 1.0, &RedTargetParams::default()).is_err());
        let p = RedTargetParams { count: 5, ..RedTargetParams::default() };
        assert!(find_red_targets(&img, &p).is_err());
    }
}
