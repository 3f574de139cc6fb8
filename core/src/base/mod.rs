//! The base layer: what every stage shares, importing nothing else of the crate.
//!
//! | module | holds |
//! | --- | --- |
//! | [`camera`] | pinhole cameras with plumb_bob / rational distortion, project and unproject |
//! | [`image`] | the 8-bit RGB image, pixel boxes, sRGB -> CIELAB, connected components |
//! | [`cloud`] | depth images (`16UC1` mm, `32FC1` m) and point clouds; depth -> cloud in any frame |
//! | [`gaze`] | gaze samples, fixations, blinks and recordings as every source gives them |
//! | `file` | a user-named file read with a size cap checked first (not in the browser) |
//! | [`linalg`] | small dense solves (Cholesky, least squares); rigid transforms from a translation and a quaternion |
//! | [`rng`] | the seeded generator (SplitMix64) every random choice draws from |

pub mod camera;
pub mod cloud;
#[cfg(not(target_arch = "wasm32"))]
pub mod file;
pub mod gaze;
pub mod image;
pub mod linalg;
pub mod rng;
