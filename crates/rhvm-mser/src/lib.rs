//! # rhvm-mser
//!
//! Component trees, area opening and closing, linear-time MSER and MSER
//! tracking through time: the feature extraction of thesis chapter 6
//! (§6.1.1–6.1.2, §6.4.1).
//!
//! - [`ComponentTree`]: the max-tree ([`Polarity::Bright`]) or min-tree
//!   ([`Polarity::Dark`]) of a `u8` or `u16` image or rectangle, built by the
//!   linear-time flooding of Nistér & Stewénius (2008), with each node's
//!   area, bounding box, grey mean/min/max and second moments accumulated
//!   during the build ([`RegionFeatures`], [`Ellipse`]); pixel lists and
//!   masks on demand; an attribute filter with a user criterion.
//! - [`AreaFilter`]: area opening, area closing, and the thesis's
//!   closing-then-opening pre-processing.
//! - [`Mser`]: MSER+ / MSER− with OpenCV's parameters ([`MserParams`]) and
//!   the variation ψ of eq. 6.1.
//! - [`MserTracker`]: MSER tracking (Donoser & Bischof 2006) with the
//!   weighted feature distance of eq. 6.2, a loss threshold, backward and
//!   forward tracking of new regions, and an optional per-frame homography
//!   (eq. 6.13) for a moving camera.
//! - [`reference`](mod@reference): brute-force references used by the tests and benches.
//!
//! ```
//! use rhvm_mser::{AreaFilter, Mser, MserParams};
//! use rhvm_core::GrayImage;
//! let img = GrayImage::from_fn(32, 32, |x, y| {
//!     let d2 = (x as i32 - 16).pow(2) + (y as i32 - 16).pow(2);
//!     image::Luma([if d2 < 36 { 180 } else { 40 + ((x * 7 + y * 3) % 5) as u8 }])
//! });
//! let mut smooth = GrayImage::new(32, 32);
//! AreaFilter::new().close_open_into(&img, 10, 10, &mut smooth)?;
//! let regions = Mser::new(MserParams::default())?.detect(&smooth)?;
//! assert!(regions.iter().any(|r| (r.features.centroid[0] - 16.0).abs() < 0.5));
//! # Ok::<(), rhvm_mser::MserError>(())
//! ```

mod arch;
mod error;
mod filter;
mod mser;
pub mod reference;
mod track;
mod tree;

pub use error::MserError;
pub use filter::AreaFilter;
pub use mser::{Mser, MserParams, MserPolarity, MserRegion};
pub use track::{FeatureWeights, FrameSummary, MserTracker, Track, TrackPoint, TrackerParams, track_sequence};
pub use tree::{ComponentTree, Ellipse, MAX_PIXELS, MAX_SIDE, NodeId, Pixel, Polarity, Rect, RegionFeatures};

/// Convenient result alias for this crate.
pub type Result<T, E = MserError> = std::result::Result<T, E>;
