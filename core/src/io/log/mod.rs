//! Robot logs in MCAP (ROS 1 bags converted with `mcap convert`, or ROS 2): depth, RGB, camera
//! info and TF, as robot frames.
//!
//! Messages are decoded from the schemas embedded in the log ([`crate::io::rosmsg`]): `ros1msg` +
//! `ros1` and `ros2msg` + `cdr`, so ROS 1 upper-case `K`/`D` and ROS 2 `k`/`d` both work. Reads
//! bytes, not files, so it runs in the browser too (compressed chunks need the `native` feature's
//! zstd / lz4). The depth topic is the one named in [`LogOptions`], else Tiago's
//! (`/xtion/depth_registered/image_raw`, then `/xtion/depth/image_raw`), else the first topic
//! with depth encodings (`16UC1`, `32FC1`); each depth image is paired with the camera info beside
//! its topic (the latest at or before it, else the first) and the RGB image nearest in time
//! (`sensor_msgs/Image` or `CompressedImage` jpeg/png). Depth need not be registered to RGB: its
//! own camera info and frame are used. `base_from_camera` comes from a [`TfBuffer`] of `/tf` and
//! `/tf_static` at the depth image's stamp. Chunk CRCs are checked, so a corrupt chunk is an error
//! rather than wrong pixels.

use glam::DAffine3;

use crate::base::camera::CameraModel;
use crate::base::cloud::{DepthData, DepthImage};
use crate::error::Error;
use crate::io::mcapread::MAX_RECORD_BYTES;
use crate::io::messages::{for_each_message, stream_messages, Flow, MessageSource};
use crate::io::ros2::{Header, Image, Time};
use crate::io::rosmsg::Value;
use crate::Result;

mod decode;
mod glasses;
mod ours;
mod robot;
mod tf;

pub use decode::{
    camera_info_from_value, depth_from_image, image_from_compressed, image_from_value, rgb8_from_image,
    rgb_from_compressed, transforms_from_value, Transform,
};
pub use glasses::{read_glasses_log, GlassesFrame, GlassesLog, GlassesOptions, GlassesStream, GLASSES_IMAGE_TOPICS};
pub use ours::{camera_info_from_cdr, compressed_image_from_cdr, gaze_from_cdr, image_from_cdr, tf_message_from_cdr};
pub use robot::{RobotStream, HOLD_NS, TF_CACHE_NS};

pub use tf::{TfBuffer, TF_EXTRAPOLATION_NS};

/// Which topics and frames to use; `None` = find by schema.
#[derive(Debug, Clone)]
pub struct LogOptions {
    /// Depth image topic.
    pub depth_topic: Option<String>,
    /// RGB image topic (`sensor_msgs/Image` or `CompressedImage`).
    pub rgb_topic: Option<String>,
    /// Camera info of the depth image (default: `camera_info` beside the depth topic).
    pub camera_info_topic: Option<String>,
    /// The robot frame that clouds are expressed in.
    pub base_frame: String,
    /// Most frames to read (the log may hold more).
    pub max_frames: usize,
    /// Longest MCAP record read, bytes (untrusted input: the cap on any one allocation).
    pub record_length_limit: usize,
    /// How far the newest stamp must move past a depth image (and, in a run, a gaze sample)
    /// before it is used, ns: how much out of order topics may interleave. [`HOLD_NS`] for logs;
    /// a live node, whose messages arrive in time order, holds far less (its latency).
    pub hold_ns: i64,
    /// How far the newest stamp must move past a gaze sample (and the data a trigger's answer
    /// reads) before a run uses it, ns: [`HOLD_NS`] for logs; a live node whose messages come
    /// in time order needs none, and it is most of the latency it adds.
    pub gaze_hold_ns: i64,
}

impl Default for LogOptions {
    fn default() -> Self {
        Self {
            depth_topic: None,
            rgb_topic: None,
            camera_info_topic: None,
            base_frame: "base_link".into(),
            max_frames: 100_000,
            record_length_limit: MAX_RECORD_BYTES,
            hold_ns: HOLD_NS,
            gaze_hold_ns: HOLD_NS,
        }
    }
}

