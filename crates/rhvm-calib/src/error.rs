use rhvm_core::CoreError;
use thiserror::Error;

/// Errors from `rhvm-calib`.
#[derive(Debug, Error, Clone, PartialEq)]
#[non_exhaustive]
pub enum CalibError {
    /// A parameter is out of its valid range.
    #[error("invalid parameter `{name}`: {reason}")]
    InvalidParameter {
        /// The parameter's name.
        name: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// An error from a shared core type (intrinsics, distortion).
    #[error(transparent)]
    Core(#[from] CoreError),
    /// An image that cannot be used (empty, too small, wrong size).
    #[error("{}invalid image {width}×{height}: {reason}", view_prefix(.view))]
    InvalidImage {
        /// The view (index into the input), if known.
        view: Option<usize>,
        /// Width in pixels.
        width: u32,
        /// Height in pixels.
        height: u32,
        /// Why it cannot be used.
        reason: &'static str,
    },
    /// The calibration pattern was not found (or only partly) in a view.
    #[error("{}calibration pattern not found: {reason}", view_prefix(.view))]
    PatternNotFound {
        /// The view (index into the input), if known.
        view: Option<usize>,
        /// Why detection failed.
        reason: GridFailure,
    },
    /// Too few usable views (or points) for the requested solve.
    #[error("too few usable views: {got}, need at least {needed}")]
    TooFewViews {
        /// How many are needed.
        needed: usize,
        /// How many were usable.
        got: usize,
    },
    /// Geometry with no (unique) answer: all views parallel, collinear
    /// points, a singular system.
    #[error("{}degenerate geometry: {reason}", view_prefix(.view))]
    Degenerate {
        /// The view (index into the input), if the problem is one view's.
        view: Option<usize>,
        /// What is degenerate.
        reason: String,
    },
    /// A NaN or infinite value in the input or in an intermediate result.
    #[error("{}non-finite {what}", view_prefix(.view))]
    NonFinite {
        /// What was not finite.
        what: &'static str,
        /// The view, if known.
        view: Option<usize>,
    },
    /// An iterative solve did not converge.
    #[error("{what} did not converge after {iterations} iterations")]
    NoConvergence {
        /// What was being solved.
        what: &'static str,
        /// Iterations made.
        iterations: usize,
    },
    /// Too few samples (IMU readings, horizon observations, curve points)
    /// for an estimate.
    #[error("too few {what}: {got}, need at least {needed}")]
    TooFewSamples {
        /// What is counted.
        what: &'static str,
        /// How many are needed.
        needed: usize,
        /// How many there were.
        got: usize,
    },
    /// A log (IMU CSV, camera poses, horizons) has a bad or inconsistent
    /// line.
    #[error("{log} line {line}: {reason}")]
    Log {
        /// Which log.
        log: &'static str,
        /// 1-based line number.
        line: u64,
        /// What is wrong with it.
        reason: String,
    },
    /// Timestamps that cannot be repaired (a stream, and why).
    #[error("{stream} timestamps: {reason}")]
    Timestamps {
        /// Which stream.
        stream: String,
        /// Why.
        reason: String,
    },
}

/// Why a circle grid was not detected in a view.
#[derive(Debug, Clone, PartialEq, Eq)]
#[non_exhaustive]
pub enum GridFailure {
    /// Fewer blobs of the right polarity and size than the pattern has.
    TooFewBlobs {
        /// Blobs found.
        found: usize,
        /// Circles in the pattern.
        expected: usize,
    },
    /// Enough blobs, but no subset forms the pattern (partly outside the
    /// image, occluded, or the wrong pattern size).
    NoGrid {
        /// Blobs found.
        blobs: usize,
        /// Circles in the pattern.
        expected: usize,
    },
    /// A grid was ordered but its points do not fit one homography
    /// (a wrong match among spurious blobs).
    Inconsistent {
        /// The RMS homography residual, pixels.
        rms_px: u32,
    },
}

impl std::fmt::Display for GridFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::TooFewBlobs { found, expected } => {
                write!(f, "found {found} circle-like blobs, the pattern has {expected} (missing or partial pattern)")
            }
            Self::NoGrid { blobs, expected } => write!(
                f,
                "{blobs} blobs found but no {expected}-circle grid among them (partial, occluded or another pattern size)"
            ),
            Self::Inconsistent { rms_px } => {
                write!(f, "the ordered grid does not fit a plane homography (rms ≈ {rms_px} px)")
            }
        }
    }
}

fn view_prefix(view: &Option<usize>) -> String {
    view.map_or_else(String::new, |v| format!("view {v}: "))
}

impl CalibError {
    /// The same error attributed to view `view` (for errors that carry a
    /// view; others are returned unchanged).
    #[must_use]
    pub fn with_view(self, view: usize) -> Self {
        match self {
            Self::InvalidImage { width, height, reason, .. } => {
                Self::InvalidImage { view: Some(view), width, height, reason }
            }
            Self::PatternNotFound { reason, .. } => Self::PatternNotFound { view: Some(view), reason },
            Self::Degenerate { reason, .. } => Self::Degenerate { view: Some(view), reason },
            Self::NonFinite { what, .. } => Self::NonFinite { what, view: Some(view) },
            other => other,
        }
    }

    /// The view this error names, if any.
    #[must_use]
    pub fn view(&self) -> Option<usize> {
        match self {
            Self::InvalidImage { view, .. }
            | Self::PatternNotFound { view, .. }
            | Self::Degenerate { view, .. }
            | Self::NonFinite { view, .. } => *view,
            _ => None,
        }
    }
}
