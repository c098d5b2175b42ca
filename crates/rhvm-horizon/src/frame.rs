//! Frames (RGB or grey) and the reduction to the working resolution.

use rhvm_core::{GrayImage, RgbImage};

/// A borrowed frame: visual RGB or grey (thermal, or already reduced).
///
/// Every entry point takes `impl Into<FrameRef>`, so `&RgbImage` and
/// `&GrayImage` can be passed directly.
#[derive(Debug, Clone, Copy)]
pub enum FrameRef<'a> {
    /// 8-bit RGB.
    Rgb(&'a RgbImage),
    /// 8-bit grey.
    Gray(&'a GrayImage),
}

impl<'a> From<&'a RgbImage> for FrameRef<'a> {
    fn from(f: &'a RgbImage) -> Self {
        Self::Rgb(f)
    }
}

impl<'a> From<&'a GrayImage> for FrameRef<'a> {
    fn from(f: &'a GrayImage) -> Self {
        Self::Gray(f)
    }
}

impl FrameRef<'_> {
    /// Width in pixels.
    #[must_use]
    pub fn width(&self) -> u32 {
        match self {
            Self::Rgb(f) => f.width(),
            Self::Gray(f) => f.width(),
        }
    }

    /// Height in pixels.
    #[must_use]
    pub fn height(&self) -> u32 {
        match self {
            Self::Rgb(f) => f.height(),
            Self::Gray(f) => f.height(),
        }
    }
}

/// How the intensity of one full-resolution pixel is formed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Intensity {
    /// `min(r, g, b)`: the per-pixel part of the dark channel (eq. 5.1).
    MinChannel,
    /// Rec. 601 luma `(77 r + 150 g + 29 b) / 256`.
    Luma,
}

#[inline]
fn luma(p: &[u8]) -> u32 {
    (77 * u32::from(p[0]) + 150 * u32::from(p[1]) + 29 * u32::from(p[2])) >> 8
}