/// One depth frame with everything needed to turn it into a cloud in the robot frame.
#[derive(Debug, Clone)]
pub struct RobotFrame {
    /// Stamp of the depth image, ns.
    pub stamp_ns: i64,
    /// The depth image.
    pub depth: DepthImage,
    /// Its camera.
    pub camera: CameraModel,
    /// The depth image's frame id.
    pub frame_id: String,
    /// `base_from_camera`, when TF connects the frames.
    pub base_from_camera: Option<DAffine3>,
    /// The RGB image nearest in time, if any (compressed ones decoded to `rgb8`).
    pub rgb: Option<Image>,
    /// The RGB camera, from the camera info beside the RGB topic (`None` without one: then the
    /// RGB is taken as registered to the depth when the sizes agree).
    pub rgb_camera: Option<CameraModel>,
    /// `base_from_rgb_camera` at the RGB image's stamp, when TF connects its frame.
    pub base_from_rgb: Option<DAffine3>,
    /// The depth topic.
    pub topic: String,
}

impl RobotFrame {
    /// A robot frame from an organized point cloud (a PCD saved from an RGB-D camera, in its
    /// optical frame): depth from the points' z, the pinhole intrinsics fitted to the points
    /// (`x = (u - cx) z / fx` per pixel, least squares), colour from the cloud's colours or, without
    /// them, grey shading from depth. No TF: estimates come out in the camera frame.
    /// `input` names the file in errors. Errors on an unorganized cloud, on fewer than 100 valid
    /// points, and when the points do not fit one pinhole camera (RMS residual over 0.5 px).
    pub fn from_organized_cloud(cloud: &crate::base::cloud::PointCloud, input: &str) -> Result<Self> {
        let err = |message: String| Error::Run { input: input.to_string(), message };
        let (w, h) = (cloud.width, cloud.height);
        if h < 2 || w < 2 || (w as usize) * (h as usize) != cloud.points.len() {
            return Err(err(format!(
                "an unorganized cloud ({} points, WIDTH {w}, HEIGHT {h}): no image to draw or crop; `gazepick estimate` runs on it",
                cloud.points.len()
            )));
        }
        // Per axis: pixel = f * (coordinate / z) + c, fitted over the valid points.
        let mut sums = [[0.0f64; 5]; 2]; // n, sum a, sum a^2, sum p, sum a*p
        let valid = |p: glam::Vec3| p.is_finite() && p.z > 0.0;
        for (i, p) in cloud.points.iter().enumerate() {
            let p = *p - cloud.sensor_origin;
            if !valid(p) {
                continue;
            }
            let (u, v) = ((i % w as usize) as f64, (i / w as usize) as f64);
            for (s, (a, px)) in sums.iter_mut().zip([(f64::from(p.x / p.z), u), (f64::from(p.y / p.z), v)]) {
                s[0] += 1.0;
                s[1] += a;
                s[2] += a * a;
                s[3] += px;
                s[4] += a * px;
            }
        }
        let n = sums[0][0];
        if n < 100.0 {
            return Err(err(format!("{n} valid points of {}: too few to fit a camera", cloud.points.len())));
        }
        let fit = |s: &[f64; 5]| {
            let det = s[0] * s[2] - s[1] * s[1];
            let f = (s[0] * s[4] - s[1] * s[3]) / det;
            (f, (s[3] - f * s[1]) / s[0])
        };
        let ((fx, cx), (fy, cy)) = (fit(&sums[0]), fit(&sums[1]));
        let mut sq = 0.0;
        for (i, p) in cloud.points.iter().enumerate() {
            let p = *p - cloud.sensor_origin;
            if valid(p) {
                let (u, v) = ((i % w as usize) as f64, (i / w as usize) as f64);
                let du = fx * f64::from(p.x / p.z) + cx - u;
                let dv = fy * f64::from(p.y / p.z) + cy - v;
                sq += du * du + dv * dv;
            }
        }
        let rms = (sq / n).sqrt();
        if !(rms <= 0.5 && fx.is_finite() && fy.is_finite() && fx > 0.0 && fy > 0.0) {
            return Err(err(format!(
                "the points are not one pinhole image in the camera frame (fitted fx {fx:.1}, fy {fy:.1}, cx {cx:.1}, cy {cy:.1}; RMS residual {rms:.2} px, at most 0.5)"
            )));
        }
        let camera = CameraModel::pinhole(w, h, fx, fy, cx, cy)?;
        let z: Vec<f32> = cloud
            .points
            .iter()
            .map(|p| {
                let p = *p - cloud.sensor_origin;
                if valid(p) {
                    p.z
                } else {
                    0.0
                }
            })
            .collect();
        let rgb: Vec<u8> = match &cloud.colors {
            Some(c) => c.iter().flatten().copied().collect(),
            None => {
                let (lo, hi) =
                    z.iter().filter(|&&z| z > 0.0).fold((f32::MAX, 0.0f32), |(l, h), &z| (l.min(z), h.max(z)));
                let span = (hi - lo).max(1e-3);
                z.iter()
                    .flat_map(|&z| {
                        let g = if z > 0.0 { (230.0 - 180.0 * (z - lo) / span) as u8 } else { 0 };
                        [g, g, g]
                    })
                    .collect()
            }
        };
        let frame_id = "pcd_camera".to_string();
        let header = Header { stamp: Time::default(), frame_id: frame_id.clone() };
        let rgb =
            Image { header, height: h, width: w, encoding: "rgb8".into(), is_bigendian: 0, step: 3 * w, data: rgb };
        Ok(Self {
            stamp_ns: 0,
            depth: DepthImage::new(w, h, DepthData::Metres(z))?,
            camera,
            frame_id,
            base_from_camera: None,
            rgb: Some(rgb),
            rgb_camera: None,
            base_from_rgb: None,
            topic: input.to_string(),
        })
    }
}

