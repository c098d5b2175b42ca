//! # rhvm
//!
//! The umbrella crate of RHVM-rs: remote high-definition visual monitoring of
//! whales and dolphins at sea. It re-exports each workspace crate as a module
//! behind a default-on feature, so that one dependency gives everything:
//!
//! | module | crate | feature |
//! |---|---|---|
//! | [`core`] | `rhvm-core` | `core` |
//! | [`fusion`] | `rhvm-fusion` | `fusion` |
//! | [`sim`] | `rhvm-sim` | `sim` |
//! | [`dehaze`] | `rhvm-dehaze` | `dehaze` |
//! | [`sensors`] | `rhvm-sensors` | `sensors` |
//! | [`horizon`] | `rhvm-horizon` | `horizon` |
//! | [`wavelet`] | `rhvm-wavelet` | `wavelet` |
//! | [`rades`] | `rhvm-rades` | `rades` |
//! | [`mser`] | `rhvm-mser` | `mser` |
//! | [`calib`] | `rhvm-calib` | `calib` |
//! | [`arcs`] | `rhvm-arcs` | `arcs` |
//! | [`station`] | `rhvm-station` | `station` |
//!
//! Depend on a single crate (say `rhvm-horizon`) when that is all you need.
//!
//! ```
//! use rhvm::core::Horizon;
//! let h = Horizon::new(300.0, 310.0, 1280)?;
//! assert!(h.tilt() > 0.0);
//! # Ok::<(), rhvm::core::CoreError>(())
//! ```

/// Shared types: images, horizon, intrinsics, attitude, timestamps.
#[cfg(feature = "core")]
pub use rhvm_core as core;

/// Camera–IMU attitude fusion: quaternion tools, complementary and
/// quaternion Kalman filters, horizon ↔ attitude and prediction, motion
/// homography.
#[cfg(feature = "fusion")]
pub use rhvm_fusion as fusion;

/// Dark channel (O(1)-class running minima), dark-channel haze removal,
/// haze density and the decision to dehaze.
#[cfg(feature = "dehaze")]
pub use rhvm_dehaze as dehaze;

/// Sensor edge: frame/IMU/GPS traits, footage and log readers and writers,
/// synchronisation, per-frame metadata records.
#[cfg(feature = "sensors")]
pub use rhvm_sensors as sensors;

/// Horizon detection and tracking (HoT): dark channel, wavelet row
/// histogram, maximum-likelihood orientation, EKF tracker, Hough baseline,
/// stereo transfer.
#[cfg(feature = "horizon")]
pub use rhvm_horizon as horizon;

/// Wavelet transforms (undecimated à trous and decimated, 1-D and 2-D) and
/// the automatic multiscale edge detector: scale products, non-maximum
/// suppression, hysteresis with Otsu + Rosin thresholds.
#[cfg(feature = "wavelet")]
pub use rhvm_wavelet as wavelet;

/// Synthetic sea scenes (visual and thermal), calibration targets, IMU and
/// GPS, with exact ground truth.
#[cfg(feature = "sim")]
pub use rhvm_sim as sim;

/// RADES: ranges on the sea surface from the horizon (trigonometric and
/// perspective methods), resolution and error analysis, mitigation zone,
/// range rings, overlays and stabilisation.
#[cfg(feature = "rades")]
pub use rhvm_rades as rades;

/// Component trees, area opening and closing, linear-time MSER and MSER
/// tracking through time (thermal blow extraction, thesis chapter 6).
#[cfg(feature = "mser")]
pub use rhvm_mser as mser;

/// Camera calibration, camera–IMU alignment in space and time, online
/// calibration from the horizon, and Allan variance.
#[cfg(feature = "calib")]
pub use rhvm_calib as calib;

/// ARCS: whale-blow recognition in thermal video (events, descriptors,
/// imbalanced-data cleaning, SVM, ROC, online detector).
#[cfg(feature = "arcs")]
pub use rhvm_arcs as arcs;

/// The remote monitoring station: video and metadata to a browser over a
/// low-bandwidth link, control channel, evidence and access control.
#[cfg(feature = "station")]
pub use rhvm_station as station;

/// The README's code blocks, compiled and run as doc tests.
#[cfg(all(doctest, feature = "horizon", feature = "sim"))]
#[doc = include_str!("../README.md")]
pub struct ReadmeDoctests;
