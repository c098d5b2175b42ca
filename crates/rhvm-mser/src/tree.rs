//! The component tree (max-tree or min-tree) built by the linear-time
//! flooding of Nistér & Stewénius (2008), with region features accumulated
//! while the tree is built.

use crate::arch::Arch;
use crate::error::MserError;
use image::{ImageBuffer, Luma};
use serde::{Deserialize, Serialize};

mod sealed {
    pub trait Sealed {}
    impl Sealed for u8 {}
    impl Sealed for u16 {}
}

/// A grey-level pixel type the component tree accepts: `u8` or `u16`.
pub trait Pixel: image::Primitive + Default + sealed::Sealed + Send + Sync + 'static {
    /// The largest value of the type (255 or 65535).
    const MAX: u32;
    /// The value as `u32`.
    fn grey(self) -> u32;
    /// The value from a `u32` that is at most [`Pixel::MAX`] (higher bits are dropped).
    fn from_grey(v: u32) -> Self;
}

impl Pixel for u8 {
    const MAX: u32 = 255;
    #[inline]
    fn grey(self) -> u32 {
        u32::from(self)
    }
    #[inline]
    fn from_grey(v: u32) -> Self {
        (v & 0xff) as u8
    }
}

impl Pixel for u16 {
    const MAX: u32 = 65535;
    #[inline]
    fn grey(self) -> u32 {
        u32::from(self)
    }
    #[inline]
    fn from_grey(v: u32) -> Self {
        (v & 0xffff) as u16
    }
}

/// Which level sets the tree is made of.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
pub enum Polarity {
    /// Components of the upper level sets `{f ≥ t}`: bright blobs (the
    /// max-tree; MSER+; used by area opening).
    #[default]
    Bright,
    /// Components of the lower level sets `{f ≤ t}`: dark blobs (the
    /// min-tree; MSER−; used by area closing).
    Dark,
}

/// A rectangle of pixels: left column, top row, width and height.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
pub struct Rect {
    /// Left column.
    pub x: u32,
    /// Top row.
    pub y: u32,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
}

impl Rect {
    /// A rectangle from its left column, top row, width and height.
    #[must_use]
    pub const fn new(x: u32, y: u32, width: u32, height: u32) -> Self {
        Self { x, y, width, height }
    }

    /// Number of pixels.
    #[must_use]
    pub const fn area(&self) -> u64 {
        self.width as u64 * self.height as u64
    }

    /// Intersection over union with another rectangle (0 when disjoint).
    #[must_use]
    pub fn iou(&self, o: &Self) -> f64 {
        let x0 = self.x.max(o.x);
        let y0 = self.y.max(o.y);
        let x1 = (self.x + self.width).min(o.x + o.width);
        let y1 = (self.y + self.height).min(o.y + o.height);
        if x1 <= x0 || y1 <= y0 {
            return 0.0;
        }
        let inter = f64::from(x1 - x0) * f64::from(y1 - y0);
        inter / (self.area() as f64 + o.area() as f64 - inter)
    }
}

/// The ellipse with the same first and second moments as a region.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct Ellipse {
    /// Semi-major axis in pixels, `2√λ₁` (λ₁ the larger eigenvalue of the covariance).
    pub semi_major: f64,
    /// Semi-minor axis in pixels, `2√λ₂`.
    pub semi_minor: f64,
    /// Angle of the major axis from the +x axis towards +y (image rows go down), radians in (−π/2, π/2].
    pub orientation: f64,
    /// Eccentricity `√(1 − λ₂/λ₁)`: 0 for a disc, towards 1 for a line.
    pub eccentricity: f64,
}

impl Ellipse {
    /// The ellipse from a covariance `[σxx, σxy, σyy]` in pixels².
    #[must_use]
    pub fn from_covariance(c: [f64; 3]) -> Self {
        let [a, b, d] = c;
        let tr = 0.5 * (a + d);
        let disc = (0.25 * (a - d) * (a - d) + b * b).sqrt();
        let l1 = (tr + disc).max(0.0);
        let l2 = (tr - disc).max(0.0);
        let orientation = if b == 0.0 && a >= d { 0.0 } else { 0.5 * (2.0 * b).atan2(a - d) };
        let eccentricity = if l1 > 0.0 { (1.0 - l2 / l1).max(0.0).sqrt() } else { 0.0 };
        Self { semi_major: 2.0 * l1.sqrt(), semi_minor: 2.0 * l2.sqrt(), orientation, eccentricity }
    }
}

/// The features of one component (a node of the tree), in image coordinates
/// and grey levels of the input.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct RegionFeatures {
    /// Number of pixels.
    pub area: u32,
    /// Bounding box.
    pub bbox: Rect,
    /// Centre of mass `[x, y]` in pixels.
    pub centroid: [f64; 2],
    /// Mean grey level.
    pub mean: f64,
    /// Minimum grey level.
    pub min: u32,
    /// Maximum grey level.
    pub max: u32,
    /// The threshold that makes the component: its minimum grey for
    /// [`Polarity::Bright`], its maximum for [`Polarity::Dark`].
    pub level: u32,
    /// Variation ψ (eq. 6.1) for the `delta` last passed to
    /// [`ComponentTree::compute_variation`]; `None` when it was not computed.
    pub variation: Option<f64>,
    /// Covariance of the pixel coordinates `[σxx, σxy, σyy]` in pixels²
    /// (second central moments divided by the area).
    pub covariance: [f64; 3],
    /// The equivalent ellipse.
    pub ellipse: Ellipse,
}

/// Index of a node in a [`ComponentTree`]. Valid until the tree is rebuilt.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct NodeId(pub u32);

impl NodeId {
    /// The index as `usize`.
    #[must_use]
    pub const fn index(self) -> usize {
        self.0 as usize
    }
}

const NONE: u32 = u32::MAX;
/// Flag of a flooded (or border) pixel in the padded key buffer.
const VISITED: u32 = 1 << 31;
/// Key of the padded border: visited, and above every level, so that the
/// on-demand floods of a node's pixels stop at it with the level test alone.
const BORDER: u32 = VISITED | (1 << 30);
/// Which buffer of [`Keys`] holds the padded keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
enum KeyKind {
    /// `u8` keys for 8-bit images whose key 255 is unused, or freed by a
    /// skipped level: a visited pixel (and the border) is 255.
    #[default]
    Byte,
    /// `u16` keys for the other 8-bit images; the visited flag is bit 15.
    Narrow,
    /// `u32` keys for 16-bit images; the visited flag is bit 31.
    Wide,
}

/// The padded keys: `u8` for 8-bit images (half the memory of `u16` keys;
/// key 255 is freed by skipping an unused level when needed), `u16` for
/// 8-bit images that use all 256 levels, `u32` for 16-bit ones.
#[derive(Debug, Clone, Default)]
struct Keys {
    wide: Vec<u32>,
    narrow: Vec<u16>,
    byte: Vec<u8>,
    kind: KeyKind,
    /// Padded size `(pw, ph)` each buffer's border was written for (byte,
    /// narrow, wide): a buffer is kept while the size stays.
    layouts: [(usize, usize); 3],
}

impl Keys {
    fn len(&self) -> usize {
        match self.kind {
            KeyKind::Byte => self.byte.len(),
            KeyKind::Narrow => self.narrow.len(),
            KeyKind::Wide => self.wide.len(),
        }
    }

    /// The key of padded pixel `p` without the visited flag (above every
    /// level on the border). For `u8` keys the flood overwrites the visited
    /// pixels' keys, which the builds that read them afterwards restore.
    #[inline]
    fn level(&self, p: usize) -> u32 {
        match self.kind {
            KeyKind::Byte => u32::from(self.byte[p]),
            KeyKind::Narrow => u32::from(self.narrow[p] & 0x7fff),
            KeyKind::Wide => self.wide[p] & !VISITED,
        }
    }
}

/// A padded key type. A visited pixel's key (and the border's) is never
/// below a level, so the flood's descent test needs no visited test.
trait Key: Copy + Send + Sync + 'static {
    /// The border's key: visited, and above every level.
    const BORDER: u32;
    /// Whether the boundary heap's bitmask needs a summary level (more than 256 levels).
    const SUMMARY: bool;
    /// The largest level (`2^k − 1`): the level tables have one entry more.
    const LEVEL_MASK: usize;
    fn get(self) -> u32;
    fn set(v: u32) -> Self;
    /// Whether key `k` (from [`Key::get`]) is a pixel not yet visited.
    fn free(k: u32) -> bool;
    /// The key stored for a visited pixel of key `k`.
    fn mark(k: u32) -> u32;
    fn pick(k: &mut Keys) -> &mut Vec<Self>;
}

