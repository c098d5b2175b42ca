//! The dark channel of thesis eq. 5.1: the minimum over the colour channels,
//! then the minimum over a patch Ω (a flat grey-scale erosion).
//!
//! # Algorithms
//!
//! * **Disc** (the thesis's kernel): the disc `{dx² + dy² ≤ r²}` is cut into
//!   *vertical chords*, one per column offset `dx`, of half-height
//!   `h(dx) = ⌊√(r² − dx²)⌋`. For each output row, the running minima of the
//!   K distinct chord lengths are built by nesting (each longer chord is the
//!   next shorter one plus the rows it adds), so the vertical stage touches
//!   every source row of the window once; then the output row is the minimum
//!   over the 2r + 1 column offsets of the chord minimum shifted by `dx`.
//!   Every step is an element-wise minimum of two contiguous rows, which the
//!   compiler turns into 16- or 32-byte SIMD minima, so the cost is
//!   `(4r + 2) / lanes` vector operations per pixel with no per-pixel branch.
//!   This is the chord decomposition of Urbach & Wilkinson (2008) with the
//!   vertical chords computed incrementally instead of by van Herk /
//!   Gil-Werman, so the cost grows linearly with r (in vector operations),
//!   not with the patch area; see `docs/dehaze.md` for the measured times.
//! * **Square**: up to radius 24 the same chord kernel (one chord class);
//!   beyond, separable van Herk / Gil-Werman running minima (van Herk 1992;
//!   Gil & Werman 1993), vertically (vectorised across the row) and
//!   horizontally: three comparisons per pixel and direction, whatever the
//!   radius.
//! * **Cross**: the chord kernel with one chord of length r at `dx = 0`.
//!
//! Pixels outside the image are ignored (the patch is clipped to the image),
//! which is the same as padding with the neutral element of the minimum.
//! The plain `O(r²)` definitions are in [`reference`]; the tests check that
//! the fast paths equal them exactly.

use crate::error::{DehazeError, Result};
use rhvm_core::{GrayF32Image, GrayImage, RgbImage};
use std::ops::Range;

/// The shape of the patch Ω.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum PatchShape {
    /// The digital disc `dx² + dy² ≤ r²` (the thesis's kernel).
    #[default]
    Disc,
    /// The square `|dx| ≤ r, |dy| ≤ r` (He et al.'s kernel), side `2r + 1`.
    Square,
    /// The cross `dx = 0, |dy| ≤ r` or `dy = 0, |dx| ≤ r` (the thesis's
    /// erosion of the transmission map).
    Cross,
}

/// A patch Ω: a shape and a radius in pixels.
///
/// The default is the thesis's "15 × 15" disc, radius 7.
///
/// ```
/// use rhvm_dehaze::{Patch, PatchShape};
/// let p = Patch::default();
/// assert_eq!((p.shape(), p.radius()), (PatchShape::Disc, 7));
/// assert!(p.contains(7, 0) && !p.contains(5, 5));
/// assert!(Patch::try_new(PatchShape::Square, -1).is_err());
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Patch {
    shape: PatchShape,
    radius: u32,
}

impl Default for Patch {
    fn default() -> Self {
        Self::disc(Self::THESIS_RADIUS)
    }
}

impl Patch {
    /// The thesis's radius: a disc inside a 15 × 15 box.
    pub const THESIS_RADIUS: u32 = 7;

    /// A disc of radius `radius` (radius 0 is the single pixel).
    #[must_use]
    pub const fn disc(radius: u32) -> Self {
        Self { shape: PatchShape::Disc, radius }
    }

    /// A square of side `2 radius + 1`.
    #[must_use]
    pub const fn square(radius: u32) -> Self {
        Self { shape: PatchShape::Square, radius }
    }

    /// A cross of arm length `radius`.
    #[must_use]
    pub const fn cross(radius: u32) -> Self {
        Self { shape: PatchShape::Cross, radius }
    }

    /// A patch from a signed radius, as read from a command line or a file.
    ///
    /// # Errors
    /// [`DehazeError::InvalidParameter`] if `radius` is negative or does not
    /// fit in a `u32`.
    pub fn try_new(shape: PatchShape, radius: i64) -> Result<Self> {
        let r = u32::try_from(radius).map_err(|_| DehazeError::InvalidParameter {
            name: "radius",
            value: radius as f64,
            reason: "the patch radius must be an integer in 0..=4294967295",
        })?;
        Ok(Self { shape, radius: r })
    }

    /// The shape.
    #[must_use]
    pub const fn shape(self) -> PatchShape {
        self.shape
    }

    /// The radius in pixels.
    #[must_use]
    pub const fn radius(self) -> u32 {
        self.radius
    }

