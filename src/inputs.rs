//! The inputs `gazepick estimate` and `bench` take: a PCD, a depth PNG with its camera info, or a
//! robot log (streamed to the one frame used), each moved by `--pose` when given.

use std::path::Path;

use anyhow::{bail, Context, Result};
use gazepick_core::base::camera::CameraModel;
use gazepick_core::base::cloud::{cloud_from_depth, DepthImage, PointCloud};
use gazepick_core::base::file::{read_capped, MAX_IMAGE_BYTES, MAX_PCD_BYTES, MAX_TEXT_BYTES};
use gazepick_core::io::pcd::read_pcd;
use glam::DAffine3;

/// A small input file (a pose, a camera info), capped at [`MAX_TEXT_BYTES`].
fn read(path: &Path) -> Result<Vec<u8>> {
    Ok(read_capped(path, MAX_TEXT_BYTES, "small input file")?)
}

#[derive(serde::Deserialize)]
struct PoseFile {
    translation_m: [f64; 3],
    rotation_xyzw: [f64; 4],
}

fn load_pose(path: &Path) -> Result<DAffine3> {
    let p: PoseFile =
        serde_json::from_slice(&read(path)?).with_context(|| format!("parsing pose {}", path.display()))?;
    // The rule TF messages follow too.
    gazepick_core::base::linalg::rigid_from_parts(p.translation_m, p.rotation_xyzw)
        .map_err(|why| anyhow::anyhow!("{}: {why}", path.display()))
}

/// ROS camera calibration YAML (camera_calibration_parsers: `image_width`, `camera_matrix.data`,
/// `distortion_coefficients.data`, ...).
#[derive(serde::Deserialize)]
struct CalibrationYaml {
    image_width: u32,
    image_height: u32,
    #[serde(default)]
    distortion_model: String,
    camera_matrix: YamlMatrix,
    distortion_coefficients: Option<YamlMatrix>,
}

#[derive(serde::Deserialize)]
struct YamlMatrix {
    data: Vec<f64>,
}

/// A camera from `--camera-info`: CameraInfo as JSON, or as YAML (a ROS calibration file or a
/// `ros2 topic echo --once .../camera_info` dump).
pub fn load_camera_info(path: &Path) -> Result<CameraModel> {
    let bytes = read(path)?;
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    let ctx = || format!("reading camera info {}", path.display());
    if ext != "yaml" && ext != "yml" {
        return CameraModel::from_camera_info_json(&bytes).with_context(ctx);
    }
    let info = if let Ok(cal) = serde_yaml_ng::from_slice::<CalibrationYaml>(&bytes) {
        let k: [f64; 9] = cal.camera_matrix.data.as_slice().try_into().map_err(|_| {
            anyhow::anyhow!(
                "{}: camera_matrix.data has {} values, expected 9",
                path.display(),
                cal.camera_matrix.data.len()
            )
        })?;
        gazepick_core::base::camera::CameraInfo {
            width: cal.image_width,
            height: cal.image_height,
            distortion_model: cal.distortion_model,
            d: cal.distortion_coefficients.map(|m| m.data).unwrap_or_default(),
            k,
        }
    } else {
        serde_yaml_ng::from_slice::<gazepick_core::base::camera::CameraInfo>(&bytes)
            .with_context(|| format!("{}: neither a ROS calibration file nor a CameraInfo message", path.display()))?
    };
    CameraModel::from_camera_info(&info).with_context(ctx)
}

/// Which frame of an MCAP log to use.
#[derive(Debug, Default)]
pub struct LogSelect {
    /// The frame nearest this many seconds after the first (else the first with TF).
    pub at_s: Option<f64>,
    /// The depth topic (else found).
    pub depth_topic: Option<String>,
    /// The robot frame results are in.
    pub base_frame: String,
}

/// The robot frame of an MCAP log as a cloud in the base frame (or `pose`'s frame), and the name
/// of that frame.
fn cloud_from_log(input: &Path, pose: Option<DAffine3>, sel: &LogSelect) -> Result<(PointCloud, String)> {
    let opts = gazepick_core::io::log::LogOptions {
        depth_topic: sel.depth_topic.clone(),
        base_frame: sel.base_frame.clone(),
        ..Default::default()
    };
    let (frame, first, stream) = pick_log_frame(input, opts, sel.at_s)?;
    for w in gazepick_core::pipeline::tf_warnings(stream.tf(), &input.display().to_string()) {
        eprintln!("warning: {w}");
    }
    let base_frame = stream.base_frame();
    let (base_from_camera, name) = match (pose, frame.base_from_camera) {
        (Some(p), _) => (p, POSE_FRAME.to_string()),
        (None, Some(t)) => (t, base_frame.clone()),
        (None, None) => {
            eprintln!(
                "warning: {}: no TF from {:?} to {:?} at {:.3} s (TF frames: {:?}); the output is in the camera frame",
                input.display(),
                frame.frame_id,
                base_frame,
                (frame.stamp_ns - first) as f64 * 1e-9,
                stream.tf().frames()
            );
            (DAffine3::IDENTITY, frame.frame_id.clone())
        }
    };
    let cloud = cloud_from_depth(&frame.depth, &frame.camera, &base_from_camera)
        .with_context(|| format!("{} at {} ns on {}", input.display(), frame.stamp_ns, frame.topic))?;
    Ok((cloud, name))
}

/// The robot frame `estimate` would use of the log at `input` (Tiago's topics), at `at_s` when
/// given.
pub fn log_frame(input: &Path, at_s: Option<f64>) -> Result<gazepick_core::io::log::RobotFrame> {
    Ok(pick_log_frame(input, gazepick_core::io::log::LogOptions::default(), at_s)?.0)
}