/// Reduces rows `[y0, y1)` of the working grid (scale `s`) into `dst`, a
/// `wd × hd` row-major u8 buffer (only the given rows are written).
///
/// `MinChannel` takes the minimum over the `s × s` block and the colour
/// channels: the dark channel over a square of side `s`, so that a later
/// disc of radius `r/s` on the reduced grid approximates the full-resolution
/// disc of radius `r`. `Luma` takes the block mean of the luma. `scratch`
/// holds two rows of bytes (grown once, then reused).
#[allow(clippy::too_many_arguments)]
pub(crate) fn reduce_rows_into(
    frame: FrameRef<'_>,
    s: usize,
    mode: Intensity,
    wd: usize,
    y0: usize,
    y1: usize,
    dst: &mut [u8],
    scratch: &mut Vec<u8>,
) {
    match frame {
        FrameRef::Rgb(img) => {
            let w = img.width() as usize;
            let raw = img.as_raw();
            for yw in y0..y1 {
                let out = &mut dst[yw * wd..(yw + 1) * wd];
                match mode {
                    Intensity::MinChannel if s == 2 => {
                        // The common case: two rows of two RGB pixels, as
                        // vectorised byte minima of shifted slices (the
                        // minimum of six consecutive bytes in three passes),
                        // then a stride-6 gather.
                        let n = wd * 6;
                        let r0 = &raw[(yw * 2) * w * 3..(yw * 2) * w * 3 + n];
                        let r1 = &raw[(yw * 2 + 1) * w * 3..(yw * 2 + 1) * w * 3 + n];
                        if scratch.len() < 2 * n + 8 {
                            scratch.resize(2 * n + 8, 0);
                        }
                        let (m, t) = scratch.split_at_mut(n + 8);
                        let t = &mut t[..n];
                        // m[i] = min over the two rows (padded with 255)
                        for ((d, &a), &b) in m[..n].iter_mut().zip(r0).zip(r1) {
                            *d = a.min(b);
                        }
                        m[n..].fill(255);
                        // t[i] = min(m[i], m[i+1]); m[i] = min(t[i], t[i+2], t[i+4])
                        for ((d, &a), &b) in t.iter_mut().zip(&m[..n]).zip(&m[1..n + 1]) {
                            *d = a.min(b);
                        }
                        for (((d, &a), &b), &c) in
                            m[..n - 4].iter_mut().zip(&t[..n - 4]).zip(&t[2..n - 2]).zip(&t[4..n])
                        {
                            *d = a.min(b).min(c);
                        }
                        for (o, c) in out.iter_mut().zip(m.chunks_exact(6)) {
                            *o = c[0];
                        }
                    }
                    Intensity::MinChannel => {
                        out.fill(255);
                        for dy in 0..s {
                            let row = &raw[(yw * s + dy) * w * 3..(yw * s + dy + 1) * w * 3];
                            for (xw, o) in out.iter_mut().enumerate() {
                                let blk = &row[xw * s * 3..(xw + 1) * s * 3];
                                let mut m = *o;
                                for p in blk.chunks_exact(3) {
                                    m = m.min(p[0]).min(p[1]).min(p[2]);
                                }
                                *o = m;
                            }
                        }
                    }
                    Intensity::Luma => {
                        let n = (s * s) as u32;
                        for (xw, o) in out.iter_mut().enumerate() {
                            let mut acc = 0u32;
                            for dy in 0..s {
                                let row = &raw[(yw * s + dy) * w * 3..(yw * s + dy + 1) * w * 3];
                                for p in row[xw * s * 3..(xw + 1) * s * 3].chunks_exact(3) {
                                    acc += luma(p);
                                }
                            }
                            *o = ((acc + n / 2) / n) as u8;
                        }
                    }
                }
            }
        }
        FrameRef::Gray(img) => {
            let w = img.width() as usize;
            let raw = img.as_raw();
            for yw in y0..y1 {
                let out = &mut dst[yw * wd..(yw + 1) * wd];
                match mode {
                    Intensity::MinChannel => {
                        out.fill(255);
                        for dy in 0..s {
                            let row = &raw[(yw * s + dy) * w..(yw * s + dy + 1) * w];
                            for (xw, o) in out.iter_mut().enumerate() {
                                let m = row[xw * s..(xw + 1) * s].iter().copied().min().unwrap_or(255);
                                *o = (*o).min(m);
                            }
                        }
                    }
                    Intensity::Luma => {
                        let n = (s * s) as u32;
                        for (xw, o) in out.iter_mut().enumerate() {
                            let mut acc = 0u32;
                            for dy in 0..s {
                                let row = &raw[(yw * s + dy) * w..(yw * s + dy + 1) * w];
                                acc += row[xw * s..(xw + 1) * s].iter().map(|&v| u32::from(v)).sum::<u32>();
                            }
                            *o = ((acc + n / 2) / n) as u8;
                        }
                    }
                }
            }
        }
    }
}

/// The full-resolution intensity of pixel `(x, y)`.
#[inline]
pub(crate) fn intensity(frame: FrameRef<'_>, mode: Intensity, x: usize, y: usize) -> u8 {
    match frame {
        FrameRef::Rgb(img) => {
            let i = (y * img.width() as usize + x) * 3;
            let p = &img.as_raw()[i..i + 3];
            match mode {
                Intensity::MinChannel => p[0].min(p[1]).min(p[2]),
                Intensity::Luma => luma(p) as u8,
            }
        }
        FrameRef::Gray(img) => img.as_raw()[y * img.width() as usize + x],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reduction_matches_per_pixel_definition() {
        let img = RgbImage::from_fn(13, 9, |x, y| {
            image::Rgb([(x * 17 + y * 3) as u8, (x * 5 + y * 29) as u8, (200 - x * y) as u8])
        });
        for s in 1..=3usize {
            let (wd, hd) = (13 / s, 9 / s);
            for mode in [Intensity::MinChannel, Intensity::Luma] {
                let mut dst = vec![0u8; wd * hd];
                reduce_rows_into(FrameRef::Rgb(&img), s, mode, wd, 0, hd, &mut dst, &mut Vec::new());
                for yw in 0..hd {
                    for xw in 0..wd {
                        let vals: Vec<u32> = (0..s * s)
                            .map(|k| u32::from(intensity(FrameRef::Rgb(&img), mode, xw * s + k % s, yw * s + k / s)))
                            .collect();
                        let want = match mode {
                            Intensity::MinChannel => *vals.iter().min().unwrap(),
                            Intensity::Luma => (vals.iter().sum::<u32>() + (s * s) as u32 / 2) / (s * s) as u32,
                        };
                        assert_eq!(u32::from(dst[yw * wd + xw]), want);
                    }
                }
            }
        }
    }
}
