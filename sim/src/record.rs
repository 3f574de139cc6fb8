//! The MCAP writer: one log per scene, ROS 2 messages in CDR with `ros2msg` schemas (profile
//! `ros2`, zstd chunks), readable by Foxglove, the Python `mcap-ros2-support` package and
//! [`gazepick_core::io::log`].
//!
//! | topic | type | content |
//! | --- | --- | --- |
//! | `/tf_static` | `tf2_msgs/msg/TFMessage` | `base_link -> xtion_rgb_frame -> xtion_rgb_optical_frame` |
//! | `/xtion/rgb/camera_info` | `sensor_msgs/msg/CameraInfo` | pinhole intrinsics, `plumb_bob` zeros |
//! | `/xtion/rgb/image_raw` | `sensor_msgs/msg/Image` | `rgb8` |
//! | `/xtion/depth/camera_info` | `sensor_msgs/msg/CameraInfo` | the same (depth is registered to RGB) |
//! | `/xtion/depth/image_raw` | `sensor_msgs/msg/Image` | `16UC1` millimetres, 0 = invalid |
//! | `/gazepick/ground_truth` | JSON (`gazepick/SceneTruth`) | [`crate::scene::SceneTruth`] |
//!
//! With a wearer trial ([`write_log`] with [`GlassesLog`]):
//!
//! | topic | type | content |
//! | --- | --- | --- |
//! | `/glasses/scene/camera_info` | `sensor_msgs/msg/CameraInfo` | `rational_polynomial`, 8 coefficients |
//! | `/glasses/scene/image` | `sensor_msgs/msg/CompressedImage` | `jpeg`, one per scene frame (30 Hz) |
//! | `/glasses/gaze` | `gazepick_msgs/msg/Gaze` | one per gaze sample (200 Hz): `x_px`, `y_px`, `worn` |
//! | `/tf` | `tf2_msgs/msg/TFMessage` | `base_link -> glasses_scene_optical_frame` at each frame, or each gaze sample with [`GlassesLog::pose_at_gaze`] (truth) |
//! | `/gazepick/trial` | JSON (`gazepick/Trial`) | [`crate::wearer::Trial`]: target, events, dwell, per-sample truth |

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use gazepick_core::io::ros2::{self, CameraInfo, Header, Image, TfMessage, Time, TransformStamped};
use glam::{DAffine3, DMat3, DQuat, DVec3};

use crate::error::{Error, Result};
use crate::scene::Scene;

pub use crate::names::{topics, GLASSES_FRAME};

/// A wearer trial to log beside the robot scene.
#[derive(Debug, Clone, Copy)]
pub struct GlassesLog<'a> {
    /// The trial (gaze samples, truth, head path).
    pub trial: &'a crate::wearer::Trial,
    /// Rendered frames with their stamps (ns).
    pub frames: &'a [(i64, crate::egocam::EgoFrame)],
    /// JPEG quality 1-100.
    pub jpeg_quality: u8,
    /// The glasses' pose on `/tf` at every gaze sample (a head tracker at the gaze rate, as an
    /// IMU-fused pose would be) instead of at every scene frame.
    pub pose_at_gaze: bool,
}

/// JPEG-encode an RGB8 image.
pub fn jpeg_rgb(width: u32, height: u32, rgb: &[u8], quality: u8) -> Result<Vec<u8>> {
    let (w, h) = (
        u16::try_from(width).map_err(|_| Error::Encode { what: "jpeg", message: format!("width {width} > 65535") })?,
        u16::try_from(height)
            .map_err(|_| Error::Encode { what: "jpeg", message: format!("height {height} > 65535") })?,
    );
    let mut out = Vec::new();
    jpeg_encoder::Encoder::new(&mut out, quality.clamp(1, 100))
        .encode(rgb, w, h, jpeg_encoder::ColorType::Rgb)
        .map_err(|e| Error::Encode { what: "jpeg", message: e.to_string() })?;
    Ok(out)
}

pub use crate::names::{BASE_FRAME, CAMERA_FRAME, OPTICAL_FRAME};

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

