//! The crate's error type.

use std::path::PathBuf;

/// Everything that can go wrong in the simulation world. Variants carry the offending values.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// A catalog or scene spec that is not valid TOML, or has a field of the wrong type.
    #[error("{file}: {message}")]
    Toml {
        /// The file (or a label for in-memory text).
        file: String,
        /// The parser's message, with line, column and key.
        message: String,
    },
    /// A catalog or scene spec field with a value that is out of range or inconsistent.
    #[error("{file}:{line}: {field}: {message}")]
    Field {
        /// The file (or a label for in-memory text).
        file: String,
        /// 1-based line of the table that holds the field.
        line: usize,
        /// The field, as a dotted path (`object.cereal1.size_m`).
        field: String,
        /// What is wrong, with the value.
        message: String,
    },
    /// A scene spec names an object that the catalog does not hold.
    #[error("{file}: objects.pool: unknown object {name:?} (the catalog holds: {known})")]
    UnknownObject {
        /// The spec file.
        file: String,
        /// The unknown name.
        name: String,
        /// The catalog's names, comma-separated.
        known: String,
    },
    /// A spec that can never be met, found before any attempt (e.g. more objects than fit).
    #[error("spec {spec}: impossible: {reason}")]
    ImpossibleSpec {
        /// Spec name.
        spec: String,
        /// Why.
        reason: String,
    },
    /// No layout met the spec within the attempt budget.
    #[error("spec {spec}, seed {seed}: no layout met the constraints in {attempts} attempts ({reasons})")]
    ConstraintsUnmet {
        /// Spec name.
        spec: String,
        /// Scene seed.
        seed: u64,
        /// Attempts made.
        attempts: u32,
        /// Rejection counts by reason.
        reasons: String,
    },
    /// The trial's target cannot be seen from any standing point tried.
    #[error("target object {target} ({object}) is not visible from any of the {tried} wearer positions tried (widen wearer.azimuth_deg or stand_off_m)")]
    TargetNotVisible {
        /// Catalog name.
        object: String,
        /// Index in the scene.
        target: usize,
        /// Standing points tried.
        tried: u32,
    },
    /// No wgpu adapter (GPU or software) could be created.
    #[error("no wgpu adapter: {0} (install Mesa's lavapipe: Debian package mesa-vulkan-drivers)")]
    NoAdapter(String),
    /// The wgpu device failed.
    #[error("wgpu: {0}")]
    Gpu(String),
    /// Writing or reading a log.
    #[cfg(feature = "render")]
    #[error("mcap: {0}")]
    Mcap(#[from] mcap::McapError),
    /// A file could not be read or written.
    // Not a `source`: the message carries the OS error, and `{e:#}` would print it twice.
    #[error("{path}: {error}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        error: std::io::Error,
    },
    /// An error of the perception core (cameras, depth images).
    #[error(transparent)]
    Core(#[from] gazepick_core::Error),
    /// A value could not be encoded.
    #[error("encode {what}: {message}")]
    Encode {
        /// What was being encoded.
        what: &'static str,
        /// The cause.
        message: String,
    },
}

/// Result with the crate's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;