    /// Whether the offset `(dx, dy)` belongs to the patch.
    #[must_use]
    pub fn contains(self, dx: i64, dy: i64) -> bool {
        let r = i128::from(self.radius);
        let (dx, dy) = (i128::from(dx), i128::from(dy));
        match self.shape {
            PatchShape::Disc => dx * dx + dy * dy <= r * r,
            PatchShape::Square => dx.abs() <= r && dy.abs() <= r,
            PatchShape::Cross => (dx == 0 && dy.abs() <= r) || (dy == 0 && dx.abs() <= r),
        }
    }

    /// The half-length of the chord at offset `d` from the centre (the same
    /// horizontally and vertically, by symmetry), or `None` if `|d| > r`.
    #[must_use]
    pub fn chord_half_length(self, d: u32) -> Option<u32> {
        if d > self.radius {
            return None;
        }
        Some(match self.shape {
            PatchShape::Square => self.radius,
            PatchShape::Cross => {
                if d == 0 {
                    self.radius
                } else {
                    0
                }
            }
            PatchShape::Disc => {
                let r = u64::from(self.radius);
                let d = u64::from(d);
                // r ≤ u32::MAX, so r² − d² < 2^64 and the root fits in u32.
                u32::try_from((r * r - d * d).isqrt()).unwrap_or(u32::MAX)
            }
        })
    }

    /// The number of pixels in the patch (unclipped).
    #[must_use]
    pub fn area(self) -> u64 {
        (0..=self.radius)
            .map(|d| {
                let h = u64::from(self.chord_half_length(d).unwrap_or(0));
                if d == 0 { 2 * h + 1 } else { 2 * (2 * h + 1) }
            })
            .sum()
    }
}

/// A sample type the minimum filters work on (`u8` and `f32`).
pub(crate) trait Sample: Copy + PartialOrd + Default + std::fmt::Debug {
    /// The neutral element of the minimum.
    const IDENTITY: Self;
    /// The smaller of two samples.
    fn min2(self, other: Self) -> Self;
}

impl Sample for u8 {
    const IDENTITY: Self = u8::MAX;
    #[inline(always)]
    fn min2(self, other: Self) -> Self {
        self.min(other)
    }
}

impl Sample for f32 {
    const IDENTITY: Self = f32::INFINITY;
    #[inline(always)]
    fn min2(self, other: Self) -> Self {
        if other < self { other } else { self }
    }
}

#[inline(always)]
fn min_in_place<T: Sample>(acc: &mut [T], src: &[T]) {
    for (a, &b) in acc.iter_mut().zip(src) {
        *a = a.min2(b);
    }
}

#[inline(always)]
fn min_of_three<T: Sample>(dst: &mut [T], a: &[T], b: &[T], c: &[T]) {
    for (((d, &x), &y), &z) in dst.iter_mut().zip(a).zip(b).zip(c) {
        *d = x.min2(y).min2(z);
    }
}

#[inline(always)]
fn min_of_two<T: Sample>(dst: &mut [T], a: &[T], b: &[T]) {
    for ((d, &x), &y) in dst.iter_mut().zip(a).zip(b) {
        *d = x.min2(y);
    }
}

/// Scratch buffers of one sample type.
#[derive(Debug, Clone, Default)]
pub(crate) struct Scratch<T> {
    chord: Vec<usize>,
    heights: Vec<usize>,
    class_of: Vec<usize>,
    vbuf: Vec<T>,
    g: Vec<T>,
    hs: Vec<T>,
    pad: Vec<T>,
    g1: Vec<T>,
    h1: Vec<T>,
    row: Vec<T>,
    id_row: Vec<T>,
    ring: Vec<T>,
}

/// Reusable scratch space for the dark channel and the other minimum
/// filters of this crate. Once it has seen the largest image and radius, the
/// `_into` functions allocate nothing.
///
/// ```
/// use rhvm_dehaze::{DarkChannel, Patch};
/// use rhvm_core::{GrayImage, RgbImage};
/// let img = RgbImage::from_fn(9, 5, |x, y| image::Rgb([200, (10 * x + y) as u8, 90]));
/// let mut ws = DarkChannel::new();
/// let mut dark = GrayImage::new(0, 0);
/// ws.rgb_into(&img, Patch::disc(1), &mut dark);
/// assert_eq!(dark.dimensions(), (9, 5));
/// // The pixel (4, 2) sees the green of (3, 2), 32.
/// assert_eq!(dark.get_pixel(4, 2).0[0], 32);
/// // Only rows 1..3 (a horizon ROI): the same values, for two rows.
/// let mut band = GrayImage::new(0, 0);
/// ws.rgb_rows_into(&img, Patch::disc(1), 1..3, &mut band)?;
/// assert_eq!(band.get_pixel(4, 1), dark.get_pixel(4, 2));
/// # Ok::<(), rhvm_dehaze::DehazeError>(())
/// ```
#[derive(Debug, Clone, Default)]
pub struct DarkChannel {
    minc: Vec<u8>,
    tmp: Vec<u8>,
    pub(crate) s_u8: Scratch<u8>,
    pub(crate) s_f32: Scratch<f32>,
}

