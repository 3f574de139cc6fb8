//! The crate's error: the core's and the simulation's, and the protocol's own.

/// What can go wrong in an evaluation.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The pipeline failed.
    #[error(transparent)]
    Core(#[from] gazepick_core::Error),
    /// The simulated world failed (layout, render, wearer).
    #[error(transparent)]
    Sim(#[from] gazepick_sim::Error),
    /// A trial asked for an object the scene does not hold.
    #[error("scene seed {scene_seed}: no object {index} (the scene holds {count})")]
    NoSuchObject {
        /// The scene's seed.
        scene_seed: u64,
        /// The object index asked for.
        index: usize,
        /// Objects in the scene.
        count: usize,
    },
    /// The scene's camera does not look down at its table, so no view can turn round it.
    #[error("scene seed {scene_seed}: the robot camera does not look down at the table; no views round it")]
    NoLookAt {
        /// The scene's seed.
        scene_seed: u64,
    },
    /// The fusion of a scene's views holds no estimate of its first view.
    #[error("scene seed {scene_seed}: the fused views hold no estimate of the first view")]
    NoFusedEstimate {
        /// The scene's seed.
        scene_seed: u64,
    },
}

/// Result with the crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
