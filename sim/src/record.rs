//! The MCAP writer: one log per scene, ROS 2 messages in CDR with `ros2msg` schemas (profile
//! `ros2`, zstd chunks), readable by Foxglove, the Python `mcap-ros2-support` package and
//! [`gazepick_core::log`].
//!
//! | topic | type | content |
//! | --- | --- | --- |
//! | `/tf_static` | `tf2_msgs/msg/TFMessage` | `base_link -> xtion_rgb_frame -> xtion_rgb_optical_frame` |
//! | `/xtion/rgb/camera_info` | `sensor_msgs/msg/CameraInfo` | pinhole intrinsics, `plumb_bob` zeros |
//! | `/xtion/rgb/image_raw` | `sensor_msgs/msg/Image` | `rgb8` |
//! | `/xtion/depth/camera_info` | `sensor_msgs/msg/CameraInfo` | the same (depth is registered to RGB) |
//! | `/xtion/depth/image_raw` | `sensor_msgs/msg/Image` | `16UC1` millimetres, 0 = invalid |
//! | `/gazepick/ground_truth` | JSON (`gazepick/SceneTruth`) | [`crate::scene::SceneTruth`] |

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use gazepick_core::ros2::{self, CameraInfo, Header, Image, TfMessage, Time, TransformStamped};
use glam::{DAffine3, DMat3, DQuat, DVec3};

use crate::error::{Error, Result};
use crate::scene::Scene;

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
}

/// The robot base frame.
pub const BASE_FRAME: &str = "base_link";
/// The camera body frame (x forward, z up).
pub const CAMERA_FRAME: &str = "xtion_rgb_frame";
/// The optical frame of RGB and (registered) depth.
pub const OPTICAL_FRAME: &str = "xtion_rgb_optical_frame";

const TRUTH_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "gazepick/SceneTruth",
  "description": "Ground truth of a generated scene: poses and superquadrics in base_link, visibility and boxes in the robot image (docs/FORMATS.md).",
  "type": "object",
  "properties": {
    "spec": { "type": "string" },
    "seed": { "type": "integer" },
    "size_px": { "type": "array", "items": { "type": "integer" } },
    "intrinsics": { "type": "array", "items": { "type": "number" } },
    "base_from_camera": { "type": "object" },
    "objects": { "type": "array", "items": { "type": "object" } },
    "pose_hash": { "type": "string" },
    "id_hash": { "type": "string" }
  }
}"#;

fn transform(parent: &str, child: &str, stamp: Time, t: &DAffine3) -> TransformStamped {
    let q = DQuat::from_mat3(&t.matrix3).normalize();
    TransformStamped {
        header: Header { stamp, frame_id: parent.into() },
        child_frame_id: child.into(),
        translation: t.translation.to_array(),
        rotation: q.to_array(),
    }
}

/// `camera_from_optical`: the fixed rotation from a ROS optical frame (z forward, x right, y down)
/// to its body frame (x forward, y left, z up).
pub fn body_from_optical() -> DAffine3 {
    DAffine3::from_mat3(DMat3::from_cols(DVec3::NEG_Y, DVec3::NEG_Z, DVec3::X))
}

/// The camera info message of a scene's robot camera.
pub fn camera_info(scene: &Scene, stamp: Time) -> CameraInfo {
    let c = &scene.layout.camera;
    CameraInfo {
        header: Header { stamp, frame_id: OPTICAL_FRAME.into() },
        height: c.height_px,
        width: c.width_px,
        distortion_model: "plumb_bob".into(),
        d: vec![0.0; 5],
        k: [c.fx, 0.0, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0],
        r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
        p: [c.fx, 0.0, c.cx, 0.0, 0.0, c.fy, c.cy, 0.0, 0.0, 0.0, 1.0, 0.0],
        binning_x: 0,
        binning_y: 0,
        roi: ([0; 4], false),
    }
}

/// Write one scene as an MCAP log stamped `stamp_ns`. The writer is finished (summary and
/// footer written) before this returns.
pub fn write_scene<W: Write + Seek>(out: W, scene: &Scene, stamp_ns: i64) -> Result<()> {
    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .library(concat!("gazepick-sim ", env!("CARGO_PKG_VERSION")))
        .compression(Some(mcap::Compression::Zstd))
        .create(out)?;
    let image_schema = w.add_schema("sensor_msgs/msg/Image", "ros2msg", ros2::image_schema().as_bytes())?;
    let info_schema = w.add_schema("sensor_msgs/msg/CameraInfo", "ros2msg", ros2::camera_info_schema().as_bytes())?;
    let tf_schema = w.add_schema("tf2_msgs/msg/TFMessage", "ros2msg", ros2::tf_message_schema().as_bytes())?;
    let truth_schema = w.add_schema("gazepick/SceneTruth", "jsonschema", TRUTH_SCHEMA.as_bytes())?;
    let none = BTreeMap::new();
    let mut latched = BTreeMap::new();
    latched.insert("offered_qos_profiles".to_string(), "- history: 1\n  depth: 1\n  reliability: 1\n  durability: 1\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: 1\n  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n  avoid_ros_namespace_conventions: false".to_string());
    let tf_ch = w.add_channel(tf_schema, topics::TF_STATIC, "cdr", &latched)?;
    let rgb_info_ch = w.add_channel(info_schema, topics::RGB_INFO, "cdr", &none)?;
    let rgb_ch = w.add_channel(image_schema, topics::RGB, "cdr", &none)?;
    let depth_info_ch = w.add_channel(info_schema, topics::DEPTH_INFO, "cdr", &none)?;
    let depth_ch = w.add_channel(image_schema, topics::DEPTH, "cdr", &none)?;
    let truth_ch = w.add_channel(truth_schema, topics::TRUTH, "json", &none)?;

    let stamp = Time::from_ns(stamp_ns);
    let t = stamp_ns.max(0) as u64;
    let base_from_optical = scene.layout.base_from_camera;
    let base_from_body = base_from_optical * body_from_optical().inverse();
    let tf = TfMessage {
        transforms: vec![
            transform(BASE_FRAME, CAMERA_FRAME, stamp, &base_from_body),
            transform(CAMERA_FRAME, OPTICAL_FRAME, stamp, &body_from_optical()),
        ],
    };
    let info = camera_info(scene, stamp);
    let (wpx, hpx) = (scene.frame.width_px, scene.frame.height_px);
    let image = |encoding: &str, bytes_per_px: u32, data: Vec<u8>| Image {
        header: Header { stamp, frame_id: OPTICAL_FRAME.into() },
        height: hpx,
        width: wpx,
        encoding: encoding.into(),
        is_bigendian: 0,
        step: bytes_per_px * wpx,
        data,
    };
    let rgb = image("rgb8", 3, scene.rgb.clone());
    let depth = image("16UC1", 2, scene.depth_mm.iter().flat_map(|d| d.to_le_bytes()).collect());
    let truth =
        serde_json::to_vec(&scene.truth).map_err(|e| Error::Encode { what: "ground truth", message: e.to_string() })?;
    let messages: [(u16, Vec<u8>); 6] = [
        (tf_ch, tf.encode()),
        (rgb_info_ch, info.encode()),
        (depth_info_ch, info.encode()),
        (rgb_ch, rgb.encode()),
        (depth_ch, depth.encode()),
        (truth_ch, truth),
    ];
    for (channel_id, data) in messages {
        w.write_to_known_channel(
            &mcap::records::MessageHeader { channel_id, sequence: 0, log_time: t, publish_time: t },
            &data,
        )?;
    }
    w.finish()?;
    Ok(())
}