/// One [`Key`] impl: the buffer of [`Keys`] it lives in, its border key,
/// summary flag and level mask, and its visited test and mark.
macro_rules! key_impl {
    ($t:ty, $field:ident, $border:expr, $summary:expr, $levels:expr, |$k:ident| $free:expr, $mark:expr) => {
        impl Key for $t {
            const BORDER: u32 = $border;
            const SUMMARY: bool = $summary;
            const LEVEL_MASK: usize = $levels;
            #[inline]
            fn get(self) -> u32 {
                u32::from(self)
            }
            #[inline]
            fn set(v: u32) -> Self {
                v as $t
            }
            #[inline]
            fn free($k: u32) -> bool {
                $free
            }
            #[inline]
            fn mark($k: u32) -> u32 {
                $mark
            }
            fn pick(k: &mut Keys) -> &mut Vec<Self> {
                &mut k.$field
            }
        }
    };
}

// u8: 255 is the visited mark (and the border); levels up to 254
key_impl!(u8, byte, 255, false, 255, |k| k != 255, k | 255);
// u16: bit 15 is the visited flag; levels up to 255
key_impl!(u16, narrow, (1 << 15) | (1 << 14), false, 255, |k| k & (1 << 15) == 0, k | (1 << 15));
// u32: bit 31 is the visited flag; levels up to 65535
key_impl!(u32, wide, BORDER, true, 65535, |k| k & VISITED == 0, k | VISITED);

/// Largest image side (coordinates are kept as `u16`).
pub const MAX_SIDE: u32 = 65535;
/// Largest number of pixels.
pub const MAX_PIXELS: u64 = 1 << 28;

/// What a build computes besides the nodes' areas and links.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Build {
    /// Moments of every node and the node of every pixel (the public builds).
    Full,
    /// The node of every pixel (the area filters' reconstruction).
    Labels,
    /// Nothing more (MSER).
    Areas,
}

/// Area and links of one node: all the flood and the MSER tests need (16 bytes).
#[derive(Debug, Clone, Copy)]
struct Node {
    area: u32,
    /// Level in key space (`key = grey` for Dark, `MAX − grey` for Bright).
    level: u32,
    /// Parent node (`NONE` for the root and for open components).
    parent: u32,
    /// A pixel (padded index) of the node at its own level.
    seed: u32,
}

impl Node {
    #[inline]
    fn fresh(level: u32, seed: u32) -> Self {
        Self { area: 0, level, parent: NONE, seed }
    }
}

/// Grey extremum, bounding box and first and second moments of one node.
#[derive(Debug, Clone, Copy)]
struct Moments {
    /// Smallest key in the component (its extremum: the brightest grey for Bright).
    kext: u32,
    x0: u16,
    y0: u16,
    x1: u16,
    y1: u16,
    sk: u64,
    sx: u64,
    sy: u64,
    sxx: u64,
    sxy: u64,
    syy: u64,
}

impl Moments {
    #[inline]
    fn fresh(kext: u32) -> Self {
        Self { kext, x0: u16::MAX, y0: u16::MAX, x1: 0, y1: 0, sk: 0, sx: 0, sy: 0, sxx: 0, sxy: 0, syy: 0 }
    }

    /// Adds one pixel of key `k` at `(x, y)` (the extremum is not updated).
    #[inline]
    fn add(&mut self, k: u32, x: u64, y: u64) {
        self.sk += u64::from(k);
        self.sx += x;
        self.sy += y;
        self.sxx += x * x;
        self.sxy += x * y;
        self.syy += y * y;
        let (xs, ys) = (x as u16, y as u16);
        self.x0 = self.x0.min(xs);
        self.x1 = self.x1.max(xs);
        self.y0 = self.y0.min(ys);
        self.y1 = self.y1.max(ys);
    }

    #[inline]
    fn absorb(&mut self, o: &Self) {
        self.kext = self.kext.min(o.kext);
        self.x0 = self.x0.min(o.x0);
        self.y0 = self.y0.min(o.y0);
        self.x1 = self.x1.max(o.x1);
        self.y1 = self.y1.max(o.y1);
        self.sk += o.sk;
        self.sx += o.sx;
        self.sy += o.sy;
        self.sxx += o.sxx;
        self.sxy += o.sxy;
        self.syy += o.syy;
    }
}

/// A component tree of a grey image (or of a rectangle of it).
///
/// Each node is a connected component (4-connectivity) of a level set
/// `{f ≥ t}` ([`Polarity::Bright`], the max-tree) or `{f ≤ t}`
/// ([`Polarity::Dark`], the min-tree) that holds at least one pixel of grey
/// exactly `t`: the canonical, compressed tree. The tree is built by the
/// flooding algorithm of Nistér & Stewénius, "Linear time maximally stable
/// extremal regions" (ECCV 2008): a boundary heap of per-level stacks
/// addressed through a two-level bitmask, and a stack of open components, so
/// the build is O(N + L) for N pixels and L grey levels, with no sorting and
/// no union–find. The area, bounding box, grey sum, extremum and first and
/// second coordinate moments of every node are accumulated as pixels join
/// it (no second pass); [`ComponentTree::features`] turns them into
/// [`RegionFeatures`].
///
/// The struct is a reusable workspace: rebuilding it for frames of the same
/// size allocates nothing.
///
/// # Panics
/// The accessors that take a [`NodeId`] (`parent`, `area`, `level`,
/// `bbox`, `features`, `variation`) panic on an id that is not a node of
/// the current tree, a programmer error; ids from [`ComponentTree::bottom_up`],
/// [`ComponentTree::root`] or [`ComponentTree::node_of_pixel`] are always
/// valid, and [`ComponentTree::check_node`] checks others.
///
/// ```
/// use rhvm_mser::{ComponentTree, Polarity};
/// use rhvm_core::GrayImage;
/// // Two bright dots on a dark background.
/// let mut img = GrayImage::new(5, 3);
/// img.put_pixel(1, 1, image::Luma([200]));
/// img.put_pixel(3, 1, image::Luma([100]));
/// let mut tree = ComponentTree::new();
/// tree.build(&img, Polarity::Bright)?;
/// assert_eq!(tree.len(), 3); // the background (root) and the two dots
/// let root = tree.features(tree.root());
/// assert_eq!((root.area, root.min, root.max), (15, 0, 200));
/// # Ok::<(), rhvm_mser::MserError>(())
/// ```
#[derive(Debug, Clone, Default)]
pub struct ComponentTree {
    width: u32,
    height: u32,
    origin: (u32, u32),
    pw: usize,
    polarity: Polarity,
    /// `MAX` of the pixel type, and the xor mask grey → key.
    pix_max: u32,
    key_mask: u32,
    /// Whether the build accumulated the moments of every node (`mom`).
    moments: bool,
    /// Whether the build labelled every pixel with its node (`node_of`).
    labels: bool,
    /// Padded size `(pw, ph)` the border of `node_of` was written for.
    node_layout: (usize, usize),
    /// For `u8` keys of an image that has key 255: the unused key level
    /// taken out (the keys above it are one lower during the flood, and the
    /// nodes' levels are put back after it); [`NONE`] otherwise.
    skip: u32,
    /// Padded keys, `Key::BORDER` on the border, flooded pixels marked (`Key::mark`).
    keys: Keys,
    start: Vec<u32>,
    top: Vec<u32>,
    heap: Vec<u32>,
    bits: Vec<u64>,
    summary: Vec<u64>,
    stack: Vec<u32>,
    nodes: Vec<Node>,
    mom: Vec<Moments>,
    order: Vec<u32>,
    node_of: Vec<u32>,
    psi: Vec<f32>,
    psi_delta: u32,
    // scratch for queries
    /// Query floods' marks: `stamp[p] == stamp_now` once `p` is seen (one
    /// byte per padded pixel, cleared every 255 queries).
    stamp: Vec<u8>,
    stamp_now: u8,
    queue: Vec<u32>,
    out_level: Vec<u32>,
    keep: Vec<bool>,
    /// Tests: build 8-bit images with `u16` keys even where `u8` keys fit.
    #[cfg(test)]
    force_narrow: bool,
    /// Tests: run the baseline code even on a CPU with x86-64-v3.
    #[cfg(test)]
    force_baseline: bool,
}

impl ComponentTree {
    /// An empty workspace.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Builds the tree of a whole image.
    ///
    /// # Errors
    /// [`MserError::EmptyImage`] for a 0-pixel image, [`MserError::TooLarge`]
    /// beyond [`MAX_SIDE`] or [`MAX_PIXELS`].
    pub fn build<P: Pixel>(&mut self, img: &ImageBuffer<Luma<P>, Vec<P>>, polarity: Polarity) -> Result<(), MserError> {
        let roi = Rect::new(0, 0, img.width(), img.height());
        self.build_roi(img, roi, polarity)
    }