/// The robot frame of the log at `input` that `estimate` uses, read as a stream that stops once
/// it is found: with `at_s`, the frame nearest to that many seconds after the first; else the
/// first with TF to the base frame, or the first of all. Only the frames that could be the
/// answer are decoded. Also the first frame's stamp and the stream (its TF and base frame).
fn pick_log_frame(
    input: &Path,
    opts: gazepick_core::io::log::LogOptions,
    at_s: Option<f64>,
) -> Result<(gazepick_core::io::log::RobotFrame, i64, gazepick_core::io::log::RobotStream)> {
    use gazepick_core::io::log::{stream_robot_frames, RobotFrame};
    use gazepick_core::io::mcapread::Flow;
    if let Some(at) = at_s.filter(|a| !a.is_finite()) {
        bail!("--at {at}: not a time");
    }
    let first: std::cell::Cell<Option<i64>> = std::cell::Cell::new(None);
    let (mut chosen, mut fallback): (Option<RobotFrame>, Option<RobotFrame>) = (None, None);
    // `--at`: the frame nearest the time asked for. Stamps rise; a frame before it is a
    // candidate unless the next one (when the stream already knows it) is nearer, and the first
    // frame at or after it ends the search (it or the last candidate, whichever is nearer).
    let want = |first: i64, at: f64| first.saturating_add((at * 1e9).round() as i64);
    let first_seen = |stamp: i64| first.set(Some(first.get().unwrap_or(stamp)));
    let mut done = false;
    let mut keep = |stamp: i64, next: Option<i64>| {
        let first = first.get().unwrap_or(stamp);
        first_seen(first);
        match at_s {
            Some(_) if done => false,
            Some(at) => {
                let want = want(first, at);
                done = stamp >= want;
                done || next.is_none_or(|n| (stamp - want).unsigned_abs() < (n - want).unsigned_abs())
            }
            None => true,
        }
    };
    let mut take = |f: RobotFrame| {
        if let Some(at) = at_s {
            let want = want(first.get().unwrap_or(f.stamp_ns), at);
            let off = |f: &RobotFrame| (f.stamp_ns - want).unsigned_abs();
            let reached = f.stamp_ns >= want;
            if chosen.as_ref().is_none_or(|c| off(&f) < off(c)) {
                chosen = Some(f);
            }
            return Ok(if reached { Flow::Stop } else { Flow::Go });
        }
        if f.base_from_camera.is_some() {
            chosen = Some(f);
            return Ok(Flow::Stop);
        }
        fallback.get_or_insert(f);
        Ok(Flow::Go)
    };
    let source = gazepick_core::io::messages::open_log(input)?;
    let stream = stream_robot_frames(source, &opts, &mut keep, &mut take)
        .with_context(|| format!("reading {}", input.display()))?;
    let frame = chosen.or(fallback).with_context(|| format!("{}: no depth frame", input.display()))?;
    let first = first.get().unwrap_or(frame.stamp_ns);
    Ok((frame, first, stream))
}

/// The frame name reported for results moved by `--pose`.
const POSE_FRAME: &str = "--pose";

/// The input as a cloud, and the name of the frame it is in: the log's base frame (or the
/// camera's without TF), `pcd` (the file's own frame) or `camera` (a depth PNG), `--pose` when
/// moved by `--pose`.
pub fn load_cloud(
    input: &Path,
    camera_info: Option<&Path>,
    pose: Option<&Path>,
    log: &LogSelect,
) -> Result<(PointCloud, String)> {
    let ext = input.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    let pose = pose.map(load_pose).transpose()?;
    let named = |own: &str| if pose.is_some() { POSE_FRAME.to_string() } else { own.to_string() };
    match ext.as_str() {
        _ if is_log(input) => cloud_from_log(input, pose, log),
        "pcd" => {
            let mut cloud = read_pcd(&read_capped(input, MAX_PCD_BYTES, "PCD")?)
                .with_context(|| format!("reading PCD {}", input.display()))?;
            if let Some(t) = pose {
                let t32 = glam::Affine3A::from_mat3_translation(t.matrix3.as_mat3(), t.translation.as_vec3());
                for p in &mut cloud.points {
                    *p = t32.transform_point3(*p);
                }
                cloud.sensor_origin = t32.transform_point3(cloud.sensor_origin);
            }
            Ok((cloud, named("pcd")))
        }
        "png" => {
            let info = camera_info.context("a depth PNG needs --camera-info")?;
            let cam = load_camera_info(info)?;
            let depth = DepthImage::from_png_mm(&read_capped(input, MAX_IMAGE_BYTES, "depth PNG")?)
                .with_context(|| format!("reading depth PNG {}", input.display()))?;
            let cloud = cloud_from_depth(&depth, &cam, &pose.unwrap_or(DAffine3::IDENTITY))
                .with_context(|| format!("{} with {}", input.display(), info.display()))?;
            Ok((cloud, named("camera")))
        }
        other => bail!(
            "{}: unsupported input type {other:?} (expected .pcd, .png, a log: .mcap, .bag, .db3, or a rosbag2 folder)",
            input.display()
        ),
    }
}

/// Whether `path` names a log: an `.mcap`, a ROS 1 `.bag`, a rosbag2 `.db3`, or a rosbag2 folder
/// (its `metadata.yaml`, or `.db3` files). What it holds is then told by its first bytes.
pub fn is_log(path: &Path) -> bool {
    if path.is_dir() {
        return gazepick_core::io::messages::is_rosbag2_folder(path);
    }
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    matches!(ext.as_str(), "mcap" | "bag" | "db3")
}
