//! The logs' topic and frame names (`record` writes them; the page's generated frames carry them).

/// Topic names.
pub mod topics {
    /// Static transforms.
    pub const TF_STATIC: &str = "/tf_static";
    /// RGB image.
    pub const RGB: &str = "/xtion/rgb/image_raw";
    /// RGB camera info.
    pub const RGB_INFO: &str = "/xtion/rgb/camera_info";
    /// Depth image.
    pub const DEPTH: &str = "/xtion/depth/image_raw";
    /// Depth camera info.
    pub const DEPTH_INFO: &str = "/xtion/depth/camera_info";
    /// Ground truth (JSON).
    pub const TRUTH: &str = "/gazepick/ground_truth";
    /// Glasses scene camera images.
    pub const GLASSES_IMAGE: &str = "/glasses/scene/image";
    /// Glasses scene camera info.
    pub const GLASSES_INFO: &str = "/glasses/scene/camera_info";
    /// Gaze samples.
    pub const GAZE: &str = "/glasses/gaze";
    /// Dynamic transforms (the glasses' pose, truth).
    pub const TF: &str = "/tf";
    /// Trial ground truth (JSON).
    pub const TRIAL: &str = "/gazepick/trial";
}

/// The glasses' scene camera optical frame.
pub const GLASSES_FRAME: &str = "glasses_scene_optical_frame";

/// The robot base frame.
pub const BASE_FRAME: &str = "base_link";
/// The camera body frame (x forward, z up).
pub const CAMERA_FRAME: &str = "xtion_rgb_frame";
/// The optical frame of RGB and (registered) depth.
pub const OPTICAL_FRAME: &str = "xtion_rgb_optical_frame";
