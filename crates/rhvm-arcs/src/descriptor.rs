//! The event descriptor (thesis §6.2.1): n = 35 features × 48 samples.
//!
//! The thesis uses n = 35 per-frame features over 48 frames (2 s at 24 fps)
//! without listing them. This crate's 35 are below ([`FEATURE_NAMES`],
//! documented one by one in `docs/arcs.md`): the tracking features of
//! Donoser & Bischof (area, box width and height, mean and extremal grey,
//! stability, centroid), then shape (ellipse, aspect, fill), contrast
//! against the surrounding ring, growth rates and camera-compensated
//! motion. Rates are per second, so a descriptor means the same at any
//! frame rate.
//!
//! The first [`EventParams::window_frames`] observations of an event
//! (48 at 24 fps) are kept; an event with fewer (at least
//! [`EventParams::min_frames`], 16 at 24 fps) — or any window at another
//! frame rate — is resampled to 48 samples per feature by cubic
//! convolution (Keys 1981, a = −½, i.e. Catmull–Rom; the sequence is
//! extended linearly beyond its ends, so linear sequences stay exact). At 24 fps a full window is used as is.
//!
//! The layout is feature-major: column `k · 48 + t` holds feature `k` at
//! sample `t` ([`column_names`]).

use crate::events::{Event, EventParams, Observation};
use crate::{ArcsError, Result};

/// Number of per-frame features (n = 35 as in the thesis).
pub const N_FEATURES: usize = 35;
/// Samples per feature (48 as in the thesis).
pub const DESCRIPTOR_FRAMES: usize = 48;
/// Length of a descriptor, `35 × 48 = 1680`.
pub const DESCRIPTOR_LEN: usize = N_FEATURES * DESCRIPTOR_FRAMES;

/// The names of the 35 features, in column order.
pub const FEATURE_NAMES: [&str; N_FEATURES] = [
    "area",
    "bbox_width",
    "bbox_height",
    "mean_grey",
    "min_grey",
    "max_grey",
    "stability",
    "centroid_dx",
    "centroid_dy",
    "velocity_x",
    "velocity_y",
    "speed",
    "log_area",
    "area_ratio",
    "area_growth",
    "aspect",
    "fill",
    "semi_major",
    "semi_minor",
    "eccentricity",
    "orientation_cos",
    "orientation_sin",
    "ring_mean",
    "ring_contrast",
    "ring_contrast_ratio",
    "inner_contrast",
    "peak_contrast",
    "mean_rate",
    "contrast_rate",
    "height_growth",
    "width_growth",
    "extent_above",
    "extent_below",
    "track_distance",
    "ellipse_fill",
];

/// The name of every descriptor column, `"<feature>@<sample>"`, e.g. `"area@07"`.
#[must_use]
pub fn column_names() -> Vec<String> {
    let mut out = Vec::with_capacity(DESCRIPTOR_LEN);
    for f in FEATURE_NAMES {
        for t in 0..DESCRIPTOR_FRAMES {
            out.push(format!("{f}@{t:02}"));
        }
    }
    out
}

/// The 35 features of observation `i` of `obs` (`fps` for the rates).
#[must_use]
pub fn frame_features(obs: &[Observation], i: usize, fps: f64) -> [f64; N_FEATURES] {
    let o = &obs[i];
    let first = &obs[0];
    let prev = if i > 0 { &obs[i - 1] } else { o };
    let f = &o.features;
    let area = f64::from(f.area.max(1));
    let (w, h) = (f64::from(f.bbox.width.max(1)), f64::from(f.bbox.height.max(1)));
    let level = f64::from(f.level);
    // cumulative compensated motion since the first observation
    let (mut dx, mut dy) = (0.0, 0.0);
    for p in &obs[1..=i] {
        dx += p.motion[0];
        dy += p.motion[1];
    }
    let (vx, vy) = (o.motion[0] * fps, o.motion[1] * fps);
    let pf = &prev.features;
    let parea = f64::from(pf.area.max(1));
    let contrast = f.mean - o.ring_mean;
    let pcontrast = pf.mean - prev.ring_mean;
    let e = &f.ellipse;
    let two_theta = 2.0 * e.orientation;
    let top = f64::from(f.bbox.y) - 0.5;
    let bottom = f64::from(f.bbox.y + f.bbox.height) - 0.5;
    let ellipse_area = std::f64::consts::PI * e.semi_major * e.semi_minor;
    let out = [
        area,
        w,
        h,
        f.mean,
        level,
        f64::from(f.max),
        f.variation.unwrap_or(0.0),
        dx,
        dy,
        vx,
        vy,
        vx.hypot(vy),
        area.ln(),
        area / f64::from(first.features.area.max(1)),
        (area.ln() - parea.ln()) * fps,
        h / w,
        area / (w * h),
        e.semi_major,
        e.semi_minor,
        e.eccentricity,
        two_theta.cos(),
        two_theta.sin(),
        o.ring_mean,
        contrast,
        contrast / (f64::from(f.max) - o.ring_mean).abs().max(1.0),
        f.mean - level,
        f64::from(f.max) - f.mean,
        (f.mean - pf.mean) * fps,
        (contrast - pcontrast) * fps,
        (h - f64::from(pf.bbox.height.max(1))) * fps,
        (w - f64::from(pf.bbox.width.max(1))) * fps,
        f.centroid[1] - top,
        bottom - f.centroid[1],
        o.distance,
        if ellipse_area > 1e-9 { (area / ellipse_area).min(10.0) } else { 1.0 },
    ];
    out.map(|v| if v.is_finite() { v } else { 0.0 })
}