/// A channel of the log.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    /// Topic.
    pub topic: String,
    /// Schema name (`sensor_msgs/msg/Image`).
    pub schema: String,
    /// Message encoding (`cdr`, `json`).
    pub encoding: String,
    /// Messages on it.
    pub messages: u64,
}

/// What [`read_robot_log`] found.
#[derive(Debug, Clone)]
pub struct RobotLog {
    /// Depth frames, in log order.
    pub frames: Vec<RobotFrame>,
    /// All topics, sorted by name.
    pub topics: Vec<TopicInfo>,
    /// Every transform of `/tf` and `/tf_static`.
    pub tf: TfBuffer,
    /// The robot frame the frames' poses are in: [`LogOptions::base_frame`] when TF knows it,
    /// else as [`TfBuffer::base_frame`] finds it.
    pub base_frame: String,
}

/// Read robot frames from MCAP bytes (ROS 1 or ROS 2 messages, decoded from the log's own
/// schemas): [`stream_robot_frames`] with every frame kept and collected. Errors name the topic
/// and what is wrong; a log without depth images is an error, not an empty result.
pub fn read_robot_log(bytes: &[u8], opts: &LogOptions) -> Result<RobotLog> {
    let mut frames = Vec::new();
    let stream = stream_robot_frames(bytes, opts, &mut |_, _| true, &mut |f| {
        frames.push(f);
        Ok(Flow::Go)
    })?;
    Ok(stream.into_log(frames))
}

/// Read the robot side of the log from `source` (MCAP, ROS 1 bag, rosbag2: [`crate::io::messages`]) in one pass ([`RobotStream`]): each depth
/// frame offered to `keep(stamp, next_stamp)` when due, and the kept ones, converted, handed to
/// `on_frame` (which may stop the reading). Memory holds the stream's window and what
/// `on_frame` keeps. Returns the stream (its TF, topics and base frame).
pub fn stream_robot_frames(
    source: impl MessageSource,
    opts: &LogOptions,
    keep: &mut dyn FnMut(i64, Option<i64>) -> bool,
    on_frame: &mut dyn FnMut(RobotFrame) -> Result<Flow>,
) -> Result<RobotStream> {
    let mut stream = RobotStream::new(opts.clone());
    let mut newest = None;
    let mut flow = Flow::Go;
    stream_messages(source, opts.record_length_limit, |msg| {
        let stamp = stream.push(&msg)?;
        if stamp > newest {
            newest = stamp;
            for f in stream.ready(stamp.unwrap_or(i64::MIN), keep)? {
                if flow == Flow::Go {
                    flow = on_frame(f)?;
                }
            }
        }
        Ok(flow)
    })?;
    if flow == Flow::Go {
        for f in stream.finish(keep)? {
            if flow == Flow::Go {
                flow = on_frame(f)?;
            }
        }
    }
    Ok(stream)
}

/// Tiago's depth topics, tried in this order when none is named.
pub const TIAGO_DEPTH_TOPICS: [&str; 3] =
    ["/xtion/depth_registered/image_raw", "/xtion/depth/image_raw", "/xtion/depth_registered/image"];

fn normalise_name(name: &str) -> String {
    let parts: Vec<&str> = name.split('/').collect();
    match parts.as_slice() {
        [pkg, "msg", ty] => format!("{pkg}/{ty}"),
        _ => name.to_string(),
    }
}

