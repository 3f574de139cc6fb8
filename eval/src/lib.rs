//! # gazepick-eval
//!
//! The paper's protocols on simulated scenes with exact truth, run through the same core
//! functions as `gazepick run`, the browser page and the live node: the robot side through
//! [`gazepick_core::pipeline::robot_estimates`] and a [`gazepick_core::session::Session`], each
//! trigger through [`gazepick_core::pipeline::answer_trigger`] with the glasses frames rendered on
//! demand behind [`gazepick_core::glasses::frames::SceneFrames`]. Nothing here re-implements a step of the
//! pipeline; what it adds is the truth the answers are scored against.
//!
//! | module | protocol |
//! | --- | --- |
//! | [`shape`] | shape accuracy per category (the paper's Table 1) and superquadric masks against the true visible pixels |
//! | [`views`] | shape accuracy from several views of a robot turning round the table, fused by [`gazepick_core::robot::fusion::Fusion`] |
//! | [`segmentation`] | each object found as one estimate, merged or split, per stack role |
//! | [`identify`] | identification (§6.2.2): a wearer gazes at each object, top-1 among the objects on the table and the Table 4 pair metrics |
//!
//! Layers: `gazepick-core` (the pipeline) and `gazepick-sim` (the world) below, the CLI above.
#![deny(missing_docs)]

mod error;
pub mod identify;
pub mod segmentation;
pub mod shape;
pub mod views;

pub use error::{Error, Result};
