//! # rhvm-station
//!
//! The remote monitoring station (thesis Fig. 1.1, §3.1.2): the monitor
//! pipeline's annotated video and per-frame metadata served to a browser
//! over a low-bandwidth link, with a control channel, evidence capture and
//! access control.

mod error;

pub use error::StationError;

/// Convenient result alias for this crate.
pub type Result<T, E = StationError> = std::result::Result<T, E>;
