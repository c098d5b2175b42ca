//! Haze density and the decision to dehaze (thesis §7.2, future work).

use crate::error::{DehazeError, Result};
use rhvm_core::{GrayImage, Horizon};

/// The density above which a frame is hazy enough to dehaze.
///
/// Calibrated on 200 frames of the `rhvm-sim` presets (see
/// `docs/dehaze.md`): midway between the largest density of the clear
/// presets and the smallest of the foggy ones.
pub const HAZE_THRESHOLD: f32 = 0.434;

/// Height of each of the two bands (sky above the horizon, sea below it)
/// compared by [`haze_density`], as a fraction of the image height.
pub const DENSITY_BAND_FRACTION: f32 = 0.02;

/// Extra gap in pixels between the horizon and the sky band, beyond the
/// margin: the dark channel's patch (radius 7 by default) would otherwise
/// reach across the horizon and mix sea into the sky band.
pub const DENSITY_SKY_GAP: f32 = 8.0;

/// The haze density of a frame from its dark channel: one minus the
/// apparent contrast of the horizon, `1 − |S − B| / min_c A_c`, where `S`
/// is the mean dark channel of the band of sky just above the horizon and
/// `B` that of the band of far sea just below it (each
/// [`DENSITY_BAND_FRACTION`] of the image height, `margin` pixels from the
/// line, the sky band a further [`DENSITY_SKY_GAP`] away), clamped to
/// `[0, 1]`.
///
/// This is Koschmieder's law of contrast attenuation (the visibility
/// meters' principle): the intrinsic contrast `C₀` of the sky against the
/// sea at the horizon is seen as `C = C₀ t` through the air of
/// transmission `t`, so the density `1 − C₀ t` rises with the haze at the
/// range of the horizon, where fog shows first (`C₀ < 1`: a clear day reads
/// about 0.35–0.4 on the simulator). Unlike the mean of the dark channel it
/// does not rise with a brighter sea.
///
/// When no horizon is known, or one of the bands is outside the frame, the
/// contrast is taken over the whole frame instead: the spread between the
/// 90th and the 10th percentile of the dark channel.
///
/// # Errors
/// [`DehazeError::Empty`] for an empty image, [`DehazeError::InvalidParameter`] if A is not
/// finite and positive or the margin is negative.
pub fn haze_density(dark: &GrayImage, a: [f32; 3], horizon: Option<&Horizon>, margin: f32) -> Result<f32> {
    let amin = a[0].min(a[1]).min(a[2]);
    if !(amin.is_finite() && amin > 0.0) {
        return Err(DehazeError::InvalidParameter {
            name: "atmospheric_light",
            value: f64::from(amin),
            reason: "each component must be finite and > 0",
        });
    }
    if !(margin.is_finite() && margin >= 0.0) {
        return Err(DehazeError::InvalidParameter {
            name: "horizon_margin",
            value: f64::from(margin),
            reason: "the margin must be finite and ≥ 0",
        });
    }
    let (w, h) = dark.dimensions();
    if w == 0 || h == 0 {
        return Err(DehazeError::Empty("haze density"));
    }
    let raw: &[u8] = dark.as_raw();
    let contrast = match horizon.and_then(|hz| horizon_contrast(raw, w as usize, h as usize, hz, margin)) {
        Some(c) => c,
        None => {
            let mut hist = [0u32; 256];
            for &v in raw {
                hist[usize::from(v)] += 1;
            }
            let q = |f: f64| {
                let k = (f * (raw.len() - 1) as f64).round() as u64;
                let mut acc = 0u64;
                hist.iter().position(|&c| {
                    acc += u64::from(c);
                    acc > k
                })
            };
            let (lo, hi) = (q(0.1).unwrap_or(0), q(0.9).unwrap_or(0));
            (hi as f64 - lo as f64).abs()
        }
    };
    Ok((1.0 - contrast / f64::from(amin)).clamp(0.0, 1.0) as f32)
}

