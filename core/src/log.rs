//! Robot logs in MCAP (ROS 2 / CDR): depth, RGB, camera info and static TF, as robot frames.
//!
//! Reads bytes, not files, so it runs in the browser too (compressed chunks need the `native`
//! feature's zstd / lz4). Topics are found by schema name unless named in [`LogOptions`]; each
//! depth image is paired with the camera info of its topic (the latest one at or before it, else
//! the first) and the RGB image nearest in time; `base_from_camera` is the chain of `/tf_static`
//! (and `/tf`) transforms from the depth image's frame up to `LogOptions::base_frame`. Chunk CRCs
//! are checked, so a corrupt chunk is an error rather than wrong pixels.

use std::collections::BTreeMap;

use glam::{DAffine3, DQuat, DVec3};

use crate::camera::CameraModel;
use crate::cloud::{DepthData, DepthImage};
use crate::error::Error;
use crate::ros2::{CameraInfo, Image, TfMessage};
use crate::Result;

/// Which topics and frames to use; `None` = find by schema.
#[derive(Debug, Clone)]
pub struct LogOptions {
    /// Depth image topic.
    pub depth_topic: Option<String>,
    /// RGB image topic.
    pub rgb_topic: Option<String>,
    /// The robot frame that clouds are expressed in.
    pub base_frame: String,
    /// Most frames to read (the log may hold more).
    pub max_frames: usize,
}

impl Default for LogOptions {
    fn default() -> Self {
        Self { depth_topic: None, rgb_topic: None, base_frame: "base_link".into(), max_frames: 100_000 }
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
    /// The RGB image nearest in time, if any (raw message).
    pub rgb: Option<Image>,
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
}

/// A depth image from a `sensor_msgs/msg/Image` (`16UC1` mm or `32FC1` m, little-endian).
pub fn depth_from_image(img: &Image, topic: &str) -> Result<DepthImage> {
    let bad = |message: String| Error::Log { topic: topic.to_string(), message };
    if img.is_bigendian != 0 {
        return Err(bad(format!("big-endian {} depth is not supported", img.encoding)));
    }
    let (w, h) = (img.width as usize, img.height as usize);
    let (bpp, data) = match img.encoding.as_str() {
        "16UC1" | "mono16" => (2, None),
        "32FC1" => (4, Some(())),
        other => return Err(bad(format!("depth encoding {other:?} (expected 16UC1 or 32FC1)"))),
    };
    if (img.step as usize) < w * bpp {
        return Err(bad(format!("step {} < width {} x {bpp} bytes", img.step, img.width)));
    }
    let row = |y: usize| img.data.get(y * img.step as usize..y * img.step as usize + w * bpp).unwrap_or(&[]);
    let depth = if data.is_none() {
        let mut v = Vec::with_capacity(w * h);
        for y in 0..h {
            v.extend(row(y).chunks_exact(2).map(|c| u16::from_le_bytes([c[0], c[1]])));
        }
        DepthData::Millimetres(v)
    } else {
        let mut v = Vec::with_capacity(w * h);
        for y in 0..h {
            v.extend(row(y).chunks_exact(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])));
        }
        DepthData::Metres(v)
    };
    DepthImage::new(img.width, img.height, depth)
}

fn affine(t: &crate::ros2::TransformStamped) -> Option<DAffine3> {
    let [x, y, z, w] = t.rotation;
    let q = DQuat::from_xyzw(x, y, z, w);
    let n = q.length();
    if !n.is_finite() || n < 1e-6 || !t.translation.iter().all(|v| v.is_finite()) {
        return None;
    }
    Some(DAffine3::from_rotation_translation(q / n, DVec3::from(t.translation)))
}

