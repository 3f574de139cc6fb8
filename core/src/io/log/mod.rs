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

use std::collections::BTreeMap;

use glam::DAffine3;

use crate::base::camera::CameraModel;
use crate::base::cloud::{DepthData, DepthImage};
use crate::error::Error;
use crate::io::mcapread::{for_each_message, MAX_RECORD_BYTES};
use crate::io::ros2::{Header, Image, Time};
use crate::io::rosmsg::Value;
use crate::Result;

mod decode;
mod glasses;
mod ours;
mod tf;

use decode::*;
pub use decode::{
    camera_info_from_value, depth_from_image, image_from_compressed, image_from_value, rgb8_from_image,
    rgb_from_compressed, transforms_from_value, Transform,
};
pub use glasses::{read_glasses_log, GlassesFrame, GlassesLog, GlassesOptions, GLASSES_IMAGE_TOPICS};
pub use ours::{camera_info_from_cdr, compressed_image_from_cdr, gaze_from_cdr, image_from_cdr, tf_message_from_cdr};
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
/// schemas). Errors name the topic and what is wrong; a log without depth images is an error,
/// not an empty result.
pub fn read_robot_log(bytes: &[u8], opts: &LogOptions) -> Result<RobotLog> {
    let mut seen = Collected::default();
    let mut schemas = Schemas::default();
    for_each_message(bytes, opts.record_length_limit, |msg| seen.add(&msg, &mut schemas, opts))?;
    let Collected { topics, mut depth_msgs, mut rgb_msgs, infos, tf } = seen;
    let topics: Vec<TopicInfo> = topics.into_values().collect();
    // The depth topic: as asked, else Tiago's registered depth, else the first depth topic.
    let depth_topic = match &opts.depth_topic {
        Some(t) => depth_msgs.contains_key(t).then(|| t.clone()),
        None => TIAGO_DEPTH_TOPICS
            .iter()
            .map(|t| t.to_string())
            .find(|t| depth_msgs.contains_key(t))
            .or_else(|| depth_msgs.keys().next().cloned()),
    };
    let Some(depth_topic) = depth_topic else {
        let seen = topics.iter().map(|t| format!("{} ({})", t.topic, t.schema)).collect::<Vec<_>>().join(", ");
        return Err(Error::Log {
            topic: opts.depth_topic.clone().unwrap_or_else(|| "-".into()),
            message: format!("no depth images; topics: [{seen}]"),
        });
    };
    let rgb_topic = match &opts.rgb_topic {
        Some(t) => t.clone(),
        None => ["/xtion/rgb/image_raw", "/xtion/rgb/image_rect_color"]
            .iter()
            .map(|t| t.to_string())
            .find(|t| rgb_msgs.contains_key(t))
            .or_else(|| rgb_msgs.keys().find(|t| !t.contains("glasses")).cloned())
            .unwrap_or_default(),
    };
    let base_frame = tf.base_frame(&opts.base_frame);
    let pairing = Pairing {
        base_frame,
        rgb: rgb_msgs.remove(&rgb_topic).unwrap_or_default(),
        // camera_info beside the image topic: /ns/depth/image_raw -> /ns/depth/camera_info.
        info_topic: match &opts.camera_info_topic {
            Some(t) => t.clone(),
            None => depth_topic.rsplit_once('/').map(|(ns, _)| format!("{ns}/camera_info")).unwrap_or_default(),
        },
        rgb_info_topic: {
            let base = rgb_topic.strip_suffix("/compressed").unwrap_or(&rgb_topic);
            base.rsplit_once('/').map(|(ns, _)| format!("{ns}/camera_info")).unwrap_or_default()
        },
        depth_topic,
        rgb_topic,
        infos,
        tf,
    };
    let frames = (depth_msgs.remove(&pairing.depth_topic).unwrap_or_default().into_iter())
        .map(|img| pairing.frame(img, opts))
        .collect::<Result<Vec<_>>>()?;
    Ok(RobotLog { frames, topics, tf: pairing.tf, base_frame: pairing.base_frame })
}

/// What one pass over the log keeps: every topic's count, the depth and colour images (colour
/// still compressed), the camera infos and the transforms.
#[derive(Default)]
struct Collected {
    topics: BTreeMap<String, TopicInfo>,
    depth_msgs: BTreeMap<String, Vec<Image>>,
    // Compressed images stay compressed until one is paired with a depth frame: a log with a
    // glasses video holds hundreds of them.
    rgb_msgs: BTreeMap<String, Vec<RgbMsg>>,
    infos: BTreeMap<String, Vec<(Header, crate::base::camera::CameraInfo)>>,
    tf: TfBuffer,
}

