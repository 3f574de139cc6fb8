//! # gazepick-core
//!
//! The perception core of gazepick: everything between a robot's RGB-D frame and the shape and pose
//! of each object on the table, following Menendez et al. 2024 (§4.1-§4.2) and going beyond it.
//!
//! The crate is layered by stage; imports point one way (a test, `tests/layers.rs`, holds this):
//!
//! | layer | holds | may import |
//! | --- | --- | --- |
//! | [`base`] | cameras, images, clouds, gaze samples, linear algebra, the seeded RNG | nothing of core |
//! | [`io`] | MCAP, ROS messages, TF, robot and glasses logs, PCD, Pupil Cloud, Neon | `base` |
//! | [`robot`] | table plane, clusters, superquadrics and their fit, the estimate, masks, crops, table colours | `base` |
//! | [`matching`] | embedders (baseline, ONNX network), identification | `base` |
//! | [`glasses`] | fixations, dwell trigger, glasses crops, snapping, localisation | `base`, `io`, `robot`, `matching` |
//! | [`session`] | the asynchronous join of estimates and triggers | all above |
//! | [`pipeline`] | the whole method on a stream: `gazepick run`, the page and the evaluation call it | all above |
//!
//! The required API is wasm-safe: bytes in, structs out, no threads, files or clocks. Fits run one
//! object per rayon task with the `parallel` feature; `native` adds `std::fs` helpers.
//!
//! ```
//! use gazepick_core::{robot::estimate::{estimate_scene, EstimateOptions}, robot::synthetic};
//! // A tabletop seen by an Xtion-like camera, built in code (see `synthetic`).
//! let scene = synthetic::demo_scene();
//! let cloud = synthetic::render_cloud(&scene, 1).expect("render");
//! let result = estimate_scene(&cloud, &EstimateOptions::default()).expect("estimate");
//! assert_eq!(result.objects.len(), scene.objects.len());
//! ```
#![deny(missing_docs)]

pub mod base;
mod error;
pub mod glasses;
pub mod io;
pub mod matching;
pub mod pipeline;
pub mod robot;
pub mod session;

pub use error::Error;

/// Result with the crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// The crate version, for logs and the browser demo.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
