//! # gazepick-sim
//!
//! The simulation-backed test world: procedurally generated breakfast tables seen by a Tiago-like
//! robot's Xtion, with exact ground truth, written as ROS 2 MCAP logs.
//!
//! | module | step |
//! | --- | --- |
//! | [`catalog`] | the objects (`scenes/catalog.toml`): superquadric, collider, mass, appearance |
//! | [`spec`] | scene specs (`scenes/*.toml`): table, camera, objects, occlusion, light, sensor |
//! | [`mesh`] | superquadric meshes for rendering and colliders |
//! | [`layout`] | rapier3d drop-and-settle layouts with physical constraints |
//! | [`appearance`] | label textures painted from the catalog's appearance data |
//! | [`render`] | the wgpu renderer: RGB, linear depth, incidence, instance ids |
//! | [`sensor`] | Xtion depth noise and dropouts, RGB noise and exposure |
//! | [`scene`] | one scene end to end: layout, renders, visibility constraints, ground truth |
//! | [`preview`] | PNG contact sheets (RGB, depth, ids) |
//! | [`wearer`] | the glasses wearer: standing point, head path, gaze samples with truth |
//! | [`egocam`] | egocentric frames: exact lens distortion, motion blur, rolling shutter |
//! | [`dataset`] | the matching network's crop dataset (robot + glasses crops, splits) |
//! | [`views`] | more views of a scene from a robot that moves its head round the table (the camera poses, the renders) |
//! | [`record`] | the MCAP writer: ROS 2 images, camera info, static TF, ground truth (JSON) |
//!
//! `core` knows nothing of this crate; this crate uses `core`'s cameras, images, messages and
//! superquadrics for its truth and logs, never its matching or session. The protocols that run
//! the pipeline on these scenes live in `gazepick-eval`.
#![deny(missing_docs)]

// The layout half (catalog, specs, meshes, rapier3d layouts, label textures) builds everywhere,
// wasm32 included; everything from the renderer on needs the `render` feature (default).
pub mod appearance;
pub mod catalog;
#[cfg(feature = "render")]
pub mod dataset;
pub mod dataset_spec;
#[cfg(feature = "gpu")]
pub mod egocam;
mod error;
pub mod layout;
pub mod mesh;
pub mod names;
pub mod placed;
#[cfg(feature = "render")]
pub mod preview;
#[cfg(feature = "render")]
pub mod record;
#[cfg(feature = "render")]
pub mod record_long;
#[cfg(feature = "gpu")]
pub mod render;
#[cfg(feature = "gpu")]
mod render_device;
#[cfg(feature = "gpu")]
mod render_readback;
#[cfg(feature = "gpu")]
pub mod scene;
pub mod sensor;
pub mod spec;
pub mod stacks;
pub mod views;
#[cfg(feature = "gpu")]
pub mod wearer;
#[cfg(feature = "gpu")]
mod wearer_gaze;
#[cfg(feature = "gpu")]
mod wearer_head;
#[cfg(feature = "gpu")]
mod wearer_rays;
pub mod wearer_spec;

pub use error::{Error, Result};
