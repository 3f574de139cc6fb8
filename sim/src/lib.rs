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
//! | [`eval`] | shape accuracy of the core on generated scenes (Table 1) |
//! | [`identify`] | the paper's identification protocol end to end on generated scenes (Table 4 + top-1) |
//! | [`scene`] | one scene end to end: layout, renders, visibility constraints, ground truth |
//! | [`preview`] | PNG contact sheets (RGB, depth, ids) |
//! | [`wearer`] | the glasses wearer: standing point, head path, gaze samples with truth |
//! | [`egocam`] | egocentric frames: exact lens distortion, motion blur, rolling shutter |
//! | [`dataset`] | the matching network's crop dataset (robot + glasses crops, splits) |
//! | [`record`] | the MCAP writer: ROS 2 images, camera info, static TF, ground truth (JSON) |
//!
//! `core` knows nothing of this crate; this crate uses `core`'s cameras and superquadrics for
//! ground truth.
#![deny(missing_docs)]

pub mod appearance;
pub mod catalog;
pub mod dataset;
pub mod egocam;
mod error;
pub mod eval;
pub mod identify;
pub mod layout;
pub mod mesh;
pub mod preview;
pub mod record;
pub mod render;
pub mod scene;
pub mod sensor;
pub mod spec;
pub mod wearer;

pub use error::{Error, Result};