/// `|S − B|` of [`haze_density`], or `None` if a band is empty.
fn horizon_contrast(raw: &[u8], w: usize, h: usize, hz: &Horizon, margin: f32) -> Option<f64> {
    let band = (f64::from(DENSITY_BAND_FRACTION) * h as f64).max(1.0);
    let (m, gap) = (f64::from(margin), f64::from(DENSITY_SKY_GAP));
    let (mut sky, mut ns, mut sea, mut nb) = (0u64, 0u64, 0u64, 0u64);
    let (y0, slope) = (hz.y_left, hz.slope());
    for x in 0..w {
        let yh = y0 + slope * x as f64;
        if !yh.is_finite() {
            return None;
        }
        // Sky rows: yh − m − gap − band ≤ y < yh − m − gap; sea rows: yh + m < y ≤ yh + m + band.
        let rows = |lo: f64, hi: f64| -> std::ops::Range<usize> {
            let a = lo.ceil().clamp(0.0, h as f64) as usize;
            let b = hi.ceil().clamp(0.0, h as f64) as usize;
            a..b.max(a)
        };
        for y in rows(yh - m - gap - band, yh - m - gap) {
            sky += u64::from(raw[y * w + x]);
            ns += 1;
        }
        let sea_rows = {
            let a = ((yh + m).floor() + 1.0).clamp(0.0, h as f64) as usize;
            let b = ((yh + m + band).floor() + 1.0).clamp(0.0, h as f64) as usize;
            a..b.max(a)
        };
        for y in sea_rows {
            sea += u64::from(raw[y * w + x]);
            nb += 1;
        }
    }
    if ns == 0 || nb == 0 {
        return None;
    }
    Some((sky as f64 / ns as f64 - sea as f64 / nb as f64).abs())
}

/// Whether a frame of this haze density should be dehazed (a single-frame
/// decision at [`HAZE_THRESHOLD`]; for video use [`HazeMonitor`]). NaN gives
/// `false`.
#[must_use]
pub fn should_dehaze(density: f32) -> bool {
    density >= HAZE_THRESHOLD
}

/// Parameters of [`HazeMonitor`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HazeDecisionConfig {
    /// Switch dehazing on when the smoothed density reaches this.
    pub on: f32,
    /// Switch it off when the smoothed density falls below this (< `on`).
    pub off: f32,
    /// Weight of the newest frame in the exponential average, `(0, 1]`
    /// (1 = no smoothing).
    pub smoothing: f32,
}

impl Default for HazeDecisionConfig {
    fn default() -> Self {
        Self { on: HAZE_THRESHOLD + 0.02, off: HAZE_THRESHOLD - 0.02, smoothing: 0.2 }
    }
}

impl HazeDecisionConfig {
    /// Checks the parameters.
    ///
    /// # Errors
    /// [`DehazeError::InvalidParameter`] unless `0 ≤ off < on ≤ 1` and
    /// `0 < smoothing ≤ 1`.
    pub fn validate(&self) -> Result<()> {
        if !(self.on > 0.0 && self.on <= 1.0) {
            return Err(DehazeError::InvalidParameter {
                name: "on",
                value: f64::from(self.on),
                reason: "must be in (0, 1]",
            });
        }
        if !(self.off >= 0.0 && self.off < self.on) {
            return Err(DehazeError::InvalidParameter {
                name: "off",
                value: f64::from(self.off),
                reason: "must be in [0, on)",
            });
        }
        if !(self.smoothing > 0.0 && self.smoothing <= 1.0) {
            return Err(DehazeError::InvalidParameter {
                name: "smoothing",
                value: f64::from(self.smoothing),
                reason: "must be in (0, 1]",
            });
        }
        Ok(())
    }
}

/// The decision to dehaze for a video: an exponential average of the density
/// with two thresholds (hysteresis), so that the mode does not flicker.
///
/// ```
/// use rhvm_dehaze::{HazeDecisionConfig, HazeMonitor};
/// let mut m = HazeMonitor::new(HazeDecisionConfig { on: 0.5, off: 0.4, smoothing: 1.0 })?;
/// assert!(!m.update(0.3));
/// assert!(m.update(0.55)); // on
/// assert!(m.update(0.45)); // between the thresholds: stays on
/// assert!(!m.update(0.35)); // off
/// # Ok::<(), rhvm_dehaze::DehazeError>(())
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HazeMonitor {
    config: HazeDecisionConfig,
    smoothed: Option<f32>,
    on: bool,
}

impl HazeMonitor {
    /// A monitor that has seen no frame yet.
    ///
    /// # Errors
    /// As [`HazeDecisionConfig::validate`].
    pub fn new(config: HazeDecisionConfig) -> Result<Self> {
        config.validate()?;
        Ok(Self { config, smoothed: None, on: false })
    }