/// Rows `[s0, s1)` of the source that an output band `[y0, y1)` can reach.
fn source_rows(y0: usize, y1: usize, h: usize, r: u32) -> (usize, usize) {
    let r = r as usize;
    (y0.saturating_sub(r), y1.saturating_add(r).min(h))
}

fn check_rows(rows: &Range<u32>, height: u32) -> Result<()> {
    if rows.start > rows.end || rows.end > height {
        return Err(DehazeError::RowsOutOfRange { start: rows.start, end: rows.end, height });
    }
    Ok(())
}

fn fit_gray(dst: &mut GrayImage, w: u32, h: u32) {
    if dst.dimensions() != (w, h) {
        *dst = GrayImage::new(w, h);
    }
}

fn fit_f32(dst: &mut GrayF32Image, w: u32, h: u32) {
    if dst.dimensions() != (w, h) {
        *dst = GrayF32Image::new(w, h);
    }
}

/// The per-pixel minimum over R, G, B of rows `[s0, s1)` into `out`.
pub(crate) fn min_channel_rows(img: &RgbImage, s0: usize, s1: usize, out: &mut Vec<u8>, tmp: &mut Vec<u8>) {
    let w = img.width() as usize;
    let raw: &[u8] = img.as_raw();
    out.clear();
    out.resize(w * (s1 - s0), 0);
    if w == 0 {
        return;
    }
    // Per row: a vectorised minimum of three shifted copies of the
    // interleaved bytes (m[3j] is then the minimum of pixel j), and a stride-3
    // gather.
    tmp.clear();
    tmp.resize(3 * w, 0);
    for (src, dst) in raw[3 * w * s0..3 * w * s1].chunks_exact(3 * w).zip(out.chunks_exact_mut(w)) {
        min_channel_row(src, dst, tmp);
    }
}

/// `dst[j] = m[3 j]`: the stride-3 gather, eight bytes at a time in `u64`
/// registers (SWAR; about 1.6× faster than a byte loop on the x86-64
/// baseline, which has no byte shuffle).
#[inline(always)]
fn gather_every_third(m: &[u8], dst: &mut [u8]) {
    let w = dst.len();
    let full = (w / 8).min(m.len() / 24);
    for (d8, t) in dst[..full * 8].chunks_exact_mut(8).zip(m.chunks_exact(24)) {
        let word = |i: usize| t.get(i..i + 8).and_then(|b| b.try_into().ok()).map_or(0, u64::from_le_bytes);
        let (x0, x1, x2) = (word(0), word(8), word(16));
        let o = (x0 & 0xff)
            | ((x0 >> 16) & 0xff00)
            | ((x0 >> 32) & 0xff_0000)
            | ((x1 << 16) & 0xff00_0000)
            | (x1 & 0xff_0000_0000)
            | ((x1 >> 16) & 0xff00_0000_0000)
            | ((x2 << 32) & 0xff_0000_0000_0000)
            | ((x2 << 16) & 0xff00_0000_0000_0000);
        d8.copy_from_slice(&o.to_le_bytes());
    }
    for (d, v) in dst[full * 8..].iter_mut().zip(m[full * 24..].iter().step_by(3)) {
        *d = *v;
    }
}

/// The channel minimum of one interleaved RGB row (`3 w` bytes) into `dst`
/// (`w` bytes), with `tmp` (≥ `3 w` bytes) as scratch.
#[inline(always)]
fn min_channel_row(src: &[u8], dst: &mut [u8], tmp: &mut [u8]) {
    let w = dst.len();
    if w == 0 {
        return;
    }
    let n = 3 * w - 2;
    for (((m, &a), &b), &c) in tmp[..n].iter_mut().zip(&src[..n]).zip(&src[1..n + 1]).zip(&src[2..n + 2]) {
        *m = a.min(b).min(c);
    }
    gather_every_third(&tmp[..n], dst);
}

pub(crate) fn check_finite(img: &GrayF32Image, s0: usize, s1: usize) -> Result<()> {
    let w = img.width() as usize;
    if w == 0 {
        return Ok(());
    }
    let raw: &[f32] = img.as_raw();
    if raw[w * s0..w * s1].iter().all(|v| v.is_finite()) {
        return Ok(());
    }
    for (i, &v) in raw[w * s0..w * s1].iter().enumerate() {
        if !v.is_finite() {
            let i = i + w * s0;
            return Err(DehazeError::NonFinite { x: (i % w) as u32, y: (i / w) as u32, value: v });
        }
    }
    Ok(())
}

