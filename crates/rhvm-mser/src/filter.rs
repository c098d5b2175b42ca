//! Area opening and closing (thesis §6.1.1) on the component tree.

use crate::error::MserError;
use crate::tree::{Build, ComponentTree, Pixel, Polarity, Rect};
use image::{ImageBuffer, Luma};

/// Area opening and closing, with a reusable tree workspace.
///
/// - **Area opening** γ_λ removes every bright connected component (of any
///   upper level set `{f ≥ t}`) with fewer than λ pixels: each pixel takes
///   the highest `t` at which its component has at least λ pixels. It is the
///   max-tree with the nodes of area < λ removed.
/// - **Area closing** φ_λ is the dual: dark components of fewer than λ
///   pixels are filled (min-tree).
///
/// Both build the tree by the linear-time flooding of [`ComponentTree`]
/// with area only, and reconstruct in one pass: O(N + L). The thesis
/// (§6.1.1) smooths the thermal frame by an area closing and then an area
/// opening ([`AreaFilter::close_open_into`], which writes the closed image
/// straight into the opening tree's keys). 4-connectivity. When no
/// component reaches λ (an image of fewer than λ pixels), the result is
/// flat at the image's minimum (opening) or maximum (closing).
///
/// ```
/// use rhvm_mser::AreaFilter;
/// use rhvm_core::GrayImage;
/// let mut img = GrayImage::new(8, 8);
/// img.put_pixel(2, 2, image::Luma([250])); // one-pixel noise
/// for x in 4..8 { for y in 4..8 { img.put_pixel(x, y, image::Luma([120])); } } // 16-pixel blob
/// let out = AreaFilter::new().open(&img, 4)?;
/// assert_eq!(out.get_pixel(2, 2).0[0], 0);
/// assert_eq!(out.get_pixel(5, 5).0[0], 120);
/// # Ok::<(), rhvm_mser::MserError>(())
/// ```
#[derive(Debug, Clone, Default)]
pub struct AreaFilter {
    tree: ComponentTree,
}

impl AreaFilter {
    /// A new workspace.
    #[must_use]
    pub fn new() -> Self {
        Self::default()
    }

    /// Area opening of `src` with area threshold `min_area` into `dst`.
    ///
    /// # Errors
    /// [`MserError::EmptyImage`], [`MserError::TooLarge`],
    /// [`MserError::SizeMismatch`] when `dst` is not of `src`'s size.
    pub fn open_into<P: Pixel>(
        &mut self,
        src: &ImageBuffer<Luma<P>, Vec<P>>,
        min_area: u32,
        dst: &mut ImageBuffer<Luma<P>, Vec<P>>,
    ) -> Result<(), MserError> {
        self.run(src, min_area, Polarity::Bright, dst)
    }

    /// Area closing of `src` with area threshold `min_area` into `dst`.
    ///
    /// # Errors
    /// As [`AreaFilter::open_into`].
    pub fn close_into<P: Pixel>(
        &mut self,
        src: &ImageBuffer<Luma<P>, Vec<P>>,
        min_area: u32,
        dst: &mut ImageBuffer<Luma<P>, Vec<P>>,
    ) -> Result<(), MserError> {
        self.run(src, min_area, Polarity::Dark, dst)
    }

    /// Area closing with `close_area`, then area opening with `open_area`
    /// (the thesis's pre-processing, §6.1.1), into `dst`.
    ///
    /// # Errors
    /// As [`AreaFilter::open_into`].
    pub fn close_open_into<P: Pixel>(
        &mut self,
        src: &ImageBuffer<Luma<P>, Vec<P>>,
        close_area: u32,
        open_area: u32,
        dst: &mut ImageBuffer<Luma<P>, Vec<P>>,
    ) -> Result<(), MserError> {
        check_dst(src, dst)?;
        let (w, h) = src.dimensions();
        let roi = Rect::new(0, 0, w, h);
        self.tree.build_slice(src.as_raw(), w, h, roi, Polarity::Dark, Build::Labels)?;
        // the closed image goes straight into the keys of the opening's tree
        self.tree.area_filter_twice_into(close_area, open_area, dst)
    }

    /// Area opening, returning a new image.
    ///
    /// # Errors
    /// As [`AreaFilter::open_into`].
    pub fn open<P: Pixel>(
        &mut self,
        src: &ImageBuffer<Luma<P>, Vec<P>>,
        min_area: u32,
    ) -> Result<ImageBuffer<Luma<P>, Vec<P>>, MserError> {
        let mut dst = ImageBuffer::new(src.width(), src.height());
        self.open_into(src, min_area, &mut dst)?;
        Ok(dst)
    }

    /// Area closing, returning a new image.
    ///
    /// # Errors
    /// As [`AreaFilter::open_into`].
    pub fn close<P: Pixel>(
        &mut self,
        src: &ImageBuffer<Luma<P>, Vec<P>>,
        min_area: u32,
    ) -> Result<ImageBuffer<Luma<P>, Vec<P>>, MserError> {
        let mut dst = ImageBuffer::new(src.width(), src.height());
        self.close_into(src, min_area, &mut dst)?;
        Ok(dst)
    }

    fn run<P: Pixel>(
        &mut self,
        src: &ImageBuffer<Luma<P>, Vec<P>>,
        min_area: u32,
        pol: Polarity,
        dst: &mut ImageBuffer<Luma<P>, Vec<P>>,
    ) -> Result<(), MserError> {
        check_dst(src, dst)?;
        let (w, h) = src.dimensions();
        self.tree.build_slice(src.as_raw(), w, h, Rect::new(0, 0, w, h), pol, Build::Labels)?;
        self.tree.area_filter_into(min_area, dst)
    }
}

fn check_dst<P: Pixel>(
    src: &ImageBuffer<Luma<P>, Vec<P>>,
    dst: &ImageBuffer<Luma<P>, Vec<P>>,
) -> Result<(), MserError> {
    if src.dimensions() != dst.dimensions() {
        return Err(MserError::SizeMismatch {
            src_w: src.width(),
            src_h: src.height(),
            dst_w: dst.width(),
            dst_h: dst.height(),
        });
    }
    Ok(())
}