/// Cubic-convolution kernel of Keys (1981) with a = −½.
fn keys(x: f64) -> f64 {
    let a = -0.5;
    let x = x.abs();
    if x < 1.0 {
        ((a + 2.0) * x - (a + 3.0)) * x * x + 1.0
    } else if x < 2.0 {
        ((a * x - 5.0 * a) * x + 8.0 * a) * x - 4.0 * a
    } else {
        0.0
    }
}

/// Resamples `src` (n ≥ 1 samples) to `dst.len()` samples spanning the
/// same interval (first to first, last to last) by cubic convolution,
/// ends extended linearly. Equal lengths copy; a linear sequence
/// stays exactly linear.
pub fn resample_cubic_into(src: &[f64], dst: &mut [f64]) {
    let (n, m) = (src.len(), dst.len());
    if n == 0 || m == 0 {
        dst.fill(0.0);
        return;
    }
    if n == m {
        dst.copy_from_slice(src);
        return;
    }
    if n == 1 || m == 1 {
        dst.fill(src[0]);
        return;
    }
    let at = |k: isize| -> f64 {
        // linear extrapolation at the ends keeps linear sequences exact
        if k < 0 {
            src[0] + (src[0] - src[1]) * (-k) as f64
        } else if k as usize >= n {
            let e = k as usize - (n - 1);
            src[n - 1] + (src[n - 1] - src[n - 2]) * e as f64
        } else {
            src[k as usize]
        }
    };
    let scale = (n - 1) as f64 / (m - 1) as f64;
    for (j, d) in dst.iter_mut().enumerate() {
        let x = j as f64 * scale;
        let k = x.floor() as isize;
        let fr = x - k as f64;
        let mut s = 0.0;
        for o in -1..=2isize {
            s += at(k + o) * keys(fr - o as f64);
        }
        *d = s;
    }
}

/// Computes the descriptor of an event into `out` (length [`DESCRIPTOR_LEN`]).
///
/// # Errors
/// [`ArcsError::InvalidParameter`] for an event with fewer than
/// [`EventParams::min_frames`] observations or an `out` of the wrong length.
pub fn descriptor_into(event: &Event, params: &EventParams, out: &mut [f32]) -> Result<()> {
    if out.len() != DESCRIPTOR_LEN {
        return Err(ArcsError::InvalidParameter {
            name: "out",
            reason: format!("length {}, expected {DESCRIPTOR_LEN}", out.len()),
        });
    }
    let n = event.observations.len().min(params.window_frames());
    if n < params.min_frames() {
        return Err(ArcsError::InvalidParameter {
            name: "event",
            reason: format!("{n} observations, at least {} needed", params.min_frames()),
        });
    }
    let obs = &event.observations[..n];
    let mut series = vec![[0.0; N_FEATURES]; n];
    for (i, s) in series.iter_mut().enumerate() {
        *s = frame_features(obs, i, params.fps);
    }
    let mut col = vec![0.0; n];
    let mut res = [0.0; DESCRIPTOR_FRAMES];
    for k in 0..N_FEATURES {
        for (c, s) in col.iter_mut().zip(&series) {
            *c = s[k];
        }
        resample_cubic_into(&col, &mut res);
        for (o, &r) in out[k * DESCRIPTOR_FRAMES..(k + 1) * DESCRIPTOR_FRAMES].iter_mut().zip(&res) {
            *o = r as f32;
        }
    }
    Ok(())
}

/// The descriptor of an event (see [`descriptor_into`]).
///
/// # Errors
/// As [`descriptor_into`].
pub fn descriptor(event: &Event, params: &EventParams) -> Result<Vec<f32>> {
    let mut out = vec![0.0; DESCRIPTOR_LEN];
    descriptor_into(event, params, &mut out)?;
    Ok(out)
}
