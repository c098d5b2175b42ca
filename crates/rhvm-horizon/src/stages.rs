//! Pre-processing and edge stages on the working grid, band by band.
//!
//! Each stage computes rows `[y0, y1)` only, reading the rows around the
//! band that its filters need, so a tracked frame pays for its band only.

use rhvm_core::{GrayF32Image, GrayImage};
use rhvm_dehaze::DarkChannel;
use rhvm_wavelet::{Boundary, EdgeDetector, EdgeMap, EdgeParams, Swt1d, SwtCoeffs, Wavelet, WaveletError};

use crate::detector::EdgeMode;

/// A band `[a, b)` of at least `len` rows inside `0..h`, grown to `len` if
/// shorter and moved (not cut) at the image's edges, so that successive
/// bands of a track have one length and reuse their buffers.
pub(crate) fn fixed_band(a: usize, b: usize, len: usize, h: usize) -> (usize, usize) {
    let len = len.max(b - a).min(h);
    let mid = a + (b - a) / 2;
    let start = mid.saturating_sub(len / 2).min(h - len);
    (start, start + len)
}

/// The working-grid buffers of one detector.
#[derive(Debug, Clone, Default)]
pub(crate) struct StageBuffers {
    pub(crate) w: usize,
    pub(crate) h: usize,
    /// The frame reduced to the working grid (u8).
    pub(crate) reduced: GrayImage,
    /// Two rows of bytes for the reduction.
    pub(crate) reduce_scratch: Vec<u8>,
    dark: DarkChannel,
    dark_full: GrayImage,
    dark_band: GrayImage,
    /// The pre-processed image (dark channel or blur), f32.
    pub(crate) pre: GrayF32Image,
    clear: Option<EdgeDetector>,
    foggy: Option<EdgeDetector>,
    map_full: EdgeMap,
    map_band: EdgeMap,
    band_active: bool,
}

impl StageBuffers {
    pub(crate) fn ensure(&mut self, w: usize, h: usize) {
        if self.w != w || self.h != h {
            self.w = w;
            self.h = h;
            self.reduced = GrayImage::new(w as u32, h as u32);
            self.pre = GrayF32Image::new(w as u32, h as u32);
        }
    }

    pub(crate) fn copy_rows(&mut self, y0: usize, y1: usize) {
        for (d, &s) in
            (*self.pre)[y0 * self.w..y1 * self.w].iter_mut().zip(&self.reduced.as_raw()[y0 * self.w..y1 * self.w])
        {
            *d = f32::from(s);
        }
    }

    /// 5 × 5 binomial blur `[1 4 6 4 1]/16` in each direction.
    pub(crate) fn gaussian5_rows(&mut self, y0: usize, y1: usize) {
        let (w, h) = (self.w, self.h);
        const K: [f32; 5] = [1.0 / 16.0, 4.0 / 16.0, 6.0 / 16.0, 4.0 / 16.0, 1.0 / 16.0];
        for y in y0..y1 {
            for x in 0..w {
                let mut acc = 0.0;
                for (dy, ky) in K.iter().enumerate() {
                    let yy = (y + dy).saturating_sub(2).min(h - 1);
                    let row = &self.reduced.as_raw()[yy * w..(yy + 1) * w];
                    let mut r = 0.0;
                    for (dx, kx) in K.iter().enumerate() {
                        let xx = (x + dx).saturating_sub(2).min(w - 1);
                        r += kx * f32::from(row[xx]);
                    }
                    acc += ky * r;
                }
                (*self.pre)[y * w + x] = acc;
            }
        }
    }

    /// The dark channel (eq. 5.1) of the reduced grid, disc of radius `r`,
    /// rows `[y0, y1)`, by `rhvm-dehaze` (chord-decomposed running minima,
    /// O(1)-class per pixel), into `pre`.
    pub(crate) fn dark_channel_rows(&mut self, r: usize, y0: usize, y1: usize) -> Result<(), rhvm_dehaze::DehazeError> {
        let patch = rhvm_dehaze::Patch::disc(r as u32);
        let band = if y1 - y0 == self.h { &mut self.dark_full } else { &mut self.dark_band };
        self.dark.gray_rows_into(&self.reduced, patch, y0 as u32..y1 as u32, band)?;
        let w = self.w;
        for (d, &s) in (*self.pre)[y0 * w..y1 * w].iter_mut().zip(band.as_raw().iter()) {
            *d = f32::from(s);
        }
        Ok(())
    }