    /// Builds the tree of the rectangle `roi` of `img`. Features and pixel
    /// coordinates are reported in the coordinates of `img`.
    ///
    /// # Errors
    /// As [`ComponentTree::build`], and [`MserError::RoiOutside`] when `roi`
    /// is not inside `img`.
    pub fn build_roi<P: Pixel>(
        &mut self,
        img: &ImageBuffer<Luma<P>, Vec<P>>,
        roi: Rect,
        polarity: Polarity,
    ) -> Result<(), MserError> {
        self.build_slice(img.as_raw(), img.width(), img.height(), roi, polarity, Build::Full)
    }

    /// Builds the tree from a raw row-major buffer of `width × height` pixels.
    ///
    /// # Errors
    /// As [`ComponentTree::build_roi`], and [`MserError::BufferSize`] when
    /// `data.len() != width·height`.
    pub fn build_from_slice<P: Pixel>(
        &mut self,
        data: &[P],
        width: u32,
        height: u32,
        polarity: Polarity,
    ) -> Result<(), MserError> {
        self.build_slice(data, width, height, Rect::new(0, 0, width, height), polarity, Build::Full)
    }

    pub(crate) fn build_slice<P: Pixel>(
        &mut self,
        data: &[P],
        width: u32,
        height: u32,
        roi: Rect,
        polarity: Polarity,
        mode: Build,
    ) -> Result<(), MserError> {
        if data.len() as u64 != u64::from(width) * u64::from(height) {
            return Err(MserError::BufferSize { len: data.len(), width, height });
        }
        check_size(roi.width, roi.height)?;
        if u64::from(roi.x) + u64::from(roi.width) > u64::from(width)
            || u64::from(roi.y) + u64::from(roi.height) > u64::from(height)
        {
            return Err(MserError::RoiOutside { x: roi.x, y: roi.y, w: roi.width, h: roi.height, width, height });
        }
        // the flood and the passes around it as x86-64-v3 code where the CPU has it
        self.arch().run(
            #[inline(always)]
            || {
                self.prepare(data, width as usize, roi, polarity, mode);
                match (self.keys.kind, mode) {
                    (KeyKind::Byte, Build::Full) => self.flood::<u8, true, true>(),
                    (KeyKind::Byte, Build::Labels) => self.flood::<u8, false, true>(),
                    (KeyKind::Byte, Build::Areas) => self.flood::<u8, false, false>(),
                    (KeyKind::Narrow, Build::Full) => self.flood::<u16, true, true>(),
                    (KeyKind::Narrow, Build::Labels) => self.flood::<u16, false, true>(),
                    (KeyKind::Narrow, Build::Areas) => self.flood::<u16, false, false>(),
                    (KeyKind::Wide, Build::Full) => self.flood::<u32, true, true>(),
                    (KeyKind::Wide, Build::Labels) => self.flood::<u32, false, true>(),
                    (KeyKind::Wide, Build::Areas) => self.flood::<u32, false, false>(),
                }
                self.unskip_levels();
                // `u8` keys lost their levels to the visited marks; the on-demand
                // floods of the public and the detector's trees read them (the area
                // filters' trees do not: their keys are rewritten or dropped). An
                // image with key 255 has its keys restored as `u16`.
                if self.keys.kind == KeyKind::Byte && mode != Build::Labels {
                    let (pw, mask) = (self.pw, self.key_mask);
                    if self.skip == NONE {
                        copy_keys(data, width as usize, roi, pw, mask, NONE, &mut self.keys.byte);
                    } else {
                        self.set_layout(pw, roi.height as usize + 2, KeyKind::Narrow);
                        copy_keys(data, width as usize, roi, pw, mask, NONE, &mut self.keys.narrow);
                    }
                }
            },
        );
        self.moments = mode == Build::Full;
        self.labels = mode != Build::Areas;
        Ok(())
    }

    /// Copies the keys into the padded buffer, counts the histogram and lays
    /// out the boundary heap. The border (key [`BORDER`]) and `node_of`'s
    /// border are written only when the padded size changes: the flood never
    /// writes them, and every inner pixel is rewritten by each build.
    #[inline(always)]
    fn prepare<P: Pixel>(&mut self, data: &[P], stride: usize, roi: Rect, polarity: Polarity, mode: Build) {
        let w = roi.width as usize;
        let h = roi.height as usize;
        let pw = w + 2;
        let ph = h + 2;
        self.width = roi.width;
        self.height = roi.height;
        self.origin = (roi.x, roi.y);
        self.pw = pw;
        self.polarity = polarity;
        self.pix_max = P::MAX;
        self.key_mask = match polarity {
            Polarity::Bright => P::MAX,
            Polarity::Dark => 0,
        };
        let levels = P::MAX as usize + 1;
        self.start.clear();
        self.start.resize(levels + 1, 0);
        let mask = self.key_mask;
        count_keys(data, stride, roi, mask, &mut self.start[1..]);
        // the full builds' grey sums need the keys themselves: no skipped level
        self.skip = NONE;
        let kind = if P::MAX > 255 { KeyKind::Wide } else { self.byte_keys(mode != Build::Full) };
        self.set_layout(pw, ph, kind);
        let skip = self.skip;
        match kind {
            KeyKind::Byte => copy_keys(data, stride, roi, pw, mask, skip, &mut self.keys.byte),
            KeyKind::Narrow => copy_keys(data, stride, roi, pw, mask, skip, &mut self.keys.narrow),
            KeyKind::Wide => copy_keys(data, stride, roi, pw, mask, skip, &mut self.keys.wide),
        }
        self.layout_heap();
    }

    /// From the 8-bit histogram in `start[1..]`: `u8` keys when key 255 is
    /// unused, or (with `may_skip`) when some other level is unused — that
    /// level is taken out (`skip`) and the histogram moved down over it;
    /// `u16` keys otherwise.
    #[inline(always)]
    fn byte_keys(&mut self, may_skip: bool) -> KeyKind {
        debug_assert_eq!(self.skip, NONE, "the callers reset the skipped level");
        if self.narrow_only() {
            return KeyKind::Narrow;
        }
        if self.start[256] == 0 {
            // no pixel has key 255: it can mark the visited pixels
            return KeyKind::Byte;
        }
        if !may_skip {
            return KeyKind::Narrow;
        }
        match (0..255usize).rev().find(|&l| self.start[l + 1] == 0) {
            Some(u) => {
                self.start.copy_within(u + 2..=256, u + 1);
                self.start[256] = 0;
                self.skip = u as u32;
                KeyKind::Byte
            }
            None => KeyKind::Narrow,
        }
    }

    /// Puts back the nodes' levels of a flood with a skipped level.
    #[inline(always)]
    fn unskip_levels(&mut self) {
        let skip = self.skip;
        if skip != NONE {
            for n in &mut self.nodes {
                n.level = unskipped(n.level, skip);
            }
        }
    }

    #[cfg(test)]
    fn narrow_only(&self) -> bool {
        self.force_narrow
    }

    #[cfg(not(test))]
    #[inline]
    fn narrow_only(&self) -> bool {
        false
    }

    /// Selects the key buffer; its border (key [`Key::BORDER`]) and
    /// `node_of`'s border are written only when the padded size changes: the
    /// flood never writes them, and every inner pixel is rewritten by each
    /// build. The buffers of the other key types are kept.
    fn set_layout(&mut self, pw: usize, ph: usize, kind: KeyKind) {
        if self.node_layout != (pw, ph) {
            self.node_layout = (pw, ph);
            self.node_of.clear();
            self.node_of.resize(pw * ph, NONE);
        }
        let k = &mut self.keys;
        k.kind = kind;
        let i = kind as usize;
        if k.layouts[i] != (pw, ph) {
            k.layouts[i] = (pw, ph);
            match kind {
                KeyKind::Byte => fresh(&mut k.byte, pw * ph, <u8 as Key>::BORDER as u8),
                KeyKind::Narrow => fresh(&mut k.narrow, pw * ph, <u16 as Key>::BORDER as u16),
                KeyKind::Wide => fresh(&mut k.wide, pw * ph, BORDER),
            }
        }
    }