impl DarkChannel {
    /// An empty workspace (buffers grow on first use).
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// The dark channel (eq. 5.1) of an RGB image, written into `dst`
    /// (resized to the image if needed, which is the only allocation).
    pub fn rgb_into(&mut self, img: &RgbImage, patch: Patch, dst: &mut GrayImage) {
        let (w, h) = img.dimensions();
        fit_gray(dst, w, h);
        self.rgb_band(img, patch, 0, h as usize, dst);
    }

    /// The dark channel of rows `rows` of an RGB image only (a horizon
    /// tracker's region of interest). `dst` becomes `width × rows.len()`; its
    /// row `i` is row `rows.start + i` of the full dark channel. The work is
    /// proportional to the band plus `radius` rows on each side.
    ///
    /// # Errors
    /// [`DehazeError::RowsOutOfRange`] if the band is not inside the image.
    pub fn rgb_rows_into(&mut self, img: &RgbImage, patch: Patch, rows: Range<u32>, dst: &mut GrayImage) -> Result<()> {
        check_rows(&rows, img.height())?;
        fit_gray(dst, img.width(), rows.end - rows.start);
        self.rgb_band(img, patch, rows.start as usize, rows.end as usize, dst);
        Ok(())
    }

    fn rgb_band(&mut self, img: &RgbImage, patch: Patch, y0: usize, y1: usize, dst: &mut GrayImage) {
        let (w, h) = (img.width() as usize, img.height() as usize);
        if w == 0 || y0 >= y1 {
            return;
        }
        let (s0, s1) = source_rows(y0, y1, h, patch.radius());
        if uses_chord_kernel(patch) {
            erode_disc_rgb(img.as_raw(), w, s0, s1, y0, y1, patch, &mut self.s_u8, &mut self.tmp, dst);
            return;
        }
        let mut minc = std::mem::take(&mut self.minc);
        min_channel_rows(img, s0, s1, &mut minc, &mut self.tmp);
        erode_rows(&minc, w, s0, s1, y0, y1, patch, &mut self.s_u8, dst);
        self.minc = minc;
    }

    /// The dark channel of a grey image (a thermal frame): the minimum over
    /// the patch.
    pub fn gray_into(&mut self, img: &GrayImage, patch: Patch, dst: &mut GrayImage) {
        let (w, h) = img.dimensions();
        fit_gray(dst, w, h);
        self.gray_band(img, patch, 0, h as usize, dst);
    }

    /// [`DarkChannel::gray_into`] for a band of rows; see
    /// [`DarkChannel::rgb_rows_into`].
    ///
    /// # Errors
    /// [`DehazeError::RowsOutOfRange`] if the band is not inside the image.
    pub fn gray_rows_into(
        &mut self,
        img: &GrayImage,
        patch: Patch,
        rows: Range<u32>,
        dst: &mut GrayImage,
    ) -> Result<()> {
        check_rows(&rows, img.height())?;
        fit_gray(dst, img.width(), rows.end - rows.start);
        self.gray_band(img, patch, rows.start as usize, rows.end as usize, dst);
        Ok(())
    }

    fn gray_band(&mut self, img: &GrayImage, patch: Patch, y0: usize, y1: usize, dst: &mut GrayImage) {
        let (w, h) = (img.width() as usize, img.height() as usize);
        if w == 0 || y0 >= y1 {
            return;
        }
        let (s0, s1) = source_rows(y0, y1, h, patch.radius());
        let raw: &[u8] = img.as_raw();
        erode_rows(&raw[w * s0..w * s1], w, s0, s1, y0, y1, patch, &mut self.s_u8, dst);
    }

    /// The dark channel (patch minimum) of an `f32` grey image.
    ///
    /// # Errors
    /// [`DehazeError::NonFinite`] if a sample is NaN or infinite.
    pub fn f32_into(&mut self, img: &GrayF32Image, patch: Patch, dst: &mut GrayF32Image) -> Result<()> {
        self.f32_rows_into(img, patch, 0..img.height(), dst)
    }