const TRIAL_SCHEMA: &str = r#"{
  "$schema": "https://json-schema.org/draft/2020-12/schema",
  "title": "gazepick/Trial",
  "description": "Ground truth of a wearer trial: target, standing point, head path, eye events, dwell, blinks, per-sample truth (docs/FORMATS.md).",
  "type": "object",
  "properties": {
    "profile": { "type": "string" },
    "seed": { "type": "integer" },
    "start_ns": { "type": "integer" },
    "target": { "type": "integer" },
    "target_name": { "type": "string" },
    "dwell_ns": { "type": "array", "items": { "type": "integer" } },
    "events": { "type": "array", "items": { "type": "object" } },
    "truth": { "type": "array", "items": { "type": "object" } }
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

/// The robot camera's static transforms as the log writes them on `/tf_static`: `base_link ->
/// xtion_rgb_frame -> xtion_rgb_optical_frame`.
pub fn robot_tf(scene: &Scene, stamp_ns: i64) -> TfMessage {
    TfMessage { transforms: robot_transforms(scene, stamp_ns).to_vec() }
}

/// [`robot_tf`]'s two transforms: `base_link -> xtion_rgb_frame` (the camera body) and
/// `xtion_rgb_frame -> xtion_rgb_optical_frame`.
fn robot_transforms(scene: &Scene, stamp_ns: i64) -> [TransformStamped; 2] {
    let stamp = Time::from_ns(stamp_ns);
    let base_from_body = scene.layout.base_from_camera * body_from_optical().inverse();
    [
        transform(BASE_FRAME, CAMERA_FRAME, stamp, &base_from_body),
        transform(CAMERA_FRAME, OPTICAL_FRAME, stamp, &body_from_optical()),
    ]
}

/// The glasses' pose at a frame stamp as the log writes it on `/tf`: `base_link ->
/// glasses_scene_optical_frame`.
pub fn glasses_tf(trial: &crate::wearer::Trial, stamp_ns: i64) -> TfMessage {
    let pose = trial.head.base_from_glasses(trial.t_of(stamp_ns));
    TfMessage { transforms: vec![transform(BASE_FRAME, GLASSES_FRAME, Time::from_ns(stamp_ns), &pose)] }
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
    write_log(out, scene, stamp_ns, &[])
}

/// Write one scene and the wearer's trials beside it (none, one, or a session's picks one after
/// the other, each with its own `/gazepick/trial`) as an MCAP log; messages in time order.
pub fn write_log<W: Write + Seek>(out: W, scene: &Scene, stamp_ns: i64, glasses: &[GlassesLog<'_>]) -> Result<()> {
    write_log_with_views(out, scene, stamp_ns, glasses, &[])
}

/// More robot views of the scene after its own ([`crate::views`]): each at its stamp, the
/// camera's pose on `/tf`.
#[derive(Debug, Clone, Copy)]
pub struct RobotView<'a> {
    /// Stamp, ns (after the scene's own and after the previous view's).
    pub stamp_ns: i64,
    /// The view.
    pub view: &'a crate::views::SceneView,
}

/// [`write_log`] with more robot views: with any, the camera's pose `base_link ->
/// xtion_rgb_frame` is on `/tf` at every view's stamp (the scene's own first) instead of on
/// `/tf_static`, as a robot whose head or base moves publishes it.
pub fn write_log_with_views<W: Write + Seek>(
    out: W,
    scene: &Scene,
    stamp_ns: i64,
    glasses: &[GlassesLog<'_>],
    views: &[RobotView<'_>],
) -> Result<()> {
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
    let tf = robot_transforms(scene, stamp_ns);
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
    let mut messages: Vec<(u64, u16, Vec<u8>)> = Vec::new();
    let moving_ch = if views.is_empty() {
        messages.push((t, tf_ch, TfMessage { transforms: tf.to_vec() }.encode()));
        None
    } else {
        // The optical frame stays static under the camera body; the body moves.
        let [body, optical] = &tf;
        messages.push((t, tf_ch, TfMessage { transforms: vec![optical.clone()] }.encode()));
        let ch = w.add_channel(tf_schema, topics::TF, "cdr", &none)?;
        messages.push((t, ch, TfMessage { transforms: vec![body.clone()] }.encode()));
        Some(ch)
    };
    messages.extend([
        (t, rgb_info_ch, info.encode()),
        (t, depth_info_ch, info.encode()),
        (t, rgb_ch, rgb.encode()),
        (t, depth_ch, depth.encode()),
        (t, truth_ch, truth),
    ]);
    for v in views {
        let (stamp, tk) = (Time::from_ns(v.stamp_ns), v.stamp_ns.max(0) as u64);
        let body = v.view.base_from_camera * body_from_optical().inverse();
        let moved = TfMessage { transforms: vec![transform(BASE_FRAME, CAMERA_FRAME, stamp, &body)] };
        let at = |mut i: Image| {
            i.header.stamp = stamp;
            i.encode()
        };
        let mut info = info.clone();
        info.header.stamp = stamp;
        messages.extend([
            (tk, moving_ch.unwrap_or(tf_ch), moved.encode()),
            (tk, rgb_info_ch, info.encode()),
            (tk, depth_info_ch, info.encode()),
            (tk, rgb_ch, at(image("rgb8", 3, v.view.rgb.clone()))),
            (tk, depth_ch, at(image("16UC1", 2, v.view.depth_mm.iter().flat_map(|d| d.to_le_bytes()).collect()))),
        ]);
    }
    if !glasses.is_empty() {
        let jpeg_schema =
            w.add_schema("sensor_msgs/msg/CompressedImage", "ros2msg", ros2::compressed_image_schema().as_bytes())?;
        let gaze_schema = w.add_schema("gazepick_msgs/msg/Gaze", "ros2msg", ros2::gaze_schema().as_bytes())?;
        let trial_schema = w.add_schema("gazepick/Trial", "jsonschema", TRIAL_SCHEMA.as_bytes())?;
        let info_ch = w.add_channel(info_schema, topics::GLASSES_INFO, "cdr", &none)?;
        let image_ch = w.add_channel(jpeg_schema, topics::GLASSES_IMAGE, "cdr", &none)?;
        let gaze_ch = w.add_channel(gaze_schema, topics::GAZE, "cdr", &none)?;
        let pose_ch = match moving_ch {
            Some(ch) => ch,
            None => w.add_channel(tf_schema, topics::TF, "cdr", &none)?,
        };
        let trial_ch = w.add_channel(trial_schema, topics::TRIAL, "json", &none)?;
        for g in glasses {
            let trial = g.trial;
            let tt = trial.start_ns.max(0) as u64;
            let c = &trial.camera;
            let glasses_info = CameraInfo {
                header: Header { stamp: Time::from_ns(trial.start_ns), frame_id: GLASSES_FRAME.into() },
                height: c.height_px,
                width: c.width_px,
                distortion_model: "rational_polynomial".into(),
                d: c.distortion_coefficients(),
                k: [c.fx, 0.0, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0],
                r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
                p: [c.fx, 0.0, c.cx, 0.0, 0.0, c.fy, c.cy, 0.0, 0.0, 0.0, 1.0, 0.0],
                binning_x: 0,
                binning_y: 0,
                roi: ([0; 4], false),
            };
            messages.push((tt, info_ch, glasses_info.encode()));
            let json =
                serde_json::to_vec(trial).map_err(|e| Error::Encode { what: "trial", message: e.to_string() })?;
            messages.push((tt, trial_ch, json));
            for s in &trial.samples {
                if g.pose_at_gaze {
                    messages.push((s.stamp_ns.max(0) as u64, pose_ch, glasses_tf(trial, s.stamp_ns).encode()));
                }
                let gaze = ros2::Gaze {
                    header: Header { stamp: Time::from_ns(s.stamp_ns), frame_id: GLASSES_FRAME.into() },
                    x_px: s.x_px,
                    y_px: s.y_px,
                    worn: s.worn,
                };
                messages.push((s.stamp_ns.max(0) as u64, gaze_ch, gaze.encode()));
            }
            for (stamp, f) in g.frames {
                let st = Time::from_ns(*stamp);
                let jpeg = jpeg_rgb(f.width_px, f.height_px, &f.rgb, g.jpeg_quality)?;
                let msg = ros2::CompressedImage {
                    header: Header { stamp: st, frame_id: GLASSES_FRAME.into() },
                    format: "jpeg".into(),
                    data: jpeg,
                };
                let at = (*stamp).max(0) as u64;
                messages.push((at, image_ch, msg.encode()));
                if !g.pose_at_gaze {
                    messages.push((at, pose_ch, glasses_tf(trial, *stamp).encode()));
                }
            }
        }
    }
    messages.sort_by_key(|m| m.0);
    for (time, channel_id, data) in messages {
        w.write_to_known_channel(
            &mcap::records::MessageHeader { channel_id, sequence: 0, log_time: time, publish_time: time },
            &data,
        )?;
    }
    w.finish()?;
    Ok(())
}

/// A trial as Pupil Labs would export it: measured gaze, scene frame stamps, fixations (the
/// planned ones, at the mean measured gaze over each), blinks and the scene camera.
pub fn pupil_recording(trial: &crate::wearer::Trial) -> gazepick_core::base::gaze::GazeRecording {
    use gazepick_core::base::gaze::{Blink, Fixation, GazeRecording};
    let fixations = trial
        .events
        .iter()
        .filter(|e| e.kind == crate::wearer::EyeEvent::Fixation)
        .enumerate()
        .map(|(i, e)| {
            let inside: Vec<_> = trial
                .samples
                .iter()
                .filter(|s| s.stamp_ns >= e.interval_ns[0] && s.stamp_ns < e.interval_ns[1] && s.x_px.is_finite())
                .collect();
            let n = inside.len().max(1) as f32;
            Fixation {
                id: i as u32 + 1,
                start_ns: e.interval_ns[0],
                end_ns: e.interval_ns[1],
                x_px: inside.iter().map(|s| s.x_px).sum::<f32>() / n,
                y_px: inside.iter().map(|s| s.y_px).sum::<f32>() / n,
            }
        })
        .collect();
    let blinks = trial
        .blinks_ns
        .iter()
        .enumerate()
        .map(|(i, b)| Blink { id: i as u32 + 1, start_ns: b[0], end_ns: b[1] })
        .collect();
    GazeRecording {
        gaze: trial.samples.clone(),
        world_stamps_ns: trial.frame_stamps_ns.clone(),
        fixations,
        blinks,
        camera: Some(trial.camera),
    }
}

/// Write a trial in the Pupil Cloud "Timeseries + Scene Video" layout into `dir`: `gaze.csv`,
/// `world_timestamps.csv`, `fixations.csv`, `blinks.csv`, `scene_camera.json`, `info.json`, the
/// scene frames as `frames/NNNNNN.png` (row `N` of `world_timestamps.csv`) and the trial's truth
/// as `gazepick_trial.json`. `frames` may be empty (timeseries only).
pub fn write_pupil_export(
    dir: &std::path::Path,
    trial: &crate::wearer::Trial,
    frames: &[(i64, crate::egocam::EgoFrame)],
) -> Result<()> {
    let io = |path: &std::path::Path| {
        let path = path.to_path_buf();
        move |error| Error::Io { path, error }
    };
    std::fs::create_dir_all(dir).map_err(io(dir))?;
    let mut rec = pupil_recording(trial);
    // With every n-th frame rendered (`--frame-step`), the world timestamps list the rendered
    // frames only, so the k-th file of frames/ is the k-th timestamp, as in a real export.
    if !frames.is_empty() && frames.len() < rec.world_stamps_ns.len() {
        rec.world_stamps_ns.retain(|t| frames.iter().any(|(s, _)| s == t));
    }
    let id = format!("gazepick-{:016x}", trial.seed);
    for (name, bytes) in gazepick_core::io::pupil::cloud_export_files(&rec, &id) {
        let p = dir.join(name);
        std::fs::write(&p, bytes).map_err(io(&p))?;
    }
    let info = serde_json::json!({
        "recording_id": id,
        "start_time": trial.start_ns,
        "duration": (trial.duration_s * 1e9) as i64,
        "scene_camera": { "width": trial.camera.width_px, "height": trial.camera.height_px, "fps": 30 },
        "glasses": trial.profile.name(),
        "gaze_frequency": trial.samples.len().saturating_sub(1) as f64 / trial.duration_s.max(1e-9),
        // No offset correction was applied: the simulated calibration offset is in the gaze.
        "gaze_offset": [0.0, 0.0],
        "generator": concat!("gazepick-sim ", env!("CARGO_PKG_VERSION")),
    });
    let p = dir.join("info.json");
    std::fs::write(&p, serde_json::to_vec_pretty(&info).unwrap_or_default()).map_err(io(&p))?;
    let p = dir.join("gazepick_trial.json");
    let json = serde_json::to_vec(trial).map_err(|e| Error::Encode { what: "trial", message: e.to_string() })?;
    std::fs::write(&p, json).map_err(io(&p))?;
    if !frames.is_empty() {
        let fdir = dir.join("frames");
        std::fs::create_dir_all(&fdir).map_err(io(&fdir))?;
        for (stamp, f) in frames {
            let Some(i) = trial.frame_stamps_ns.iter().position(|s| s == stamp) else { continue };
            let p = fdir.join(format!("{i:06}.png"));
            std::fs::write(&p, crate::preview::png_rgb(f.width_px, f.height_px, &f.rgb)?).map_err(io(&p))?;
        }
    }
    Ok(())
}
