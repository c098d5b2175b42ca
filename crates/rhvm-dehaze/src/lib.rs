//! # rhvm-dehaze
//!
//! The dark channel of thesis §5.1.1 (eq. 5.1) with a cost per pixel that
//! does not grow with the patch area, haze removal by the dark channel prior
//! (eqs. 5.2–5.9), and automatic haze detection (thesis §7.2 future work).
//!
//! - [`DarkChannel`] (a reusable workspace) and the one-shot
//!   [`dark_channel_rgb`], [`dark_channel_gray`], [`dark_channel_f32`] and
//!   their `_rows` forms for a band of rows (a horizon tracker's ROI), over a
//!   [`Patch`]: disc (default, radius 7 — the thesis's "15 × 15"), square or
//!   cross. [`reference`](mod@reference) holds the plain `O(r²)` definitions.
//! - [`Dehazer`] with a validated [`DehazeConfig`]: atmospheric light (He
//!   et al., with the robust above-the-horizon variant), min (5.5) or median
//!   (5.7) transmission with ω (5.8), p (5.9), t0 (5.6), refinement by cross
//!   erosion or the guided filter, and the recovery (5.6).
//! - [`haze_density`], [`should_dehaze`] and [`HazeMonitor`] (hysteresis).
//! - [`synthetic`]: a hazy sea scene with exact `J`, `t`, `A`, and PSNR /
//!   MAE helpers.
//!
//! ```
//! use rhvm_dehaze::{dark_channel_rgb, dehaze, DehazeConfig, Patch, synthetic};
//! let scene = synthetic::hazy_sea(96, 64, 1.2, 7);
//! let dark = dark_channel_rgb(&scene.hazy, Patch::default()); // 15×15 disc
//! assert_eq!(dark.dimensions(), (96, 64));
//! let (clear, report) = dehaze(&scene.hazy, DehazeConfig::default(), Some(&scene.horizon))?;
//! assert!(synthetic::psnr(&clear, &scene.clear) > synthetic::psnr(&scene.hazy, &scene.clear));
//! assert!(report.should_dehaze);
//! # Ok::<(), rhvm_dehaze::DehazeError>(())
//! ```

mod dark;
mod dehaze;
mod density;
mod error;
mod guided;
mod median;
pub mod synthetic;

pub use dark::{
    DarkChannel, Patch, PatchShape, dark_channel_f32, dark_channel_f32_rows, dark_channel_gray, dark_channel_gray_rows,
    dark_channel_rgb, dark_channel_rgb_rows, reference,
};
pub use dehaze::{DehazeConfig, DehazeReport, Dehazer, Refinement, TransmissionMethod, atmospheric_light, dehaze};
pub use density::{
    DENSITY_BAND_FRACTION, DENSITY_SKY_GAP, HAZE_THRESHOLD, HazeDecisionConfig, HazeMonitor, haze_density,
    should_dehaze,
};
pub use error::{DehazeError, Result};