    /// [`DarkChannel::f32_into`] for a band of rows; see
    /// [`DarkChannel::rgb_rows_into`].
    ///
    /// # Errors
    /// [`DehazeError::RowsOutOfRange`] if the band is not inside the image,
    /// [`DehazeError::NonFinite`] if a sample the band depends on is NaN or
    /// infinite.
    pub fn f32_rows_into(
        &mut self,
        img: &GrayF32Image,
        patch: Patch,
        rows: Range<u32>,
        dst: &mut GrayF32Image,
    ) -> Result<()> {
        check_rows(&rows, img.height())?;
        let (w, h) = (img.width() as usize, img.height() as usize);
        let (y0, y1) = (rows.start as usize, rows.end as usize);
        let (s0, s1) = source_rows(y0, y1, h, patch.radius());
        check_finite(img, s0, s1)?;
        fit_f32(dst, img.width(), rows.end - rows.start);
        if w == 0 || y0 >= y1 {
            return Ok(());
        }
        let raw: &[f32] = img.as_raw();
        erode_rows(&raw[w * s0..w * s1], w, s0, s1, y0, y1, patch, &mut self.s_f32, dst);
        Ok(())
    }
}

/// The dark channel (eq. 5.1) of an RGB image.
///
/// ```
/// use rhvm_dehaze::{dark_channel_rgb, Patch};
/// let img = rhvm_core::RgbImage::from_pixel(4, 3, image::Rgb([90, 40, 200]));
/// let dark = dark_channel_rgb(&img, Patch::default());
/// assert!(dark.pixels().all(|p| p.0[0] == 40));
/// ```
#[must_use]
pub fn dark_channel_rgb(img: &RgbImage, patch: Patch) -> GrayImage {
    let mut dst = GrayImage::new(0, 0);
    DarkChannel::new().rgb_into(img, patch, &mut dst);
    dst
}

/// The dark channel of rows `rows` of an RGB image; see
/// [`DarkChannel::rgb_rows_into`].
///
/// # Errors
/// [`DehazeError::RowsOutOfRange`] if the band is not inside the image.
pub fn dark_channel_rgb_rows(img: &RgbImage, patch: Patch, rows: Range<u32>) -> Result<GrayImage> {
    let mut dst = GrayImage::new(0, 0);
    DarkChannel::new().rgb_rows_into(img, patch, rows, &mut dst)?;
    Ok(dst)
}

/// The dark channel of a grey image: its minimum over the patch.
#[must_use]
pub fn dark_channel_gray(img: &GrayImage, patch: Patch) -> GrayImage {
    let mut dst = GrayImage::new(0, 0);
    DarkChannel::new().gray_into(img, patch, &mut dst);
    dst
}

/// The dark channel of rows `rows` of a grey image.
///
/// # Errors
/// [`DehazeError::RowsOutOfRange`] if the band is not inside the image.
pub fn dark_channel_gray_rows(img: &GrayImage, patch: Patch, rows: Range<u32>) -> Result<GrayImage> {
    let mut dst = GrayImage::new(0, 0);
    DarkChannel::new().gray_rows_into(img, patch, rows, &mut dst)?;
    Ok(dst)
}

/// The dark channel of an `f32` grey image.
///
/// # Errors
/// [`DehazeError::NonFinite`] if a sample is NaN or infinite.
pub fn dark_channel_f32(img: &GrayF32Image, patch: Patch) -> Result<GrayF32Image> {
    let mut dst = GrayF32Image::new(0, 0);
    DarkChannel::new().f32_into(img, patch, &mut dst)?;
    Ok(dst)
}

/// The dark channel of rows `rows` of an `f32` grey image.
///
/// # Errors
/// As [`DarkChannel::f32_rows_into`].
pub fn dark_channel_f32_rows(img: &GrayF32Image, patch: Patch, rows: Range<u32>) -> Result<GrayF32Image> {
    let mut dst = GrayF32Image::new(0, 0);
    DarkChannel::new().f32_rows_into(img, patch, rows, &mut dst)?;
    Ok(dst)
}

/// Up to this radius a square goes through the (vectorised) chord kernel;
/// beyond it, through separable vHGW, whose cost does not grow with r.
pub(crate) const SQUARE_CHORD_MAX_RADIUS: u32 = 24;

/// Patch minimum of the source rows `[s0, s1)` (held in `src`, `w` wide) for
/// the output rows `[y0, y1)`, written to `dst` (`w × (y1 − y0)`). The patch
/// is clipped to `[s0, s1)`, which callers choose so that this equals
/// clipping to the image.
#[allow(clippy::too_many_arguments)]
pub(crate) fn erode_rows<T: Sample>(
    src: &[T],
    w: usize,
    s0: usize,
    s1: usize,
    y0: usize,
    y1: usize,
    patch: Patch,
    s: &mut Scratch<T>,
    dst: &mut [T],
) {
    if w == 0 || y0 >= y1 {
        return;
    }
    debug_assert!(s0 <= y0 && y1 <= s1 && src.len() == w * (s1 - s0) && dst.len() == w * (y1 - y0));
    if uses_chord_kernel(patch) {
        erode_disc(src, w, s0, s1, y0, y1, patch, s, dst);
    } else {
        erode_square(src, w, s0, s1, y0, y1, patch.radius() as usize, s, dst);
    }
}

