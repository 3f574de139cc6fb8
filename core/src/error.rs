//! The one error type of `gazepick-core`. Variants carry the offending values.

/// Everything that can go wrong in the core. Each variant names the input, field and value.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A PCD header line is missing, malformed or inconsistent.
    #[error("PCD header: {field}: {message}")]
    PcdHeader {
        /// The header field (`FIELDS`, `WIDTH`, ...).
        field: &'static str,
        /// What is wrong, with the value found.
        message: String,
    },
    /// The PCD body is shorter than the header promises, or corrupt.
    #[error("PCD data ({encoding}): {message}")]
    PcdData {
        /// `ascii`, `binary` or `binary_compressed`.
        encoding: &'static str,
        /// What is wrong, with the sizes involved.
        message: String,
    },
    /// A size read from a file exceeds the reader's limit.
    #[error("{what} = {value} exceeds the limit of {limit}")]
    TooLarge {
        /// Which quantity.
        what: &'static str,
        /// The value read.
        value: u64,
        /// The configured limit.
        limit: u64,
    },
    /// An image's buffer does not match its declared size.
    #[error("{what}: expected {expected} values for {width}x{height}, got {got}")]
    ImageData {
        /// Which image.
        what: &'static str,
        /// Declared width in pixels.
        width: u32,
        /// Declared height in pixels.
        height: u32,
        /// Values expected.
        expected: usize,
        /// Values present.
        got: usize,
    },
    /// An image and its camera model disagree on the image size.
    #[error("image is {image_width}x{image_height} px but the camera model is {camera_width}x{camera_height} px")]
    SizeMismatch {
        /// Image width.
        image_width: u32,
        /// Image height.
        image_height: u32,
        /// Camera width.
        camera_width: u32,
        /// Camera height.
        camera_height: u32,
    },
    /// A camera model parameter is invalid.
    #[error("camera model: {field} = {value}: {message}")]
    Camera {
        /// The field (`fx`, `distortion_model`, `D`, ...).
        field: &'static str,
        /// The value found, as text.
        value: String,
        /// Why it is rejected.
        message: &'static str,
    },
    /// A JSON input (camera info, pose, scene_camera.json) could not be parsed.
    // Not a `source`: the message carries the parser's, and a chain would print it twice.
    #[error("{what}: {error}")]
    Json {
        /// Which document.
        what: &'static str,
        /// The parser's error (line and column).
        error: serde_json::Error,
    },
    /// A PNG could not be decoded, or has an unsupported pixel format.
    #[error("PNG: {0}")]
    Png(String),
    /// The input holds no finite point at all (empty, or all NaN / zero depth).
    #[error("{what} holds no valid point ({total} values, all invalid)")]
    NoValidPoints {
        /// Which input.
        what: &'static str,
        /// How many values it had.
        total: usize,
    },
    /// Too few points for the operation.
    #[error("{what}: needs at least {needed} points, got {got}")]
    TooFewPoints {
        /// Which operation.
        what: &'static str,
        /// Minimum.
        needed: usize,
        /// Present.
        got: usize,
    },
    /// RANSAC found no plane with enough inliers.
    #[error("no table plane: best candidate has {best_inliers} inliers of {points} points (need {needed})")]
    NoPlane {
        /// Inliers of the best hypothesis.
        best_inliers: usize,
        /// Points searched.
        points: usize,
        /// Inliers required.
        needed: usize,
    },
    /// An option is out of its valid range.
    #[error("option {name} = {value}: {message}")]
    BadOption {
        /// Option name.
        name: &'static str,
        /// Value given.
        value: String,
        /// Valid range.
        message: &'static str,
    },
    /// A CDR-encoded ROS 2 message is truncated or holds an impossible value.
    #[error("CDR {message_type}.{field} at byte {offset}: {message}")]
    Cdr {
        /// The message type (`sensor_msgs/msg/Image`).
        message_type: &'static str,
        /// The field being read.
        field: &'static str,
        /// Byte offset in the message.
        offset: usize,
        /// What is wrong, with the value.
        message: String,
    },
    /// An MCAP file could not be read (truncated, bad magic, bad record framing, ...); the
    /// framing reader's own words.
    #[error("MCAP: {message}")]
    Mcap {
        /// What the MCAP framing reader said.
        message: String,
    },
    /// A chunk of an MCAP file does not hold what its CRC says (corrupt).
    #[error("MCAP chunk: CRC {saved:08x} saved, {calculated:08x} calculated (corrupt)")]
    BadChunkCrc {
        /// The CRC-32 the chunk record carries.
        saved: u32,
        /// The CRC-32 of its records as read.
        calculated: u32,
    },
    /// A file of a recording does not hold what its manifest's CRC says (corrupt or truncated).
    #[error("{file}: CRC-32 {calculated:08x}, but {saved:08x} was saved for it (corrupt or truncated)")]
    BadFileCrc {
        /// The file.
        file: String,
        /// The CRC-32 the recording saved for it (in its manifest, or its own last bytes).
        saved: u32,
        /// The CRC-32 of the file as read.
        calculated: u32,
    },
    /// An MCAP log lacks something or holds a message that cannot be used.
    #[error("log topic {topic}: {message}")]
    Log {
        /// The topic (or `-` for the whole log).
        topic: String,
        /// What is wrong, with the values.
        message: String,
    },
    /// A crop has no pixel to describe (empty, or its mask is all false).
    #[error("{what}: no usable pixel in the {width}x{height} px crop")]
    EmptyCrop {
        /// Which crop.
        what: &'static str,
        /// Width, px.
        width: u32,
        /// Height, px.
        height: u32,
    },
    /// A model could not be fitted to the examples given.
    #[error("fitting the {what} on {examples} examples: {message}")]
    Fit {
        /// What was fitted.
        what: &'static str,
        /// Examples given.
        examples: usize,
        /// Why not.
        message: String,
    },
    /// Identification has nothing to choose from.
    #[error("identification: {message}")]
    NoCandidates {
        /// What was missing (no robot crops, no glasses crops, mismatched lengths).
        message: String,
    },
    /// A gaze point lies outside the image it refers to.
    #[error("gaze at ({x_px}, {y_px}) px is outside the {width}x{height} px scene image")]
    GazeOutside {
        /// Gaze x, px.
        x_px: f32,
        /// Gaze y, px.
        y_px: f32,
        /// Image width.
        width: u32,
        /// Image height.
        height: u32,
    },
    /// A table file (CSV, Pupil Labs export) holds a bad or missing value.
    #[error("{file}:{line}: column {column:?}: {message}")]
    Table {
        /// File name (as given by the caller).
        file: String,
        /// 1-based line (0: the file as a whole).
        line: u64,
        /// The column or field.
        column: String,
        /// What was wrong, with the value.
        message: String,
    },

    /// One glasses frame could not be decoded (truncated, corrupt): it is skipped, with a warning.
    #[error("{topic}: the frame at {stamp_ns} ns: {message}")]
    BadFrame {
        /// The image topic (or folder).
        topic: String,
        /// The frame's stamp, ns.
        stamp_ns: i64,
        /// What the decoder said.
        message: String,
    },
    /// A log cannot be run: a side is missing, or its parts disagree.
    #[error("{input}: {message}")]
    Run {
        /// The log or topic (as named by the caller).
        input: String,
        /// What is wrong, with the values.
        message: String,
    },

    /// An error of one step, with where it happened (`reading the robot side of LOG`).
    // Not a `source`: the message carries the inner one, and `{e:#}` would print it twice.
    #[error("{what}: {inner}")]
    Context {
        /// Where.
        what: String,
        /// What went wrong there.
        inner: Box<Error>,
    },

    /// A model file (ONNX network or its card) is missing a field, malformed, or does not match
    /// its card.
    #[error("{file}: {field}: {message}")]
    Model {
        /// The file (as given by the caller).
        file: String,
        /// The field or part (`input_px`, `graph`, `output 0`).
        field: String,
        /// What is wrong, with the values.
        message: String,
    },

    /// A user-named file is larger than the cap for its kind (not in the browser).
    #[cfg(not(target_arch = "wasm32"))]
    #[error("{path}: {what} of {size} bytes or more exceeds the limit of {limit} bytes")]
    FileTooLarge {
        /// The path.
        path: String,
        /// What it was read as.
        what: &'static str,
        /// Its size (for a device or pipe: what was read before giving up).
        size: u64,
        /// The cap.
        limit: u64,
    },
    /// A user-named path is not a file.
    #[cfg(not(target_arch = "wasm32"))]
    #[error("{path}: {what} expected, found {found}")]
    NotAFile {
        /// The path.
        path: String,
        /// What it was read as.
        what: &'static str,
        /// What it is.
        found: &'static str,
    },
    /// A user-named log is none of the containers read, or a folder holds no bag.
    #[cfg(not(target_arch = "wasm32"))]
    #[error("{path}: {message}")]
    LogFile {
        /// The path.
        path: String,
        /// What is wrong, with the values.
        message: String,
    },
    /// A user-named log does not start with MCAP's magic bytes.
    #[cfg(not(target_arch = "wasm32"))]
    #[error("{path}: not an MCAP log (it starts with {head}, not 89 4d 43 41 50 30 0d 0a)")]
    NotMcap {
        /// The path.
        path: String,
        /// Its first bytes.
        head: String,
    },
    /// A folder named as a Pupil Labs recording holds no gaze stream of either layout.
    #[cfg(not(target_arch = "wasm32"))]
    #[error(
        "not a Pupil Labs recording: no gaze.csv (a Pupil Cloud export) and no `gaze ps1.raw` or `gaze_200hz.raw` (a native Neon / Invisible folder); it holds {holds}"
    )]
    NotRecording {
        /// What the folder holds (the first names).
        holds: String,
    },
    /// A user-named text file is not UTF-8.
    #[cfg(not(target_arch = "wasm32"))]
    #[error("{path}: {what} is not UTF-8 text (byte {offset})")]
    NotText {
        /// The path.
        path: String,
        /// What it was read as.
        what: &'static str,
        /// The first byte that is not UTF-8.
        offset: u64,
    },
    /// A file could not be read (not in the browser).
    #[cfg(not(target_arch = "wasm32"))]
    // Not a `source`: the message already carries the OS error, and `{e:#}` would print it twice.
    #[error("{path}: {error}")]
    Io {
        /// The path.
        path: String,
        /// The OS error.
        error: std::io::Error,
    },
}