    /// From the histogram in `start[1..]`: the offsets of the boundary
    /// heap's stacks, and the per-build state cleared.
    #[inline(always)]
    fn layout_heap(&mut self) {
        let levels = self.pix_max as usize + 1;
        let n = self.width as usize * self.height as usize;
        // prefix sums: start[l] = number of pixels with key < l, the offset of level l
        let mut s = 0u32;
        for v in &mut self.start {
            s += *v;
            *v = s;
        }
        self.top.clear();
        self.top.extend_from_slice(&self.start[..levels]);
        // the heap is written before it is read: no need to clear it
        self.heap.resize(n, 0);
        let words = levels.div_ceil(64);
        self.bits.clear();
        self.bits.resize(words, 0);
        self.summary.clear();
        self.summary.resize(words.div_ceil(64), 0);
        self.nodes.clear();
        // at most one node per pixel: the pushes never reallocate
        self.nodes.reserve(n);
        self.mom.clear();
        self.order.clear();
        self.order.reserve(n);
        self.psi.clear();
        self.psi_delta = 0;
        self.stack.clear();
    }

    /// The flood of Nistér & Stewénius. With `MOMENTS`, the grey sum,
    /// extremum, bounding box and coordinate moments of every node are
    /// accumulated too (into `mom`, parallel to `nodes`).
    #[inline(always)]
    fn flood<K: Key, const MOMENTS: bool, const LABELS: bool>(&mut self) {
        let pw = self.pw;
        let offs: [usize; 4] = [1, pw, usize::MAX, pw.wrapping_neg()];
        let magic = u64::MAX / pw as u64 + 1;
        let Self { keys, start, top, heap, bits, summary, stack, nodes, mom, order, node_of, .. } = self;
        // fixed-size buffers as slices, so their pointers and lengths stay in registers
        let keys = K::pick(keys).as_mut_slice();
        // the level tables have exactly `LEVEL_MASK + 1` entries (bitmask
        // words: one per 64 levels): resliced to that constant length and
        // indexed by masked levels, they need no bounds checks (the masks do
        // not change a level)
        const { assert!((K::LEVEL_MASK + 1).is_power_of_two()) };
        let lm = K::LEVEL_MASK;
        let start = &start[..=lm];
        let top = &mut top[..=lm];
        let heap = heap.as_mut_slice();
        let bits = &mut bits[..=lm >> 6];
        let summary = &mut summary[..=lm >> 12];
        let node_of = node_of.as_mut_slice();

        let mut cur = pw + 1;
        let mut cur_key = keys[cur].get();
        keys[cur] = K::set(K::mark(cur_key));
        // the open component on top of the stack is kept out of it, in `tn`,
        // and its area in a register (`nodes[tn].area` is stale until written back)
        let mut tn = 0u32;
        let mut tn_area = 0u32;
        // the current level's stack top and bottom in registers: `top[cur_key]`
        // is stale while the flood is at that level, and written back when it
        // leaves it (so a pop does not wait for the last push's store of the top)
        let mut ctop = top[cur_key as usize & lm];
        let mut cstart = start[cur_key as usize & lm];
        nodes.push(Node::fresh(cur_key, cur as u32));
        if MOMENTS {
            mom.push(Moments::fresh(cur_key));
        }
        loop {
            // the four neighbours, unrolled. A pixel pushed back by a descent
            // scans all four again when it is popped: the ones already seen
            // are visited, so this costs a few loads and saves tracking the
            // edge to resume from.
            macro_rules! push {
                ($pk:expr, $entry:expr) => {{
                    let pk: usize = $pk & lm;
                    // at the current level the top is `ctop` (the store into
                    // the stale `top[cur_key]` is harmless; a select without a
                    // branch, `select_unpredictable`, measured slower)
                    let same = pk == cur_key as usize;
                    let tm = top[pk];
                    let t = if same { ctop } else { tm };
                    heap[t as usize] = $entry;
                    top[pk] = t + 1;
                    ctop = if same { t + 1 } else { ctop };
                    let w = pk >> 6;
                    if K::SUMMARY {
                        summary[w >> 6] |= 1 << (w & 63);
                    }
                    bits[w] |= 1 << (pk & 63);
                }};
            }
            macro_rules! step {
                ($e:literal, $l:lifetime) => {
                    {
                        let n = cur.wrapping_add(offs[$e]);
                        let nk = keys[n].get();
                        // a visited pixel's key (marked) is never below cur_key
                        if nk < cur_key {
                            // descend: open a component at the lower key
                            keys[n] = K::set(K::mark(nk));
                            // push `cur` back on the current level's stack, whose
                            // top is written back: the flood leaves the level
                            let ck = cur_key as usize & lm;
                            heap[ctop as usize] = cur as u32;
                            top[ck] = ctop + 1;
                            let w = ck >> 6;
                            if K::SUMMARY {
                                summary[w >> 6] |= 1 << (w & 63);
                            }
                            bits[w] |= 1 << (ck & 63);
                            cur = n;
                            cur_key = nk;
                            ctop = top[nk as usize & lm];
                            cstart = start[nk as usize & lm];
                            nodes[tn as usize].area = tn_area;
                            tn_area = 0;
                            stack.push(tn);
                            tn = nodes.len() as u32;
                            nodes.push(Node::fresh(nk, n as u32));
                            if MOMENTS {
                                mom.push(Moments::fresh(nk));
                            }
                            continue $l;
                        }
                        if K::free(nk) {
                            keys[n] = K::set(K::mark(nk));
                            push!(nk as usize, n as u32);
                        }
                    }
                };
            }
            'explore: loop {
                step!(0, 'explore);
                step!(1, 'explore);
                step!(2, 'explore);
                step!(3, 'explore);
                break;
            }
            // all edges explored: the pixel joins the open component
            if LABELS {
                node_of[cur] = tn;
            }
            tn_area += 1;
            if MOMENTS {
                let yp = ((u128::from(magic) * cur as u128) >> 64) as usize;
                let x = (cur - yp * pw - 1) as u64;
                let y = (yp - 1) as u64;
                mom[tn as usize].add(cur_key, x, y);
            }
            // pop the lowest boundary pixel. Fast path: the stack of the
            // current level is not empty (most pops), found from its top
            // alone — no bitmask search on the dependency chain from one
            // pixel to the next, and no level change
            let ck = cur_key as usize & lm;
            if ctop != cstart {
                ctop -= 1;
                let entry = heap[ctop as usize];
                // the level's bit goes when its stack empties, without a branch
                if K::SUMMARY {
                    let w = ck >> 6;
                    bits[w] &= !(u64::from(ctop == cstart) << (ck & 63));
                    summary[w >> 6] &= !(u64::from(bits[w] == 0) << (w & 63));
                }
                cur = entry as usize;
                continue;
            }
            // the level is left with its stack empty
            top[ck] = ctop;
            let found = if K::SUMMARY {
                find_from(bits, summary, cur_key as usize)
            } else {
                // 8-bit keys: the pops of the current level leave its bit
                // alone (the bit of every other level is exact), so it is
                // cleared here, where its stack is empty
                bits[ck >> 6] &= !(1 << (ck & 63));
                find_small(bits, ck)
            };
            let Some(lvl) = found.map(|l| l & lm) else {
                nodes[tn as usize].area = tn_area;
                break;
            };
            let t = top[lvl] - 1;
            // lvl becomes the current level: its top lives in `ctop`
            ctop = t;
            cstart = start[lvl];
            let entry = heap[t as usize];
            if K::SUMMARY && t == start[lvl] {
                let w = lvl >> 6;
                bits[w] &= !(1 << (lvl & 63));
                if K::SUMMARY && bits[w] == 0 {
                    summary[w >> 6] &= !(1 << (w & 63));
                }
            }
            let next = entry as usize;
            let new_level = lvl as u32;
            if new_level != cur_key {
                // raise or merge the open components up to new_level
                nodes[tn as usize].area = tn_area;
                loop {
                    let second_level = stack.last().map_or(u32::MAX, |&s| nodes[s as usize].level);
                    if new_level < second_level {
                        // the component grows to new_level: its node at the old level is closed
                        let id = nodes.len() as u32;
                        let mut a = nodes[tn as usize];
                        a.level = new_level;
                        a.seed = next as u32;
                        nodes[tn as usize].parent = id;
                        nodes.push(a);
                        if MOMENTS {
                            let m = mom[tn as usize];
                            mom.push(m);
                        }
                        order.push(tn);
                        tn = id;
                        break;
                    }
                    // merge into the component below on the stack
                    let Some(s) = stack.pop() else { break };
                    nodes[tn as usize].parent = s;
                    order.push(tn);
                    let ar = nodes[tn as usize].area;
                    nodes[s as usize].area += ar;
                    if MOMENTS {
                        let m = mom[tn as usize];
                        mom[s as usize].absorb(&m);
                    }
                    tn = s;
                    if new_level == second_level {
                        break;
                    }
                }
                tn_area = nodes[tn as usize].area;
            }
            cur = next;
            cur_key = new_level;
        }
        // close the components left open
        while let Some(s) = stack.pop() {
            nodes[tn as usize].parent = s;
            let ar = nodes[tn as usize].area;
            nodes[s as usize].area += ar;
            if MOMENTS {
                let m = mom[tn as usize];
                mom[s as usize].absorb(&m);
            }
            order.push(tn);
            tn = s;
        }
        order.push(tn);
    }

    /// Number of nodes.
    #[must_use]
    pub fn len(&self) -> usize {
        self.nodes.len()
    }

    /// True before the first build.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.nodes.is_empty()
    }

    /// Width of the tree's image (or ROI).
    #[must_use]
    pub fn width(&self) -> u32 {
        self.width
    }

    /// Height of the tree's image (or ROI).
    #[must_use]
    pub fn height(&self) -> u32 {
        self.height
    }

    /// The rectangle of the source image the tree was built on.
    #[must_use]
    pub fn roi(&self) -> Rect {
        Rect::new(self.origin.0, self.origin.1, self.width, self.height)
    }

    /// The polarity of the last build.
    #[must_use]
    pub fn polarity(&self) -> Polarity {
        self.polarity
    }

    /// The root: the whole image (or ROI).
    ///
    /// # Panics
    /// If the tree was never built.
    #[must_use]
    pub fn root(&self) -> NodeId {
        NodeId(self.order[self.order.len() - 1])
    }

    /// The parent of a node (`None` for the root).
    #[must_use]
    pub fn parent(&self, n: NodeId) -> Option<NodeId> {
        let p = self.nodes[n.index()].parent;
        (p != NONE).then_some(NodeId(p))
    }

    /// The nodes ordered so that every node comes before its parent (the
    /// order in which the flooding closed them); the root is last.
    #[must_use]
    pub fn bottom_up(&self) -> impl DoubleEndedIterator<Item = NodeId> + ExactSizeIterator + '_ {
        self.order.iter().map(|&n| NodeId(n))
    }

    /// Area of a node in pixels.
    #[must_use]
    pub fn area(&self, n: NodeId) -> u32 {
        self.nodes[n.index()].area
    }

    /// Grey level of a node (its threshold `t`).
    #[must_use]
    pub fn level(&self, n: NodeId) -> u32 {
        self.nodes[n.index()].level ^ self.key_mask
    }

    /// The node a pixel belongs to at its own grey level (the smallest
    /// component that holds it), `x, y` in source-image coordinates.
    /// `None` outside the tree's rectangle, and on the trees of
    /// [`crate::Mser::tree`], which do not label the pixels.
    #[must_use]
    pub fn node_of_pixel(&self, x: u32, y: u32) -> Option<NodeId> {
        let (ox, oy) = self.origin;
        if !self.labels || x < ox || y < oy || x >= ox + self.width || y >= oy + self.height || self.is_empty() {
            return None;
        }
        let p = (y - oy + 1) as usize * self.pw + (x - ox + 1) as usize;
        Some(NodeId(self.node_of[p]))
    }

    /// Bounding box of a node in source-image coordinates.
    #[must_use]
    pub fn bbox(&self, n: NodeId) -> Rect {
        let a = self.moments_of(n.index());
        Rect::new(
            u32::from(a.x0) + self.origin.0,
            u32::from(a.y0) + self.origin.1,
            u32::from(a.x1 - a.x0) + 1,
            u32::from(a.y1 - a.y0) + 1,
        )
    }

    /// Computes the variation ψ(R) = (|R₊Δ| − |R|)/|R| of thesis eq. 6.1 for
    /// every node, where R₊Δ is the component at Δ grey levels further from
    /// R's extremum (`t − Δ` for bright regions, `t + Δ` for dark ones) that
    /// contains R: its largest ancestor with level within Δ. Beyond the
    /// image's grey range that component is the whole image (the root).
    /// O(nodes · min(Δ, depth)), each node's search starting from a child's.
    pub fn compute_variation(&mut self, delta: u32) {
        self.compute_variation_from(delta, 0);
    }

    /// [`ComponentTree::compute_variation`] for the nodes of at least
    /// `min_area` pixels only (the others get NaN; MSER's selection finds
    /// the few small nodes' ψ it needs with [`ComponentTree::grown_area`]).
    /// With `min_area` 0, every node.
    pub(crate) fn compute_variation_from(&mut self, delta: u32, min_area: u32) {
        let nodes = self.nodes.as_slice();
        self.psi.clear();
        // one pass, every entry written once (no fill first)
        self.psi.extend(nodes.iter().enumerate().map(|(ni, node)| {
            if node.area < min_area {
                f32::NAN
            } else {
                (grown_area(nodes, ni, delta) - node.area) as f32 / node.area as f32
            }
        }));
        self.psi_delta = delta;
    }

    /// `|R₊Δ|`, the area of node `n`'s largest ancestor (or itself) whose
    /// level is within `delta` of its own.
    #[inline]
    pub(crate) fn grown_area(&self, n: usize, delta: u32) -> u32 {
        grown_area(&self.nodes, n, delta)
    }

    /// The variation of a node, when [`ComponentTree::compute_variation`] ran after the last build.
    #[must_use]
    pub fn variation(&self, n: NodeId) -> Option<f64> {
        (self.psi_delta > 0 && !self.psi.is_empty()).then(|| f64::from(self.psi[n.index()]))
    }

    /// The Δ of the last [`ComponentTree::compute_variation`] (0 if none).
    #[must_use]
    pub fn variation_delta(&self) -> u32 {
        self.psi_delta
    }

    pub(crate) fn psi_slice(&self) -> &[f32] {
        &self.psi
    }

    pub(crate) fn order_raw(&self) -> &[u32] {
        &self.order
    }

    pub(crate) fn area_raw(&self, n: usize) -> u32 {
        self.nodes[n].area
    }

    /// Area, level (key space) and parent (`u32::MAX` for the root) of node `n`.
    #[inline]
    pub(crate) fn node_raw(&self, n: usize) -> (u32, u32, u32) {
        let d = &self.nodes[n];
        (d.area, d.level, d.parent)
    }

    /// Width and height of a node's bounding box, its mean grey and centroid,
    /// without the ellipse (the cheap subset the tracker needs).
    pub(crate) fn quick(&self, n: usize) -> (u32, u32, f64, [f64; 2]) {
        let a = self.moments_of(n);
        Self::quick_from(&self.nodes[n], &a, self.polarity, self.pix_max, self.origin)
    }

    fn quick_from(
        node: &Node,
        a: &Moments,
        polarity: Polarity,
        pix_max: u32,
        origin: (u32, u32),
    ) -> (u32, u32, f64, [f64; 2]) {
        let area = f64::from(node.area);
        let mk = a.sk as f64 / area;
        let mean = match polarity {
            Polarity::Bright => f64::from(pix_max) - mk,
            Polarity::Dark => mk,
        };
        let c = [a.sx as f64 / area + f64::from(origin.0), a.sy as f64 / area + f64::from(origin.1)];
        (u32::from(a.x1 - a.x0) + 1, u32::from(a.y1 - a.y0) + 1, mean, c)
    }

    /// The features of a node.
    ///
    /// O(1) on the trees of [`ComponentTree::build`], `build_roi` and
    /// `build_from_slice`, whose moments were accumulated during the build.
    /// The trees of [`crate::Mser::tree`] are built with areas only (MSER's
    /// tests need nothing else); there the node's moments are summed over
    /// its pixels on demand, O(area), with exactly the same result.
    ///
    /// # Panics
    /// If `n` is not a node of the current tree.
    #[must_use]
    pub fn features(&self, n: NodeId) -> RegionFeatures {
        let m = self.moments_of(n.index());
        self.features_from(n, &m)
    }

    /// The features of a node, with the query scratch buffers of the tree
    /// when its moments were not accumulated (no allocation).
    pub(crate) fn features_scratch(&mut self, n: NodeId) -> RegionFeatures {
        if self.moments {
            return self.features(n);
        }
        let pw = self.pw;
        let magic = u64::MAX / pw as u64 + 1;
        let mut m = Moments::fresh(u32::MAX);
        let now = self.next_stamp();
        let node = self.nodes[n.index()];
        let Self { keys, stamp, queue, .. } = self;
        let keys = &*keys;
        flood_pixels(
            keys,
            pw,
            node.level,
            node.seed as usize,
            queue,
            |q| {
                let new = stamp[q] != now;
                stamp[q] = now;
                new
            },
            |p| {
                let k = keys.level(p);
                m.kext = m.kext.min(k);
                let yp = ((u128::from(magic) * p as u128) >> 64) as usize;
                m.add(k, (p - yp * pw - 1) as u64, (yp - 1) as u64);
            },
        );
        self.features_from(n, &m)
    }

    /// The moments of a node: stored, or summed over its pixels.
    fn moments_of(&self, n: usize) -> Moments {
        if self.moments {
            return self.mom[n];
        }
        let pw = self.pw;
        let mut m = Moments::fresh(u32::MAX);
        let mut seen = vec![0u64; self.keys.len().div_ceil(64)];
        let mut queue = Vec::new();
        let node = &self.nodes[n];
        flood_pixels(
            &self.keys,
            pw,
            node.level,
            node.seed as usize,
            &mut queue,
            |q| {
                let (w, b) = (q >> 6, 1u64 << (q & 63));
                let new = seen[w] & b == 0;
                seen[w] |= b;
                new
            },
            |p| {
                let k = self.keys.level(p);
                m.kext = m.kext.min(k);
                m.add(k, (p % pw - 1) as u64, (p / pw - 1) as u64);
            },
        );
        m
    }

    fn features_from(&self, n: NodeId, a: &Moments) -> RegionFeatures {
        let node = &self.nodes[n.index()];
        let area = f64::from(node.area);
        let nn = i128::from(node.area);
        let (sx, sy) = (i128::from(a.sx), i128::from(a.sy));
        let n2 = area * area;
        let cxx = (nn * i128::from(a.sxx) - sx * sx) as f64 / n2;
        let cxy = (nn * i128::from(a.sxy) - sx * sy) as f64 / n2;
        let cyy = (nn * i128::from(a.syy) - sy * sy) as f64 / n2;
        let covariance = [cxx, cxy, cyy];
        let (w, h, mean, centroid) = Self::quick_from(node, a, self.polarity, self.pix_max, self.origin);
        let lev = node.level ^ self.key_mask;
        let ext = a.kext ^ self.key_mask;
        let (min, max) = match self.polarity {
            Polarity::Bright => (lev, ext),
            Polarity::Dark => (ext, lev),
        };
        RegionFeatures {
            area: node.area,
            bbox: Rect::new(u32::from(a.x0) + self.origin.0, u32::from(a.y0) + self.origin.1, w, h),
            centroid,
            mean,
            min,
            max,
            level: lev,
            variation: self.variation(n),
            covariance,
            ellipse: Ellipse::from_covariance(covariance),
        }
    }

    /// Checks a node id.
    ///
    /// # Errors
    /// [`MserError::NoSuchNode`] when `n` is not a node of the current tree.
    pub fn check_node(&self, n: NodeId) -> Result<(), MserError> {
        if n.index() < self.nodes.len() {
            Ok(())
        } else {
            Err(MserError::NoSuchNode { id: n.0, len: self.nodes.len() })
        }
    }

    /// The pixels `[x, y]` (source-image coordinates) of a node, appended to
    /// `out` in flood order. O(area): a flood from the node's seed pixel
    /// through the pixels at or beyond its level.
    ///
    /// # Errors
    /// [`MserError::NoSuchNode`].
    pub fn pixels_into(&mut self, n: NodeId, out: &mut Vec<[u32; 2]>) -> Result<(), MserError> {
        self.check_node(n)?;
        let pw = self.pw;
        let (ox, oy) = self.origin;
        self.flood_region(n, |p| {
            out.push([(p % pw) as u32 - 1 + ox, (p / pw) as u32 - 1 + oy]);
        });
        Ok(())
    }

    /// The pixels of a node as a new vector (see [`ComponentTree::pixels_into`]).
    ///
    /// # Errors
    /// [`MserError::NoSuchNode`].
    pub fn pixels(&mut self, n: NodeId) -> Result<Vec<[u32; 2]>, MserError> {
        self.check_node(n)?;
        let mut v = Vec::with_capacity(self.area(n).min(1 << 20) as usize);
        self.pixels_into(n, &mut v)?;
        Ok(v)
    }

    /// Sets the pixels of a node to `value` in `mask`, an image of the
    /// tree's (ROI) size; other pixels are left as they are.
    ///
    /// # Errors
    /// [`MserError::NoSuchNode`], or [`MserError::SizeMismatch`] when
    /// `mask` is not of the tree's size.
    pub fn mask_into(&mut self, n: NodeId, mask: &mut image::GrayImage, value: u8) -> Result<(), MserError> {
        self.check_node(n)?;
        if mask.dimensions() != (self.width, self.height) {
            return Err(MserError::SizeMismatch {
                src_w: self.width,
                src_h: self.height,
                dst_w: mask.width(),
                dst_h: mask.height(),
            });
        }
        let pw = self.pw;
        let w = self.width as usize;
        let buf: &mut [u8] = mask;
        self.flood_region(n, |p| {
            buf[(p / pw - 1) * w + (p % pw - 1)] = value;
        });
        Ok(())
    }

    /// A fresh stamp for a query flood (`stamp` sized to the padded image).
    fn next_stamp(&mut self) -> u8 {
        let len = self.keys.len();
        if self.stamp.len() != len {
            self.stamp.clear();
            self.stamp.resize(len, 0);
            self.stamp_now = 0;
        }
        self.stamp_now = self.stamp_now.wrapping_add(1);
        if self.stamp_now == 0 {
            self.stamp.fill(0);
            self.stamp_now = 1;
        }
        self.stamp_now
    }

    fn flood_region(&mut self, n: NodeId, visit: impl FnMut(usize)) {
        let now = self.next_stamp();
        let node = self.nodes[n.index()];
        let stamp = &mut self.stamp;
        flood_pixels(
            &self.keys,
            self.pw,
            node.level,
            node.seed as usize,
            &mut self.queue,
            |q| {
                let new = stamp[q] != now;
                stamp[q] = now;
                new
            },
            visit,
        );
    }

    /// Attribute filter with the "direct" decision rule: every node for
    /// which `keep(tree, node)` is false is removed, and its own pixels take
    /// the grey level of its nearest kept ancestor. The root is always kept.
    /// `dst` is a `width × height` row-major buffer (the tree's size).
    ///
    /// For an increasing criterion (such as area ≥ λ) this is the
    /// attribute opening (Bright) or closing (Dark).
    ///
    /// # Errors
    /// [`MserError::BufferSize`] when `dst` does not have the tree's size.
    pub fn filter_into<P: Pixel>(
        &mut self,
        mut keep: impl FnMut(&Self, NodeId) -> bool,
        dst: &mut [P],
    ) -> Result<(), MserError> {
        let mut flags = std::mem::take(&mut self.keep);
        flags.clear();
        flags.resize(self.nodes.len(), false);
        for &n in &self.order {
            flags[n as usize] = keep(self, NodeId(n));
        }
        self.keep = flags;
        self.reconstruct(|t, n| t.keep[n], dst)
    }

    /// Area filter: keeps the nodes of area ≥ `min_area` (area opening for
    /// Bright, area closing for Dark).
    pub(crate) fn area_filter_into<P: Pixel>(&mut self, min_area: u32, dst: &mut [P]) -> Result<(), MserError> {
        self.arch().run(
            #[inline(always)]
            || self.reconstruct(|t, n| t.nodes[n].area >= min_area, dst),
        )
    }

    /// The code the builds run (see [`Arch`]).
    #[inline]
    fn arch(&self) -> Arch {
        #[cfg(test)]
        let baseline = self.force_baseline;
        #[cfg(not(test))]
        let baseline = false;
        Arch::detect(baseline)
    }

    /// Area closing then opening in one go: the area filter of this tree
    /// (with `first_area`) is written straight into the padded keys of the
    /// tree of the opposite polarity, which is then built and filtered with
    /// `second_area` into `dst` — no intermediate image.
    pub(crate) fn area_filter_twice_into<P: Pixel>(
        &mut self,
        first_area: u32,
        second_area: u32,
        dst: &mut [P],
    ) -> Result<(), MserError> {
        let (w, h) = (self.width as usize, self.height as usize);
        if dst.len() != w * h {
            return Err(MserError::BufferSize { len: dst.len(), width: self.width, height: self.height });
        }
        // the passes and the second flood as x86-64-v3 code where the CPU has it
        self.arch().run(
            #[inline(always)]
            || {
                let mut out = std::mem::take(&mut self.out_level);
                self.filtered_levels(&mut out, |t, n| t.nodes[n].area >= first_area);
                let polarity = match self.polarity {
                    Polarity::Bright => Polarity::Dark,
                    Polarity::Dark => Polarity::Bright,
                };
                // key' = grey ^ mask' = key ^ mask ^ mask'
                let flip = self.key_mask ^ (self.pix_max - self.key_mask);
                self.polarity = polarity;
                self.key_mask ^= flip;
                self.start.clear();
                self.start.resize(self.pix_max as usize + 2, 0);
                let pw = self.pw;
                self.skip = NONE;
                let first = match self.keys.kind {
                    KeyKind::Wide => KeyKind::Wide,
                    _ if self.narrow_only() => KeyKind::Narrow,
                    _ => KeyKind::Byte,
                };
                self.set_layout(pw, h + 2, first);
                let Self { keys, node_of, start, .. } = self;
                match first {
                    KeyKind::Byte => rekey(&mut keys.byte, node_of, &out, flip, pw, w, h, &mut start[1..]),
                    KeyKind::Narrow => rekey(&mut keys.narrow, node_of, &out, flip, pw, w, h, &mut start[1..]),
                    KeyKind::Wide => rekey(&mut keys.wide, node_of, &out, flip, pw, w, h, &mut start[1..]),
                }
                if first == KeyKind::Byte && self.start[256] != 0 {
                    // the filtered image has key 255: a skipped level, or `u16` keys
                    if self.byte_keys(true) == KeyKind::Byte {
                        let skip = self.skip;
                        for y in 1..=h {
                            for k in &mut self.keys.byte[y * pw + 1..][..w] {
                                *k = skipped(u32::from(*k), skip) as u8;
                            }
                        }
                    } else {
                        self.start.fill(0);
                        self.set_layout(pw, h + 2, KeyKind::Narrow);
                        let Self { keys, node_of, start, .. } = self;
                        rekey(&mut keys.narrow, node_of, &out, flip, pw, w, h, &mut start[1..]);
                    }
                }
                self.out_level = out;
                self.layout_heap();
                match self.keys.kind {
                    KeyKind::Byte => self.flood::<u8, false, true>(),
                    KeyKind::Narrow => self.flood::<u16, false, true>(),
                    KeyKind::Wide => self.flood::<u32, false, true>(),
                }
                self.unskip_levels();
                self.moments = false;
                self.labels = true;
            },
        );
        self.area_filter_into(second_area, dst)
    }

    /// The output level (key space) of every node after removing the nodes
    /// that are not `kept`.
    #[inline(always)]
    fn filtered_levels(&self, out: &mut Vec<u32>, kept: impl Fn(&Self, usize) -> bool) {
        out.clear();
        out.resize(self.nodes.len(), 0);
        for &n in self.order.iter().rev() {
            let ni = n as usize;
            let p = self.nodes[ni].parent;
            out[ni] = if p == NONE || kept(self, ni) { self.nodes[ni].level } else { out[p as usize] };
        }
    }

    /// Writes the filtered image: nodes with `kept(n)` keep their level,
    /// others take the output level of their parent.
    #[inline(always)]
    fn reconstruct<P: Pixel>(&mut self, kept: impl Fn(&Self, usize) -> bool, dst: &mut [P]) -> Result<(), MserError> {
        let w = self.width as usize;
        let h = self.height as usize;
        if dst.len() != w * h {
            return Err(MserError::BufferSize { len: dst.len(), width: self.width, height: self.height });
        }
        let mut out = std::mem::take(&mut self.out_level);
        self.filtered_levels(&mut out, kept);
        let mask = self.key_mask;
        let pw = self.pw;
        for y in 0..h {
            let row = &self.node_of[(y + 1) * pw + 1..][..w];
            for (d, &n) in dst[y * w..(y + 1) * w].iter_mut().zip(row) {
                *d = P::from_grey(out[n as usize] ^ mask);
            }
        }
        self.out_level = out;
        Ok(())
    }
}

/// Rewrites the inner keys as `out[node] ^ flip` (a filtered image in the
/// key space of the other polarity) and counts their histogram.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn rekey<K: Key>(
    keys: &mut [K],
    node_of: &[u32],
    out: &[u32],
    flip: u32,
    pw: usize,
    w: usize,
    h: usize,
    hist: &mut [u32],
) {
    for y in 1..=h {
        let row = y * pw + 1;
        for (k, &n) in keys[row..row + w].iter_mut().zip(&node_of[row..row + w]) {
            let v = out[n as usize] ^ flip;
            *k = K::set(v);
            hist[v as usize] += 1;
        }
    }
}