/// Whether `patch` goes through the chord kernel (else separable vHGW).
fn uses_chord_kernel(patch: Patch) -> bool {
    patch.shape() != PatchShape::Square || patch.radius() <= SQUARE_CHORD_MAX_RADIUS
}

/// Fills the chord tables of `s` for `patch` on a `w`-wide band of `nrows`
/// source rows: per column offset `dx ≤ rx` the class of its vertical chord,
/// and the distinct chord half-heights, ascending. Returns `rx`.
fn chord_classes<T: Sample>(patch: Patch, w: usize, nrows: usize, s: &mut Scratch<T>) -> usize {
    let rx = (patch.radius() as usize).min(w - 1);
    let ry = nrows - 1;
    // Half-height of the vertical chord at each column offset, clipped to the
    // rows that exist (a longer chord would see nothing more).
    s.chord.clear();
    s.chord.extend((0..=rx).map(|dx| (patch.chord_half_length(dx as u32).unwrap_or(0) as usize).min(ry)));
    // Distinct heights, ascending (the chord heights fall with |dx|).
    s.heights.clear();
    for &c in s.chord.iter().rev() {
        if s.heights.last() != Some(&c) {
            s.heights.push(c);
        }
    }
    s.class_of.clear();
    let heights = &s.heights;
    s.class_of.extend(s.chord.iter().map(|c| heights.partition_point(|h| h < c)));
    s.vbuf.clear();
    s.vbuf.resize(s.heights.len() * w, T::IDENTITY);
    rx
}

/// One output row (local source row `ly` of `ry + 1`) of the chord kernel:
/// the nested vertical chord minima, then the minimum over the column
/// offsets. `row(i)` is local source row `i`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn chord_row<'a, T: Sample + 'a, F: Fn(usize) -> &'a [T]>(
    ly: usize,
    ry: usize,
    rx: usize,
    w: usize,
    heights: &[usize],
    class_of: &[usize],
    vbuf: &mut [T],
    row: F,
    out: &mut [T],
) {
    let (mut lo, mut hi) = (ly, ly);
    for (ci, &hk) in heights.iter().enumerate() {
        let nlo = ly.saturating_sub(hk);
        let nhi = (ly + hk).min(ry);
        let (before, rest) = vbuf.split_at_mut(ci * w);
        let vk = &mut rest[..w];
        let mut todo = (nlo..lo).chain(hi + 1..=nhi);
        if ci == 0 {
            vk.copy_from_slice(row(ly));
        } else {
            // Usually two new rows (one each end): one fused pass.
            let prev = &before[(ci - 1) * w..][..w];
            match (todo.next(), todo.next()) {
                (None, _) => vk.copy_from_slice(prev),
                (Some(a), None) => min_of_two(vk, prev, row(a)),
                (Some(a), Some(b)) => min_of_three(vk, prev, row(a), row(b)),
            }
        }
        for i in todo {
            min_in_place(vk, row(i));
        }
        (lo, hi) = (nlo, nhi);
    }
    let v = |dx: usize| &vbuf[class_of[dx] * w..][..w];
    out.copy_from_slice(v(0));
    if w <= 2 * rx + 1 {
        for dx in 1..=rx {
            let vd = v(dx);
            min_in_place(&mut out[..w - dx], &vd[dx..]);
            min_in_place(&mut out[dx..], &vd[..w - dx]);
        }
        return;
    }
    // The rx pixels at each end (offsets clipped), one offset at a time.
    for dx in 1..=rx {
        let vd = v(dx);
        for x in (0..rx).chain(w - rx..w) {
            let mut m = out[x];
            if x + dx < w {
                m = m.min2(vd[x + dx]);
            }
            if x >= dx {
                m = m.min2(vd[x - dx]);
            }
            out[x] = m;
        }
    }
    // The interior [rx, w − rx): offsets ±dx and ±(dx + 1) fused in one pass
    // (one load and store of the output row per two offsets).
    let n = w - 2 * rx;
    let mut dx = 1;
    while dx < rx {
        let (va, vb) = (v(dx), v(dx + 1));
        let o = &mut out[rx..rx + n];
        let (a1, a2) = (&va[rx + dx..rx + dx + n], &va[rx - dx..rx - dx + n]);
        let (b1, b2) = (&vb[rx + dx + 1..rx + dx + 1 + n], &vb[rx - dx - 1..rx - dx - 1 + n]);
        for ((((o, &p), &q), &r), &s) in o.iter_mut().zip(a1).zip(a2).zip(b1).zip(b2) {
            *o = o.min2(p).min2(q).min2(r).min2(s);
        }
        dx += 2;
    }
    if dx == rx {
        let va = v(dx);
        let o = &mut out[rx..rx + n];
        for ((o, &p), &q) in o.iter_mut().zip(&va[rx + dx..rx + dx + n]).zip(&va[rx - dx..rx - dx + n]) {
            *o = o.min2(p).min2(q);
        }
    }
}

