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
//! | [`ros2`] | ROS 2 messages (CDR) and their `ros2msg` schemas |
//! | [`log`] | the MCAP writer |
//!
//! `core` knows nothing of this crate; this crate uses `core`'s cameras and superquadrics for
//! ground truth.
#![deny(missing_docs)]

pub mod appearance;
pub mod catalog;
mod error;
pub mod layout;
pub mod log;
pub mod mesh;
pub mod preview;
pub mod render;
pub mod ros2;
pub mod scene;
pub mod sensor;
pub mod spec;

pub use error::{Error, Result};