/// Counts the histogram of the keys `grey ^ mask` of `roi` into `hist`.
#[inline(always)]
fn count_keys<P: Pixel>(data: &[P], stride: usize, roi: Rect, mask: u32, hist: &mut [u32]) {
    let w = roi.width as usize;
    // `hist` has one bin per level and the keys are at most `P::MAX`: the
    // masked index needs no bounds check
    let hist = &mut hist[..=P::MAX as usize];
    for y in 0..roi.height as usize {
        let src = &data[(roi.y as usize + y) * stride + roi.x as usize..][..w];
        for s in src {
            hist[((s.grey() ^ mask) & P::MAX) as usize] += 1;
        }
    }
}

/// Copies the keys `grey ^ mask` of `roi` into the inner pixels of the
/// padded buffer `dst` (a loop that vectorises), one lower above the
/// skipped level `skip` ([`NONE`]: none).
#[inline(always)]
fn copy_keys<P: Pixel, K: Key>(data: &[P], stride: usize, roi: Rect, pw: usize, mask: u32, skip: u32, dst: &mut [K]) {
    let w = roi.width as usize;
    for y in 0..roi.height as usize {
        let src = &data[(roi.y as usize + y) * stride + roi.x as usize..][..w];
        let row = (y + 1) * pw + 1;
        let dst = &mut dst[row..row + w];
        if skip == NONE {
            for (d, s) in dst.iter_mut().zip(src) {
                *d = K::set(s.grey() ^ mask);
            }
        } else {
            for (d, s) in dst.iter_mut().zip(src) {
                *d = K::set(skipped(s.grey() ^ mask, skip));
            }
        }
    }
}