    fn detector<'d>(
        clear: &'d mut Option<EdgeDetector>,
        foggy: &'d mut Option<EdgeDetector>,
        mode: EdgeMode,
    ) -> Result<&'d mut EdgeDetector, WaveletError> {
        let slot = match mode {
            EdgeMode::Clear => clear,
            EdgeMode::Foggy => foggy,
        };
        if slot.is_none() {
            // (the parameters own their filter bank: build them only here,
            // never per frame)
            let params = match mode {
                EdgeMode::Clear => EdgeParams::clear(),
                EdgeMode::Foggy => EdgeParams::foggy(),
            };
            *slot = Some(EdgeDetector::new(params)?);
        }
        slot.as_mut().ok_or(WaveletError::Inconsistent("edge detector missing"))
    }

    /// The rows of `pre` that the edge stage reads for the band `[y0, y1)`
    /// (the band plus the wavelet filters' margins), grown to a fixed
    /// length (band length + margins) so that a track reuses its buffers.
    pub(crate) fn edge_input_rows(
        &mut self,
        mode: EdgeMode,
        y0: usize,
        y1: usize,
    ) -> Result<(usize, usize), WaveletError> {
        let det = Self::detector(&mut self.clear, &mut self.foggy, mode)?;
        let h = self.h;
        // the length a band of this height needs away from the image's ends
        let p0 = (h - (y1 - y0)) / 2;
        let probe = det.input_rows(p0..p0 + (y1 - y0), h);
        let len = probe.end - probe.start;
        let r = det.input_rows(y0..y1, h);
        Ok(fixed_band(r.start, r.end, len, h))
    }

    /// Undecimated wavelet edges (rhvm-wavelet, thesis §5.1.2) in rows
    /// `[y0, y1)` of `pre`. Returns the number of edge pixels.
    pub(crate) fn edges_rows(&mut self, mode: EdgeMode, y0: usize, y1: usize) -> Result<usize, WaveletError> {
        let det = Self::detector(&mut self.clear, &mut self.foggy, mode)?;
        self.band_active = !(y0 == 0 && y1 == self.h);
        let map = if self.band_active { &mut self.map_band } else { &mut self.map_full };
        det.detect_rows_into(&self.pre, y0..y1, map)?;
        Ok(map.count())
    }

    /// Row `y` (image row, inside the last edge band) of the edge map.
    pub(crate) fn edge_row(&self, y: usize) -> &[u8] {
        let map = if self.band_active { &self.map_band } else { &self.map_full };
        let w = self.w;
        let r = y - map.row0;
        &map.edges.as_raw()[r * w..(r + 1) * w]
    }
}

/// The 1-D undecimated transform of the row histogram (rhvm-wavelet's
/// [`Swt1d`], Mallat–Zhong bank, symmetric boundaries), with one plan for
/// the whole-frame length and one for the band length, so a track reuses
/// both.
#[derive(Debug, Clone)]
pub(crate) struct Histogram1d {
    level: usize,
    plans: [Option<Swt1d>; 2],
    coeffs: SwtCoeffs,
    /// +1 or −1 so that a rising signal gives a positive detail.
    sign: f32,
    /// Half the distance between the extrema of the detail of an impulse.
    pub(crate) half_spread: f64,
}

impl Histogram1d {
    pub(crate) fn new(level: usize) -> Result<Self, WaveletError> {
        // Calibrate sign and spread on a step and an impulse.
        let n = 32usize << level;
        let mut plan = Swt1d::new(Wavelet::MallatZhong.bank(), n, level, Boundary::Symmetric)?;
        let step: Vec<f32> = (0..n).map(|i| if i >= n / 2 { 1.0 } else { 0.0 }).collect();
        let c = plan.forward(&step)?;
        let d = &c.details[level - 1];
        let (mut lo, mut hi) = (0.0f32, 0.0f32);
        for &v in &d[n / 4..3 * n / 4] {
            lo = lo.min(v);
            hi = hi.max(v);
        }
        let sign = if hi >= -lo { 1.0 } else { -1.0 };
        let mut imp = vec![0.0f32; n];
        imp[n / 2] = 1.0;
        let c = plan.forward(&imp)?;
        let d = &c.details[level - 1];
        let (mut imax, mut imin) = (0usize, 0usize);
        for i in 0..n {
            if sign * d[i] > sign * d[imax] {
                imax = i;
            }
            if sign * d[i] < sign * d[imin] {
                imin = i;
            }
        }
        let half_spread = 0.5 * (imin as f64 - imax as f64).abs();
        Ok(Self { level, plans: [None, None], coeffs: SwtCoeffs::default(), sign, half_spread })
    }

    /// The level-`level` detail of `hist`, signed so that rises are
    /// positive; `None` if the signal is too short for the level.
    pub(crate) fn detail(&mut self, hist: &[f32], slot: usize) -> Option<(&[f32], f32)> {
        let n = hist.len();
        let plan = &mut self.plans[slot.min(1)];
        if plan.as_ref().is_none_or(|p| p.len() != n) {
            *plan = Swt1d::new(Wavelet::MallatZhong.bank(), n, self.level, Boundary::Symmetric).ok();
        }
        let p = plan.as_mut()?;
        p.forward_into(hist, &mut self.coeffs).ok()?;
        Some((&self.coeffs.details[self.level - 1], self.sign))
    }
}
