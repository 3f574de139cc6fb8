//! # gazepick-core
//!
//! The perception core of gazepick: everything between a robot's RGB-D frame and the shape and pose
//! of each object on the table, following Menendez et al. 2024 (§4.1-§4.2) and going beyond it.
//!
//! Data flow (one module per step, in this order):
//!
//! | module | step |
//! | --- | --- |
//! | [`camera`] | pinhole cameras with plumb_bob / rational distortion, project and unproject |
//! | [`cloud`] | depth images (`16UC1` mm, `32FC1` m) to point clouds in the robot frame |
//! | [`pcd`] | PCL's PCD files (ascii, binary, binary_compressed) to point clouds |
//! | [`plane`] | RANSAC table plane with least-squares refinement and an oriented normal |
//! | [`cluster`] | Euclidean clustering of the points above the table, on the plane's 2D coordinates |
//! | [`hull`] | convex hulls, minimum-area rectangles and the paper's hull extrusion |
//! | [`superquadric`] | the superquadric: inside-outside function, surface sampling, surface distance |
//! | [`fit`] | Levenberg-Marquardt superquadric fit with free-space constraints |
//! | [`estimate`] | the whole stage: cloud -> plane -> objects -> superquadrics |
//! | [`project`] | superquadrics seen by the robot camera: boxes, silhouettes, depth order, masked crops |
//! | [`embed`] | crop embeddings behind a trait: the Siamese network (ONNX) or a classical colour/texture baseline |
//! | [`identify`] | nearest robot crop, margin confidence, "unsure", multi-crop fusion |
//! | [`localize`] | the glasses' pose from the objects they see and gravity; how far the gaze is from each object (ours) |
//! | [`session`] | the asynchronous join: estimates and triggers in any order, answered when both exist |
//! | [`ros2`] | ROS 2 messages (CDR): images, camera info, TF |
//! | [`rosmsg`] | ROS 1 / ROS 2 messages decoded from the schema in the log (`ros1msg`, `ros2msg`) |
//! | [`mcapread`] | MCAP messages with chunk CRCs checked and a record size cap |
//! | [`log`] | MCAP robot logs -> depth frames with camera and `base_from_camera` |
//! | [`gaze`] | gaze samples, fixations, blinks: the glasses side |
//! | [`trigger`] | the intent trigger (dwell on an online fixation) and the glasses crops around it |
//! | [`frames`] | a trigger's glasses crops from any source of scene frames (a log, a renderer) |
//! | [`neon`] | native Neon / Pupil Invisible recordings (`gaze ps1.raw`, `.dtype`, `calibration.bin`) |
//! | [`pupil`] | Pupil Cloud exports (`gaze.csv`, `fixations.csv`, `scene_camera.json`, ...) |
//!
//! The required API is wasm-safe: bytes in, structs out, no threads, files or clocks. Fits run one
//! object per rayon task with the `parallel` feature; `native` adds `std::fs` helpers.
//!
//! ```
//! use gazepick_core::{estimate::{estimate_scene, EstimateOptions}, synthetic};
//! // A tabletop seen by an Xtion-like camera, built in code (see `synthetic`).
//! let scene = synthetic::demo_scene();
//! let cloud = synthetic::render_cloud(&scene, 1).expect("render");
//! let result = estimate_scene(&cloud, &EstimateOptions::default()).expect("estimate");
//! assert_eq!(result.objects.len(), scene.objects.len());
//! ```
#![deny(missing_docs)]

pub mod camera;
pub mod cloud;
pub mod cluster;
pub mod embed;
mod error;
pub mod estimate;
pub mod fit;
pub mod frames;
pub mod gaze;
pub mod hull;
pub mod identify;
mod linalg;
pub mod localize;
pub mod log;
pub mod mcapread;
pub mod neon;
#[cfg(feature = "onnx")]
pub mod onnx;
pub mod pcd;
pub mod pipeline;
pub mod plane;
pub mod project;
pub mod pupil;
pub mod rng;
pub mod ros2;
pub mod rosmsg;
pub mod session;
pub mod snap;
pub mod superquadric;
pub mod synthetic;
pub mod trigger;

pub use error::Error;

/// Result with the crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// The crate version, for logs and the browser demo.
pub const VERSION: &str = env!("CARGO_PKG_VERSION");