/// Key `k` with level `skip` taken out: one lower above it (`skip` is
/// unused, so no key equals it).
#[inline(always)]
fn skipped(k: u32, skip: u32) -> u32 {
    k - u32::from(k > skip)
}

/// The inverse of [`skipped`]: a level of the flood back to its key.
#[inline(always)]
fn unskipped(l: u32, skip: u32) -> u32 {
    l + u32::from(l >= skip)
}

/// Refills `v` with `len` copies of `x`.
fn fresh<T: Copy>(v: &mut Vec<T>, len: usize, x: T) {
    v.clear();
    v.resize(len, x);
}

/// Visits the pixels of the component of `{key ≤ level}` that holds `seed`
/// (padded indices); `first(q)` marks `q` and says whether it was unmarked.
/// The border's key is above every level, so the flood stays inside.
fn flood_pixels(
    keys: &Keys,
    pw: usize,
    level: u32,
    seed: usize,
    queue: &mut Vec<u32>,
    mut first: impl FnMut(usize) -> bool,
    mut visit: impl FnMut(usize),
) {
    let offs: [usize; 4] = [1, pw, usize::MAX, pw.wrapping_neg()];
    queue.clear();
    first(seed);
    queue.push(seed as u32);
    while let Some(p) = queue.pop() {
        let p = p as usize;
        visit(p);
        for o in offs {
            let q = p.wrapping_add(o);
            if keys.level(q) <= level && first(q) {
                queue.push(q as u32);
            }
        }
    }
}