#[allow(clippy::too_many_arguments)]
fn erode_disc<T: Sample>(
    src: &[T],
    w: usize,
    s0: usize,
    s1: usize,
    y0: usize,
    y1: usize,
    patch: Patch,
    s: &mut Scratch<T>,
    dst: &mut [T],
) {
    let ry = s1 - s0 - 1;
    let rx = chord_classes(patch, w, s1 - s0, s);
    let row = |i: usize| &src[i * w..(i + 1) * w];
    for (y, out) in (y0..y1).zip(dst.chunks_exact_mut(w)) {
        chord_row(y - s0, ry, rx, w, &s.heights, &s.class_of, &mut s.vbuf, row, out);
    }
}

/// The chord kernel straight from interleaved RGB rows `[s0, s1)` (`rgb`
/// holds the whole image): the channel minimum of each source row is
/// computed once, when the window first reaches it, into a ring of
/// `2 h + 1` rows (`h` the largest chord half-height) that stays in the L1
/// cache, instead of a full-frame plane.
#[allow(clippy::too_many_arguments)]
fn erode_disc_rgb(
    rgb: &[u8],
    w: usize,
    s0: usize,
    s1: usize,
    y0: usize,
    y1: usize,
    patch: Patch,
    s: &mut Scratch<u8>,
    tmp: &mut Vec<u8>,
    dst: &mut [u8],
) {
    let ry = s1 - s0 - 1;
    let rx = chord_classes(patch, w, s1 - s0, s);
    let hmax = s.heights.last().copied().unwrap_or(0);
    let n = 2 * hmax + 1;
    let mut ring = std::mem::take(&mut s.ring);
    ring.clear();
    ring.resize(n * w, u8::IDENTITY);
    tmp.clear();
    tmp.resize(3 * w, 0);
    // Next local source row to convert.
    let mut next = (y0 - s0).saturating_sub(hmax);
    for (y, out) in (y0..y1).zip(dst.chunks_exact_mut(w)) {
        let ly = y - s0;
        let need = (ly + hmax).min(ry);
        while next <= need {
            let slot = next % n;
            let g = s0 + next;
            min_channel_row(&rgb[3 * w * g..3 * w * (g + 1)], &mut ring[slot * w..(slot + 1) * w], tmp);
            next += 1;
        }
        let ring_ref = &ring[..];
        let row = |i: usize| &ring_ref[(i % n) * w..(i % n + 1) * w];
        chord_row(ly, ry, rx, w, &s.heights, &s.class_of, &mut s.vbuf, row, out);
    }
    s.ring = ring;
}

/// One-dimensional van Herk / Gil-Werman running minimum of half-width `hw`
/// (window `2hw + 1`, clipped at the ends) of `src` into `out`.
pub(crate) fn vhgw_1d<T: Sample>(
    src: &[T],
    hw: usize,
    pad: &mut Vec<T>,
    g: &mut Vec<T>,
    hs: &mut Vec<T>,
    out: &mut [T],
) {
    let n = src.len();
    if n == 0 {
        return;
    }
    let hw = hw.min(n - 1);
    if hw == 0 {
        out.copy_from_slice(src);
        return;
    }
    let k = 2 * hw + 1;
    let p = n + 2 * hw;
    pad.clear();
    pad.resize(hw, T::IDENTITY);
    pad.extend_from_slice(src);
    pad.resize(p, T::IDENTITY);
    g.clear();
    g.resize(p, T::IDENTITY);
    hs.clear();
    hs.resize(p, T::IDENTITY);
    for (((pb, gb), hb), _) in pad.chunks(k).zip(g.chunks_mut(k)).zip(hs.chunks_mut(k)).zip(0..) {
        let mut m = T::IDENTITY;
        for (gi, &v) in gb.iter_mut().zip(pb) {
            m = m.min2(v);
            *gi = m;
        }
        let mut m = T::IDENTITY;
        for (hi, &v) in hb.iter_mut().zip(pb).rev() {
            m = m.min2(v);
            *hi = m;
        }
    }
    min_of_two(out, &hs[..n], &g[k - 1..k - 1 + n]);
}