/// Read robot frames from MCAP bytes. Errors name the topic and what is wrong; a log without
/// depth images is an error, not an empty result.
pub fn read_robot_log(bytes: &[u8], opts: &LogOptions) -> Result<RobotLog> {
    let mut topics: BTreeMap<String, TopicInfo> = BTreeMap::new();
    let mut depth_msgs: Vec<(String, Image)> = Vec::new();
    let mut rgb_msgs: Vec<Image> = Vec::new();
    let mut infos: BTreeMap<String, Vec<CameraInfo>> = BTreeMap::new();
    // child -> (parent, parent_from_child)
    let mut tf: BTreeMap<String, (String, DAffine3)> = BTreeMap::new();
    for msg in mcap::MessageStream::new_with_options(bytes, mcap::read::Options::ValidateChunkCrcs.into())? {
        let msg = msg?;
        let ch = &msg.channel;
        let schema = ch.schema.as_ref().map(|s| s.name.clone()).unwrap_or_default();
        let entry = topics.entry(ch.topic.clone()).or_insert_with(|| TopicInfo {
            topic: ch.topic.clone(),
            schema: schema.clone(),
            encoding: ch.message_encoding.clone(),
            messages: 0,
        });
        entry.messages += 1;
        if ch.message_encoding != "cdr" {
            continue;
        }
        let topic = ch.topic.as_str();
        let data: &[u8] = &msg.data;
        let wrap = |e: Error| Error::Log { topic: topic.to_string(), message: e.to_string() };
        match schema.as_str() {
            "sensor_msgs/msg/Image" => {
                let img = Image::decode(data).map_err(wrap)?;
                let is_depth = match &opts.depth_topic {
                    Some(t) => t == topic,
                    None => matches!(img.encoding.as_str(), "16UC1" | "32FC1" | "mono16"),
                };
                let is_rgb = match &opts.rgb_topic {
                    Some(t) => t == topic,
                    None => matches!(img.encoding.as_str(), "rgb8" | "bgr8" | "rgba8" | "bgra8"),
                };
                if is_depth && depth_msgs.len() < opts.max_frames {
                    depth_msgs.push((topic.to_string(), img));
                } else if is_rgb {
                    rgb_msgs.push(img);
                }
            }
            "sensor_msgs/msg/CameraInfo" => {
                infos.entry(topic.to_string()).or_default().push(CameraInfo::decode(data).map_err(wrap)?);
            }
            "tf2_msgs/msg/TFMessage" => {
                for t in TfMessage::decode(data).map_err(wrap)?.transforms {
                    if let Some(a) = affine(&t) {
                        tf.insert(t.child_frame_id.clone(), (t.header.frame_id.clone(), a));
                    }
                }
            }
            _ => {}
        }
    }
    let topics: Vec<TopicInfo> = topics.into_values().collect();
    if depth_msgs.is_empty() {
        let seen = topics.iter().map(|t| format!("{} ({})", t.topic, t.schema)).collect::<Vec<_>>().join(", ");
        return Err(Error::Log {
            topic: opts.depth_topic.clone().unwrap_or_else(|| "-".into()),
            message: format!("no depth images; topics: [{seen}]"),
        });
    }
    let chain = |frame: &str| -> Option<DAffine3> {
        let mut t = DAffine3::IDENTITY;
        let mut f = frame.to_string();
        for _ in 0..32 {
            if f == opts.base_frame {
                return Some(t);
            }
            let (parent, a) = tf.get(&f)?;
            t = *a * t;
            f = parent.clone();
        }
        None
    };
    let mut frames = Vec::with_capacity(depth_msgs.len());
    for (topic, img) in depth_msgs {
        // camera_info beside the image topic: /ns/depth/image_raw -> /ns/depth/camera_info.
        let info_topic = topic.rsplit_once('/').map(|(ns, _)| format!("{ns}/camera_info")).unwrap_or_default();
        let stamp = img.header.stamp.to_ns();
        let candidates = infos.get(&info_topic).or_else(|| infos.values().next()).ok_or_else(|| Error::Log {
            topic: topic.clone(),
            message: format!("no sensor_msgs/msg/CameraInfo (looked for {info_topic})"),
        })?;
        let info = candidates
            .iter()
            .rev()
            .find(|c| c.header.stamp.to_ns() <= stamp)
            .or_else(|| candidates.first())
            .ok_or_else(|| Error::Log { topic: info_topic.clone(), message: "empty".into() })?;
        let camera = CameraModel::from_camera_info(&info.to_camera_info())
            .map_err(|e| Error::Log { topic: info_topic.clone(), message: e.to_string() })?;
        if camera.width_px != img.width || camera.height_px != img.height {
            return Err(Error::Log {
                topic: topic.clone(),
                message: format!(
                    "image {}x{} but camera_info {}x{}",
                    img.width, img.height, camera.width_px, camera.height_px
                ),
            });
        }
        let depth = depth_from_image(&img, &topic)?;
        let rgb = rgb_msgs.iter().min_by_key(|r| (r.header.stamp.to_ns() - stamp).unsigned_abs()).cloned();
        frames.push(RobotFrame {
            stamp_ns: stamp,
            base_from_camera: chain(&img.header.frame_id),
            frame_id: img.header.frame_id,
            depth,
            camera,
            rgb,
        });
    }
    Ok(RobotLog { frames, topics })
}

/// The raw payloads of every message on `topic`, in log order (e.g. a JSON ground-truth topic).
pub fn messages_on(bytes: &[u8], topic: &str) -> Result<Vec<Vec<u8>>> {
    let mut out = Vec::new();
    for msg in mcap::MessageStream::new_with_options(bytes, mcap::read::Options::ValidateChunkCrcs.into())? {
        let msg = msg?;
        if msg.channel.topic == topic {
            out.push(msg.data.into_owned());
        }
    }
    Ok(out)
}