/// `|R₊Δ|` of node `n`: levels rise strictly along the path to the root, so
/// R₊Δ is at most Δ steps up. For small Δ the steps are taken without a
/// data-dependent branch (the walk stays put once the next level is beyond
/// `level + delta`, and at the root).
#[inline]
fn grown_area(nodes: &[Node], n: usize, delta: u32) -> u32 {
    let target = nodes[n].level + delta;
    let step = |a: usize| {
        let p = nodes[a].parent;
        let p = if p == NONE { a } else { p as usize };
        if nodes[p].level <= target { p } else { a }
    };
    let mut a = n;
    if delta <= 16 {
        for _ in 0..delta {
            a = step(a);
        }
    } else {
        loop {
            let b = step(a);
            if b == a {
                break;
            }
            a = b;
        }
    }
    nodes[a].area
}

/// The first level ≥ `l` with a non-empty heap stack, for a few levels (no summary).
#[inline]
fn find_small(bits: &[u64], l: usize) -> Option<usize> {
    let mut w = l >> 6;
    let mut m = bits[w] & (u64::MAX << (l & 63));
    loop {
        if m != 0 {
            return Some((w << 6) | m.trailing_zeros() as usize);
        }
        w += 1;
        if w >= bits.len() {
            return None;
        }
        m = bits[w];
    }
}