    /// Feeds the density of the next frame and returns whether to dehaze it.
    /// A NaN density is ignored (the previous decision stands).
    pub fn update(&mut self, density: f32) -> bool {
        if density.is_nan() {
            return self.on;
        }
        let s = match self.smoothed {
            None => {
                let s = density;
                self.on = s >= 0.5 * (self.config.on + self.config.off);
                s
            }
            Some(prev) => prev + self.config.smoothing * (density - prev),
        };
        self.smoothed = Some(s);
        if self.on && s < self.config.off {
            self.on = false;
        } else if !self.on && s >= self.config.on {
            self.on = true;
        }
        self.on
    }

    /// The current decision.
    #[must_use]
    pub fn is_dehazing(&self) -> bool {
        self.on
    }

    /// The smoothed density, once a frame has been seen.
    #[must_use]
    pub fn smoothed(&self) -> Option<f32> {
        self.smoothed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn density_is_one_minus_the_horizon_contrast() {
        // Sky (200) in rows 0..50, far sea (40) in rows 50..60, near sea (20)
        // below; 100 rows, so each band is 2 rows.
        let dark = GrayImage::from_fn(8, 100, |_, y| {
            image::Luma([if y < 50 {
                200
            } else if y < 60 {
                40
            } else {
                20
            }])
        });
        let a = [200.0, 210.0, 220.0];
        let hz = Horizon::new(49.5, 49.5, 8).unwrap();
        // Sky band rows 40, 41 (200), sea band rows 50, 51 (40).
        let d = haze_density(&dark, a, Some(&hz), 0.0).unwrap();
        assert!((d - (1.0 - 160.0 / 200.0)).abs() < 1e-6, "{d}");
        // Fog: the sea band takes the sky's value, no contrast.
        let fog = GrayImage::from_fn(8, 100, |_, y| image::Luma([if y < 60 { 200 } else { 20 }]));
        assert_eq!(haze_density(&fog, a, Some(&hz), 0.0).unwrap(), 1.0);
        // No horizon, or a horizon below the frame: the 10–90 % spread of the
        // whole frame (10th percentile 20, 90th 200).
        let all = haze_density(&dark, a, None, 0.0).unwrap();
        assert!((all - (1.0 - 180.0 / 200.0)).abs() < 1e-6, "{all}");
        let below = Horizon::new(300.0, 300.0, 8).unwrap();
        assert_eq!(haze_density(&dark, a, Some(&below), 0.0).unwrap(), all);
        assert!(haze_density(&dark, [0.0, 1.0, 1.0], None, 0.0).is_err());
        assert!(haze_density(&GrayImage::new(0, 0), [1.0; 3], None, 0.0).is_err());
        assert!(haze_density(&dark, a, None, -1.0).is_err());
    }

    #[test]
    fn hysteresis_does_not_flicker_on_noise_at_the_threshold() {
        let mut m = HazeMonitor::new(HazeDecisionConfig::default()).unwrap();
        // Noise of ±0.02 around the threshold: the single-frame rule flips
        // every frame, the monitor at most once.
        let mut flips_single = 0;
        let mut flips_monitor = 0;
        let (mut last_s, mut last_m) = (None, None);
        for i in 0..200 {
            let d = HAZE_THRESHOLD + if i % 2 == 0 { 0.02 } else { -0.02 };
            let (s, mm) = (should_dehaze(d), m.update(d));
            flips_single += usize::from(last_s.is_some_and(|l| l != s));
            flips_monitor += usize::from(last_m.is_some_and(|l| l != mm));
            (last_s, last_m) = (Some(s), Some(mm));
        }
        assert_eq!(flips_single, 199);
        assert!(flips_monitor <= 1);
        // A real change of weather is followed.
        for _ in 0..30 {
            m.update(0.9);
        }
        assert!(m.is_dehazing());
        for _ in 0..30 {
            m.update(0.1);
        }
        assert!(!m.is_dehazing());
        assert!(!m.update(f32::NAN));
    }

    #[test]
    fn bad_decision_parameters_are_rejected() {
        assert!(HazeMonitor::new(HazeDecisionConfig { on: 0.4, off: 0.5, smoothing: 0.5 }).is_err());
        assert!(HazeMonitor::new(HazeDecisionConfig { on: 0.5, off: 0.4, smoothing: 0.0 }).is_err());
        assert!(HazeMonitor::new(HazeDecisionConfig { on: f32::NAN, off: 0.4, smoothing: 0.5 }).is_err());
    }
}