#[allow(clippy::too_many_arguments)]
fn erode_square<T: Sample>(
    src: &[T],
    w: usize,
    s0: usize,
    s1: usize,
    y0: usize,
    y1: usize,
    r: usize,
    s: &mut Scratch<T>,
    dst: &mut [T],
) {
    let nrows = s1 - s0;
    let hy = r.min(nrows - 1);
    let hx = r.min(w - 1);
    // Vertical vHGW over the padded sequence of rows, vectorised across the
    // row: padded row i is source row i − hy (identity outside).
    let k = 2 * hy + 1;
    let p = nrows + 2 * hy;
    s.id_row.clear();
    s.id_row.resize(w, T::IDENTITY);
    s.g.clear();
    s.g.resize(p * w, T::IDENTITY);
    s.hs.clear();
    s.hs.resize(p * w, T::IDENTITY);
    let id_row = &s.id_row;
    let prow = |i: usize| if i >= hy && i < hy + nrows { &src[(i - hy) * w..(i - hy + 1) * w] } else { &id_row[..] };
    // Only the padded rows the band needs: [y0 − s0, y1 − s0 + 2hy).
    let (a, b) = (y0 - s0, y1 - s0 + 2 * hy);
    let first_block = a / k;
    let last_block = (b - 1) / k;
    for blk in first_block..=last_block {
        let start = blk * k;
        let end = (start + k).min(p);
        s.g[start * w..(start + 1) * w].copy_from_slice(prow(start));
        for i in start + 1..end {
            let (prev, cur) = s.g.split_at_mut(i * w);
            min_of_two(&mut cur[..w], &prev[(i - 1) * w..], prow(i));
        }
        s.hs[(end - 1) * w..end * w].copy_from_slice(prow(end - 1));
        for i in (start..end - 1).rev() {
            let (cur, next) = s.hs.split_at_mut((i + 1) * w);
            min_of_two(&mut cur[i * w..], &next[..w], prow(i));
        }
    }
    s.row.clear();
    s.row.resize(w, T::IDENTITY);
    for (y, out) in (y0..y1).zip(dst.chunks_exact_mut(w)) {
        let i = y - s0;
        min_of_two(&mut s.row, &s.hs[i * w..(i + 1) * w], &s.g[(i + k - 1) * w..(i + k) * w]);
        vhgw_1d(&s.row, hx, &mut s.pad, &mut s.g1, &mut s.h1, out);
    }
}

/// Plain `O(r²)`-per-pixel definitions, for tests and as the baseline of the
/// benches.
pub mod reference {
    use super::{Patch, Sample};
    use crate::error::Result;
    use rhvm_core::{GrayF32Image, GrayImage, RgbImage};

    fn patch_min<T: Sample>(src: &[T], w: usize, h: usize, patch: Patch, x: usize, y: usize) -> T {
        let r = i64::from(patch.radius());
        let (xi, yi) = (x as i64, y as i64);
        let mut m = T::IDENTITY;
        for dy in (-r).max(-yi)..=r.min(h as i64 - 1 - yi) {
            for dx in (-r).max(-xi)..=r.min(w as i64 - 1 - xi) {
                if patch.contains(dx, dy) {
                    m = m.min2(src[(yi + dy) as usize * w + (xi + dx) as usize]);
                }
            }
        }
        m
    }

    fn erode<T: Sample>(src: &[T], w: usize, h: usize, patch: Patch) -> Vec<T> {
        let mut out = Vec::with_capacity(w * h);
        for y in 0..h {
            for x in 0..w {
                out.push(patch_min(src, w, h, patch, x, y));
            }
        }
        out
    }

    /// The dark channel of an RGB image, straight from eq. 5.1.
    #[must_use]
    pub fn dark_channel_rgb(img: &RgbImage, patch: Patch) -> GrayImage {
        let minc: Vec<u8> = img.pixels().map(|p| p.0[0].min(p.0[1]).min(p.0[2])).collect();
        let (w, h) = img.dimensions();
        let out = erode(&minc, w as usize, h as usize, patch);
        GrayImage::from_raw(w, h, out).unwrap_or_default()
    }

    /// The patch minimum of a grey image.
    #[must_use]
    pub fn dark_channel_gray(img: &GrayImage, patch: Patch) -> GrayImage {
        let (w, h) = img.dimensions();
        let out = erode(img.as_raw(), w as usize, h as usize, patch);
        GrayImage::from_raw(w, h, out).unwrap_or_default()
    }

    /// The patch minimum of an `f32` grey image.
    ///
    /// # Errors
    /// [`crate::DehazeError::NonFinite`] for NaN or infinite samples.
    pub fn dark_channel_f32(img: &GrayF32Image, patch: Patch) -> Result<GrayF32Image> {
        let (w, h) = img.dimensions();
        super::check_finite(img, 0, h as usize)?;
        let out = erode(img.as_raw(), w as usize, h as usize, patch);
        Ok(GrayF32Image::from_raw(w, h, out).unwrap_or_default())
    }
}
