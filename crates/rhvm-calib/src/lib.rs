//! # rhvm-calib
//!
//! Camera calibration and camera–IMU alignment (thesis chapter 3 and
//! §5.3.2.1): circle-grid detection, Zhang's calibration, stereo and
//! rectification, Horn's camera–IMU rotation, temporal alignment, online
//! calibration from the horizon and the IMU, and Allan variance.

mod error;

pub use error::CalibError;

/// Convenient result alias for this crate.
pub type Result<T, E = CalibError> = std::result::Result<T, E>;