/// The first level ≥ `l` with a non-empty heap stack.
#[inline]
fn find_from(bits: &[u64], summary: &[u64], l: usize) -> Option<usize> {
    let w = l >> 6;
    let m = bits[w] & (u64::MAX << (l & 63));
    if m != 0 {
        return Some((w << 6) | m.trailing_zeros() as usize);
    }
    let w1 = w + 1;
    let mut sw = w1 >> 6;
    if sw >= summary.len() {
        return None;
    }
    let mut sm = summary[sw] & (u64::MAX << (w1 & 63));
    loop {
        if sm != 0 {
            let ww = (sw << 6) | sm.trailing_zeros() as usize;
            return Some((ww << 6) | bits[ww].trailing_zeros() as usize);
        }
        sw += 1;
        if sw >= summary.len() {
            return None;
        }
        sm = summary[sw];
    }
}

/// Checks an image size for the tree.
pub(crate) fn check_size(width: u32, height: u32) -> Result<(), MserError> {
    if width == 0 || height == 0 {
        return Err(MserError::EmptyImage { width, height });
    }
    if width > MAX_SIDE || height > MAX_SIDE || u64::from(width) * u64::from(height) > MAX_PIXELS {
        return Err(MserError::TooLarge { width, height });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;
    use proptest::prelude::*;

    /// Everything a build leaves behind: nodes, order, features, pixel sets.
    type Snapshot = (Vec<(u32, u32, u32, u32)>, Vec<u32>, Vec<RegionFeatures>, Vec<Vec<[u32; 2]>>);

    fn snapshot(t: &mut ComponentTree) -> Snapshot {
        let nodes = t.nodes.iter().map(|n| (n.area, n.level, n.parent, n.seed)).collect();
        let ids: Vec<NodeId> = t.bottom_up().collect();
        let feats = ids.iter().map(|&n| t.features(n)).collect();
        let px = ids.iter().map(|&n| t.pixels(n).unwrap()).collect();
        (nodes, t.order.clone(), feats, px)
    }

    fn grey_image(w: u32, h: u32, v: &[u32]) -> image::GrayImage {
        image::GrayImage::from_raw(w, h, v.iter().map(|&x| x as u8).collect()).unwrap()
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

        /// The `u8` keys (8-bit images without key 255, or with a skipped
        /// level) give the tree, the features, the pixel sets and the area
        /// filters of the `u16` keys, with the x86-64-v3 code and without.
        #[test]
        fn byte_keys_equal_narrow_keys(
            (w, h, v) in (1u32..12, 1u32..12).prop_flat_map(|(w, h)| {
                (Just(w), Just(h), proptest::collection::vec(0u32..256, (w * h) as usize))
            }),
            lambda in 1u32..20,
        ) {
            let img = grey_image(w, h, &v);
            // the x86-64-v3 code and the baseline code (see `Arch`) crossed with
            // the two key types: u8 keys on one, u16 keys on the other
            for (pol, baseline) in [(Polarity::Bright, false), (Polarity::Dark, false), (Polarity::Bright, true), (Polarity::Dark, true)] {
                let mut a = ComponentTree { force_baseline: baseline, ..ComponentTree::default() };
                let mut b = ComponentTree { force_narrow: true, force_baseline: !baseline, ..ComponentTree::default() };
                a.build(&img, pol).unwrap();
                b.build(&img, pol).unwrap();
                let unused = !img.as_raw().contains(&if pol == Polarity::Bright { 0 } else { 255 });
                prop_assert_eq!(a.keys.kind == KeyKind::Byte, unused);
                prop_assert_eq!(b.keys.kind, KeyKind::Narrow);
                prop_assert_eq!(snapshot(&mut a), snapshot(&mut b));
                for mode in [Build::Areas, Build::Labels] {
                    let roi = Rect::new(0, 0, w, h);
                    a.build_slice(img.as_raw(), w, h, roi, pol, mode).unwrap();
                    b.build_slice(img.as_raw(), w, h, roi, pol, mode).unwrap();
                    // an image with key 255 has a free level to skip (at most
                    // 121 of the 256 levels are used)
                    prop_assert_eq!(a.skip == NONE, unused);
                    prop_assert_eq!(b.skip, NONE);
                    if mode == Build::Areas {
                        // the keys restored (as u16 when key 255 is used)
                        let pw = w as usize + 2;
                        for p in (1..=h as usize).flat_map(|y| (1..=w as usize).map(move |x| y * pw + x)) {
                            prop_assert_eq!(a.keys.level(p), b.keys.level(p));
                        }
                        let ids: Vec<NodeId> = a.bottom_up().collect();
                        for &n in &ids {
                            prop_assert_eq!(a.features_scratch(n), b.features_scratch(n));
                        }
                    }
                    prop_assert_eq!(&a.nodes.iter().map(|n| (n.area, n.level, n.parent)).collect::<Vec<_>>(),
                        &b.nodes.iter().map(|n| (n.area, n.level, n.parent)).collect::<Vec<_>>());
                    prop_assert_eq!(&a.order, &b.order);
                }
                // closing then opening: the filtered image may bring key 255
                // back (the fallback to u16 keys in the second flood)
                let (mut da, mut db) = (vec![0u8; (w * h) as usize], vec![0u8; (w * h) as usize]);
                let roi = Rect::new(0, 0, w, h);
                a.build_slice(img.as_raw(), w, h, roi, pol, Build::Labels).unwrap();
                b.build_slice(img.as_raw(), w, h, roi, pol, Build::Labels).unwrap();
                a.area_filter_twice_into(lambda, lambda, &mut da).unwrap();
                b.area_filter_twice_into(lambda, lambda, &mut db).unwrap();
                prop_assert_eq!(da, db);
            }
        }
    }

    /// An image with all 256 levels gets `u16` keys (no level to skip), the
    /// same tree as with a skipped level where one is free.
    #[test]
    fn all_levels_use_narrow_keys() {
        let v: Vec<u32> = (0..256u32).map(|i| (i * 37) % 256).collect();
        let img = grey_image(16, 16, &v);
        let roi = Rect::new(0, 0, 16, 16);
        let mut t = ComponentTree::new();
        t.build_slice(img.as_raw(), 16, 16, roi, Polarity::Bright, Build::Areas).unwrap();
        assert_eq!((t.keys.kind, t.skip), (KeyKind::Narrow, NONE));
        let mut v2 = v.clone();
        // grey 100 (key 155) freed; grey 0 (key 255) stays
        let i = v.iter().position(|&g| g == 100).unwrap();
        v2[i] = 101;
        let img2 = grey_image(16, 16, &v2);
        t.build_slice(img2.as_raw(), 16, 16, roi, Polarity::Bright, Build::Areas).unwrap();
        assert_ne!(t.skip, NONE);
        let mut n = ComponentTree { force_narrow: true, ..ComponentTree::default() };
        n.build_slice(img2.as_raw(), 16, 16, roi, Polarity::Bright, Build::Areas).unwrap();
        let key = |t: &ComponentTree| t.nodes.iter().map(|n| (n.area, n.level, n.parent)).collect::<Vec<_>>();
        assert_eq!(key(&t), key(&n));
    }

    /// The closing-then-opening's second flood: `u8` keys with a skipped
    /// level when the closed image has key 255 and a free level, `u16` keys
    /// when it uses all 256 levels.
    #[test]
    fn second_flood_skips_a_level_or_falls_back_to_narrow_keys() {
        // Dark first (key = grey): no grey 255, so u8 keys; the closing
        // keeps the 0 pixels of a large dark region, and the opening's
        // keys (255 − grey) then hold 255
        let mut v = vec![40u32; 64];
        for x in v.iter_mut().take(32) {
            *x = 0;
        }
        let img = grey_image(8, 8, &v);
        let mut t = ComponentTree::new();
        t.build_slice(img.as_raw(), 8, 8, Rect::new(0, 0, 8, 8), Polarity::Dark, Build::Labels).unwrap();
        assert_eq!((t.keys.kind, t.skip), (KeyKind::Byte, NONE));
        let mut out = vec![0u8; 64];
        t.area_filter_twice_into(4, 4, &mut out).unwrap();
        assert_eq!(t.keys.kind, KeyKind::Byte);
        assert_ne!(t.skip, NONE);
        assert_eq!(out, img.as_raw().clone());
        // all 256 levels, λ = 1 (the identity): no level to skip
        let v: Vec<u32> = (0..256u32).map(|i| (i * 37) % 256).collect();
        let img = grey_image(16, 16, &v);
        let mut out = vec![0u8; 256];
        t.build_slice(img.as_raw(), 16, 16, Rect::new(0, 0, 16, 16), Polarity::Dark, Build::Labels).unwrap();
        assert_eq!(t.keys.kind, KeyKind::Narrow);
        t.area_filter_twice_into(1, 1, &mut out).unwrap();
        assert_eq!((t.keys.kind, t.skip), (KeyKind::Narrow, NONE));
        assert_eq!(out, img.as_raw().clone());
    }
}
