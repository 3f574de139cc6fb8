//! Sensor models applied after rendering: a structured-light or active-stereo depth camera and
//! its colour camera, as `[sensor]` in a spec describes them ([`spec::SensorSpec`], presets
//! `xtion`, `clean`, `d435`).
//!
//! Depth, per pixel, in this order (DESIGN.md; docs/DECISIONS.md "A sensor that fails like the
//! real one"):
//! 1. lateral jitter: the depth of a neighbouring pixel (`lateral_noise_px`, Nguyen et al. 2012);
//! 2. range (`range_m`) and the registration border (`border_px`);
//! 3. shadows: what the projector or second imager cannot see (`shadow_baseline_m`, along `+x`)
//!    and, for depth registered to colour, what the depth camera cannot see
//!    (`occlusion_baseline_m`, along `-x`) ([`shadow::seen_from`]);
//! 4. depth discontinuities: most pixels there return nothing, some a depth between the two
//!    surfaces (`flying_pixels`);
//! 5. grazing angles (certain loss below cos 0.2), dark surfaces (`dark_dropout`), glossy ones
//!    (`glossy_dropout`, from the catalog's `gloss`), in patches of [`MATERIAL_BLOCK_PX`];
//! 6. axial noise `a + c (z - 0.4)^2` (`axial_noise_m`) and disparity quantisation
//!    (`disparity_step_px` of `disparity_fb_px_m / z`), written as `16UC1` mm, 0 = invalid.
//!
//! The noise and the probabilistic dropouts scale with `depth_noise` (0: perfect depth but for
//! range, border, shadows and mm rounding). With the `clean` preset the random draws are those of
//! the sensor before issue 28, so its images are bit-identical to the old ones.

#[cfg(feature = "gpu")]
mod depth;
#[cfg(feature = "gpu")]
pub mod fit;
pub mod shadow;
pub mod spec;

#[cfg(feature = "gpu")]
pub use depth::*;
pub use shadow::{projector_lit, seen_from, EDGE_JUMP_M};
