//! # rhvm-rades
//!
//! RADES, real-time automated distance estimation at sea (thesis chapter 4).
//!
//! - [`SeaGeometry`]: the dip, arc, β and γ of eqs. 4.1–4.6, with refraction
//!   through the effective Earth radius `R/(1 − k)`, `k = 1/13`;
//! - [`TrigCamera`]: the trigonometric method (eq. 4.7), for cameras known
//!   only by their field of view;
//! - [`PerspectiveCamera`]: the perspective method (eqs. 4.8–4.13) for
//!   calibrated cameras, on a spherical sea with refraction;
//! - [`Camera`] / [`PosedCamera`]: either method, posed in a frame by its
//!   horizon;
//! - resolution and error analysis (eqs. 4.14–4.17, 4.24–4.30);
//! - the mitigation zone, range rings, stabilisation (eqs. 4.18–4.23) and an
//!   overlay renderer.

mod analysis;
mod camera;
mod error;
mod overlay;
mod perspective;
mod sea;
mod shear;
mod stabilise;
mod trig;
mod zone;

pub use analysis::{
    HorizonError, RangeError, compensated_height, error_from_fov_error, horizon_error, max_fov_for_resolution,
    quantisation_std, range_error_from_horizon_shift, resolution_px_per_m,
};
pub use camera::{Camera, Method, PosedCamera};
pub use error::RadesError;
pub use overlay::{
    FONT_TTF, Mark, Overlay, OverlayStyle, Scene, clip_segment, draw_polyline, format_range, thick_segment,
};
pub use perspective::{PerspectiveCamera, PosedPerspective, attitude_from_horizon_flat, attitude_from_horizon_points};
pub use sea::{DEFAULT_REFRACTION_K, EARTH_RADIUS_M, SeaGeometry};
pub use shear::{SHEAR_MAX_ANGLE_RAD, ShearWarper};
pub use stabilise::{Affine2, stabilising_affine, warp_affine_into, warp_affine_reference};
pub use trig::{PosedTrig, TrigCamera};
pub use zone::{
    MitigationZone, Polyline, Ring, curve_polyline_into, overlay_pixel, range_rings_into, ring_polyline_into,
    zone_polyline_into,
};

/// A point on the sea surface seen from the camera.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SeaPoint {
    /// Range along the surface, metres.
    pub range_m: f64,
    /// Bearing from the camera's heading, radians, positive to the right.
    pub bearing: f64,
}

/// Checks a field of view in radians: finite and in `(0, π)`.
pub(crate) fn check_fov(fov: f64) -> Result<f64, RadesError> {
    error::finite("fov", fov)?;
    if fov > 0.0 && fov < std::f64::consts::PI {
        Ok(fov)
    } else {
        Err(RadesError::OutOfRange { name: "fov", value: fov, expected: "a field of view in (0°, 180°)" })
    }
}
