//! gazepick simulation world.
//!
//! Placeholder that fixes the workspace layout of `DESIGN.md`: the breakfast catalog, rapier3d
//! layouts, the wgpu renderer and the MCAP writers arrive with the simulation issues. It depends on
//! `gazepick-core` only, for ground-truth types (cameras, superquadrics).
#![deny(missing_docs)]

pub use gazepick_core::superquadric::Superquadric;