impl Collected {
    /// Count `msg` and keep it when it is an image, camera info or transform.
    fn add(&mut self, msg: &crate::io::mcapread::Message<'_>, schemas: &mut Schemas, opts: &LogOptions) -> Result<()> {
        let ch = msg.channel;
        let schema_name = ch.schema_name.clone();
        let entry = self.topics.entry(ch.topic.clone()).or_insert_with(|| TopicInfo {
            topic: ch.topic.clone(),
            schema: schema_name.clone(),
            encoding: ch.message_encoding.clone(),
            messages: 0,
        });
        entry.messages += 1;
        let topic = ch.topic.as_str();
        let wanted = matches!(normalise_name(&schema_name).as_str(), IMAGE | COMPRESSED | CAMERA_INFO | TF_MESSAGE);
        if !wanted {
            return Ok(());
        }
        let Some((schema, wire)) = schemas.of(ch)? else {
            return Err(Error::Log {
                topic: topic.into(),
                message: format!(
                    "{schema_name} in message encoding {:?} with schema encoding {:?}: only ros1/ros1msg and cdr/ros2msg are read",
                    ch.message_encoding,
                    ch.schema_encoding
                ),
            });
        };
        let v =
            schema.decode(msg.data, *wire).map_err(|e| Error::Log { topic: topic.into(), message: e.to_string() })?;
        let rgb_wanted = opts.rgb_topic.as_deref().is_none_or(|t| t == topic);
        match schema.name.as_str() {
            IMAGE => {
                let img = image_from_value(&v, topic)?;
                let is_depth = match &opts.depth_topic {
                    Some(t) => t == topic,
                    None => matches!(img.encoding.as_str(), "16UC1" | "32FC1" | "mono16"),
                };
                if is_depth {
                    let list = self.depth_msgs.entry(topic.to_string()).or_default();
                    if list.len() < opts.max_frames {
                        list.push(img);
                    }
                } else if rgb_wanted && matches!(img.encoding.as_str(), "rgb8" | "bgr8" | "rgba8" | "bgra8" | "mono8") {
                    let raw = RgbMsg::Raw(rgb8_from_image(&img, topic)?);
                    self.rgb_msgs.entry(topic.to_string()).or_default().push(raw);
                }
            }
            COMPRESSED if rgb_wanted => {
                self.rgb_msgs.entry(topic.to_string()).or_default().push(RgbMsg::Compressed(v));
            }
            CAMERA_INFO => self.infos.entry(topic.to_string()).or_default().push(camera_info_from_value(&v, topic)?),
            TF_MESSAGE => {
                let is_static = topic.ends_with("tf_static");
                for t in transforms_from_value(&v, topic)? {
                    match &t.parent_from_child {
                        Ok(a) => self.tf.insert(&t.parent, &t.child, t.stamp_ns, *a, is_static),
                        Err(why) => self.tf.reject(&t.parent, &t.child, t.stamp_ns, why),
                    }
                }
            }
            _ => {}
        }
        Ok(())
    }
}

/// What a depth image is paired with: the chosen topics, the colour images, camera infos and TF.
struct Pairing {
    base_frame: String,
    depth_topic: String,
    info_topic: String,
    rgb_topic: String,
    rgb_info_topic: String,
    rgb: Vec<RgbMsg>,
    infos: BTreeMap<String, Vec<(Header, crate::base::camera::CameraInfo)>>,
    tf: TfBuffer,
}

impl Pairing {
    /// The robot frame of depth image `img`: its camera info (the latest at or before it, else
    /// the first), the colour image nearest in time with its own camera and frame, and the poses.
    fn frame(&self, img: Image, opts: &LogOptions) -> Result<RobotFrame> {
        let (depth_topic, info_topic) = (&self.depth_topic, &self.info_topic);
        let stamp = img.header.stamp.to_ns();
        let candidates = self
            .infos
            .get(info_topic)
            .or_else(|| if opts.camera_info_topic.is_none() { self.infos.values().next() } else { None })
            .ok_or_else(|| Error::Log {
                topic: depth_topic.clone(),
                message: format!(
                    "no sensor_msgs/CameraInfo on {info_topic} (camera info topics: {:?})",
                    self.infos.keys().collect::<Vec<_>>()
                ),
            })?;
        let (_, info) = candidates
            .iter()
            .rev()
            .find(|c| c.0.stamp.to_ns() <= stamp)
            .or_else(|| candidates.first())
            .ok_or_else(|| Error::Log { topic: info_topic.clone(), message: "empty".into() })?;
        let camera = CameraModel::from_camera_info(info)
            .map_err(|e| Error::Log { topic: info_topic.clone(), message: e.to_string() })?;
        if camera.width_px != img.width || camera.height_px != img.height {
            return Err(Error::Log {
                topic: depth_topic.clone(),
                message: format!(
                    "image {}x{} but camera_info {}x{}",
                    img.width, img.height, camera.width_px, camera.height_px
                ),
            });
        }
        let depth = depth_from_image(&img, depth_topic)?;
        let rgb = match self.rgb.iter().min_by_key(|r| (r.stamp_ns() - stamp).unsigned_abs()) {
            Some(RgbMsg::Raw(img)) => Some(img.clone()),
            Some(RgbMsg::Compressed(v)) => Some(image_from_compressed(v, &self.rgb_topic)?),
            None => None,
        };
        // The RGB camera: its own camera info (beside its topic), its own frame on TF.
        let (rgb_camera, base_from_rgb) = match &rgb {
            Some(r) => {
                let rs = r.header.stamp.to_ns();
                let info = (self.infos.get(&self.rgb_info_topic))
                    .and_then(|c| c.iter().rev().find(|c| c.0.stamp.to_ns() <= rs).or_else(|| c.first()));
                let cam = info
                    .map(|(_, i)| CameraModel::from_camera_info(i))
                    .transpose()
                    .map_err(|e| Error::Log { topic: self.rgb_info_topic.clone(), message: e.to_string() })?;
                (cam, self.tf.lookup(&self.base_frame, &r.header.frame_id, rs))
            }
            None => (None, None),
        };
        Ok(RobotFrame {
            stamp_ns: stamp,
            base_from_camera: self.tf.lookup(&self.base_frame, &img.header.frame_id, stamp),
            frame_id: img.header.frame_id,
            depth,
            camera,
            rgb,
            rgb_camera,
            base_from_rgb,
            topic: depth_topic.clone(),
        })
    }
}

/// A colour image of the robot log, decoded only when paired with a depth frame.
enum RgbMsg {
    Raw(Image),
    Compressed(Value),
}

impl RgbMsg {
    fn stamp_ns(&self) -> i64 {
        match self {
            RgbMsg::Raw(img) => img.header.stamp.to_ns(),
            RgbMsg::Compressed(v) => header_of(v).stamp.to_ns(),
        }
    }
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