/// The raw payloads of every message on `topic`, in log order (e.g. a JSON ground-truth topic).
pub fn messages_on(bytes: &[u8], topic: &str) -> Result<Vec<Vec<u8>>> {
    let mut out = Vec::new();
    for_each_message(bytes, MAX_RECORD_BYTES, |m| {
        if m.channel.topic == topic {
            out.push(m.data.to_vec());
        }
        Ok(())
    })?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    #[test]
    fn organized_clouds_become_frames_and_others_are_refused() {
        use crate::base::cloud::PointCloud;
        use glam::Vec3;
        let (w, h, f, c) = (40u32, 30u32, 60.0f32, [19.5f32, 14.5]);
        let pixel = |u: u32, v: u32, z: f32| Vec3::new((u as f32 - c[0]) * z / f, (v as f32 - c[1]) * z / f, z);
        let mut points: Vec<Vec3> =
            (0..h).flat_map(|v| (0..w).map(move |u| pixel(u, v, 1.0 + 0.01 * u as f32))).collect();
        points[5] = Vec3::NAN;
        let cloud = PointCloud { points: points.clone(), colors: None, width: w, height: h, sensor_origin: Vec3::ZERO };
        let frame = RobotFrame::from_organized_cloud(&cloud, "t.pcd").expect("frame");
        assert!((frame.camera.fx - 60.0).abs() < 1e-3 && (frame.camera.cy - 14.5).abs() < 1e-3, "{:?}", frame.camera);
        assert_eq!(frame.depth.depth_m(5), None);
        assert!((frame.depth.depth_m(7).expect("valid") - 1.07).abs() < 1e-6);
        // Grey shading from depth without colours: near bright.
        let rgb = &frame.rgb.as_ref().expect("rgb").data;
        assert!(rgb[0] > rgb[3 * 39] && rgb[3 * 5] == 0);

        let err = |c: &PointCloud| RobotFrame::from_organized_cloud(c, "t.pcd").expect_err("refused").to_string();
        let flat = PointCloud::unorganized(points.clone(), Vec3::ZERO);
        assert!(err(&flat).contains("unorganized"), "{}", err(&flat));
        let mut shuffled = cloud.clone();
        shuffled.points.reverse();
        assert!(err(&shuffled).contains("pinhole"), "{}", err(&shuffled));
        let empty = PointCloud { points: vec![Vec3::NAN; (w * h) as usize], ..cloud.clone() };
        assert!(err(&empty).contains("too few"), "{}", err(&empty));
        assert!(err(&empty).contains("t.pcd"));
    }

    #[test]
    fn colour_encodings_become_rgb8() {
        let img = |enc: &str, step: u32, data: Vec<u8>| Image {
            header: Header::default(),
            height: 1,
            width: 2,
            encoding: enc.into(),
            is_bigendian: 0,
            step,
            data,
        };
        let rgb = rgb8_from_image(&img("bgr8", 7, vec![1, 2, 3, 4, 5, 6, 99]), "t").expect("bgr8");
        assert_eq!(rgb.data, [3, 2, 1, 6, 5, 4]);
        assert_eq!(rgb8_from_image(&img("mono8", 2, vec![7, 8]), "t").expect("mono8").data, [7, 7, 7, 8, 8, 8]);
        assert_eq!(rgb8_from_image(&img("rgba8", 8, (1..=8).collect()), "t").expect("rgba8").data, [1, 2, 3, 5, 6, 7]);
        assert!(rgb8_from_image(&img("bgr8", 6, vec![1, 2, 3]), "t").is_err());
        assert!(rgb8_from_image(&img("yuv422", 4, vec![0; 4]), "t").is_err());
    }

    #[test]
    fn tf_buffer_interpolates_and_chains() {
        let mut tf = TfBuffer::default();
        let at = |x: f64| DAffine3::from_translation(DVec3::new(x, 0.0, 0.0));
        tf.insert("base", "head", 0, at(0.0), false);
        tf.insert("base", "head", 1_000, at(1.0), false);
        tf.insert("head", "cam", 0, at(0.5), true);
        let t = tf.lookup("base", "cam", 250).expect("chain");
        assert!((t.translation.x - 0.75).abs() < 1e-12, "{t:?}");
        assert!(tf.lookup("base", "cam", 2_000_000_000).is_none(), "beyond the extrapolation limit");
        assert!(tf.lookup("map", "cam", 0).is_none());
        assert_eq!(tf.frames(), ["base", "cam", "head"]);
    }
}
