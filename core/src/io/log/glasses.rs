//! The glasses side of a log: scene-camera frames (decoded when asked for), their camera and
//! the gaze.

use std::collections::BTreeMap;

use super::decode::*;
use super::*;
use crate::base::camera::CameraModel;
use crate::error::Error;
use crate::io::mcapread::{for_each_message, MAX_RECORD_BYTES};
use crate::io::ros2::Image;
use crate::io::rosmsg::Value;
use crate::Result;

/// Which glasses topics to read; `None` = find them.
#[derive(Debug, Clone)]
pub struct GlassesOptions {
    /// Scene-camera images (`sensor_msgs/CompressedImage` or `Image`); default
    /// [`GLASSES_IMAGE_TOPICS`], else the first image topic with `glasses` in its name.
    pub image_topic: Option<String>,
    /// Scene camera info; default: beside the image topic (`.../camera_info`).
    pub camera_info_topic: Option<String>,
    /// Gaze (`gazepick_msgs/msg/Gaze`, or `geometry_msgs/PointStamped` in scene pixels); default:
    /// the first topic of either type with `gaze` in its name.
    pub gaze_topic: Option<String>,
    /// Largest record read, bytes.
    pub record_length_limit: usize,
}

impl Default for GlassesOptions {
    fn default() -> Self {
        Self { image_topic: None, camera_info_topic: None, gaze_topic: None, record_length_limit: MAX_RECORD_BYTES }
    }
}

/// Scene-camera topics tried in this order when none is named.
pub const GLASSES_IMAGE_TOPICS: [&str; 2] = ["/glasses/scene/image", "/glasses/scene/image/compressed"];

/// A scene-camera frame, still encoded.
#[derive(Debug, Clone)]
pub struct GlassesFrame {
    /// Header stamp, ns.
    pub stamp_ns: i64,
    data: RgbData,
}

#[derive(Debug, Clone)]
enum RgbData {
    Compressed {
        format: String,
        data: Vec<u8>,
    },
    Raw(Image),
    #[cfg(feature = "native")]
    File(std::path::PathBuf),
}

impl GlassesFrame {
    /// A frame in a PNG / JPEG file, read when decoded (native only).
    #[cfg(feature = "native")]
    pub fn file(stamp_ns: i64, path: std::path::PathBuf) -> Self {
        Self { stamp_ns, data: RgbData::File(path) }
    }

    /// Decode to RGB8; `topic` names it in errors.
    pub fn decode(&self, topic: &str) -> Result<crate::base::image::RgbImage> {
        let img = match &self.data {
            RgbData::Compressed { format, data } => {
                return rgb_from_compressed(data, format).map_err(|e| match e {
                    Error::Log { message, .. } => Error::Log { topic: topic.into(), message },
                    other => other,
                });
            }
            RgbData::Raw(img) => rgb8_from_image(img, topic)?,
            #[cfg(feature = "native")]
            RgbData::File(path) => {
                let bytes = crate::base::file::read_capped(path, crate::base::file::MAX_IMAGE_BYTES, "scene frame")?;
                let hint = path.extension().and_then(|e| e.to_str()).unwrap_or("");
                return rgb_from_compressed(&bytes, hint)
                    .map_err(|e| Error::Log { topic: path.display().to_string(), message: e.to_string() });
            }
        };
        crate::base::image::RgbImage::new(img.width, img.height, img.data)
    }
}

/// What [`read_glasses_log`] found.
#[derive(Debug, Clone)]
pub struct GlassesLog {
    /// The scene image topic.
    pub image_topic: String,
    /// The gaze topic.
    pub gaze_topic: String,
    /// The scene camera's frame (`header.frame_id` of its images), for its pose on `/tf`.
    pub frame_id: String,
    /// The scene camera.
    pub camera: CameraModel,
    /// Frames by stamp.
    pub frames: Vec<GlassesFrame>,
    /// Gaze by stamp.
    pub gaze: Vec<crate::base::gaze::GazeSample>,
}

impl GlassesLog {
    /// Frame stamps, ascending.
    pub fn frame_stamps_ns(&self) -> Vec<i64> {
        self.frames.iter().map(|f| f.stamp_ns).collect()
    }
    /// The frame stamped exactly `stamp_ns`.
    pub fn frame_at(&self, stamp_ns: i64) -> Option<&GlassesFrame> {
        let i = self.frames.partition_point(|f| f.stamp_ns < stamp_ns);
        self.frames.get(i).filter(|f| f.stamp_ns == stamp_ns)
    }
}

const GAZE: &str = "gazepick_msgs/Gaze";
const POINT_STAMPED: &str = "geometry_msgs/PointStamped";

/// Read the glasses side of a log: scene camera info, scene frames (kept encoded) and gaze.
/// Errors name what is missing and list the topics seen.
pub fn read_glasses_log(bytes: &[u8], opts: &GlassesOptions) -> Result<GlassesLog> {
    let mut schemas = Schemas::default();
    let mut seen: BTreeMap<String, String> = BTreeMap::new();
    let mut frames: BTreeMap<String, Vec<GlassesFrame>> = BTreeMap::new();
    let mut frame_ids: BTreeMap<String, String> = BTreeMap::new();
    let mut infos: BTreeMap<String, Vec<crate::base::camera::CameraInfo>> = BTreeMap::new();
    let mut gaze: BTreeMap<String, Vec<crate::base::gaze::GazeSample>> = BTreeMap::new();
    for_each_message(bytes, opts.record_length_limit, |msg| {
        let ch = msg.channel;
        let topic = ch.topic.as_str();
        seen.entry(topic.to_string()).or_insert_with(|| ch.schema_name.clone());
        let name = normalise_name(&ch.schema_name);
        let named = |o: &Option<String>| o.as_deref().is_none_or(|t| t == topic);
        let want = match name.as_str() {
            IMAGE | COMPRESSED => named(&opts.image_topic),
            CAMERA_INFO => named(&opts.camera_info_topic),
            GAZE | POINT_STAMPED => opts.gaze_topic.as_deref().map_or(topic.contains("gaze"), |t| t == topic),
            _ => false,
        };
        if !want {
            return Ok(());
        }
        let Some((schema, wire)) = schemas.of(ch)? else { return Ok(()) };
        let v =
            schema.decode(msg.data, *wire).map_err(|e| Error::Log { topic: topic.into(), message: e.to_string() })?;
        let header = header_of(&v);
        let stamp = header.stamp.to_ns();
        if matches!(name.as_str(), IMAGE | COMPRESSED) {
            frame_ids.entry(topic.to_string()).or_insert(header.frame_id);
        }
        match name.as_str() {
            COMPRESSED => {
                let format = v.get("format").and_then(Value::as_str).unwrap_or("").to_string();
                let data = v.get("data").and_then(Value::as_bytes).unwrap_or(&[]).to_vec();
                frames
                    .entry(topic.into())
                    .or_default()
                    .push(GlassesFrame { stamp_ns: stamp, data: RgbData::Compressed { format, data } });
            }
            IMAGE => {
                let img = image_from_value(&v, topic)?;
                if matches!(img.encoding.as_str(), "rgb8" | "bgr8" | "rgba8" | "bgra8" | "mono8") {
                    frames
                        .entry(topic.into())
                        .or_default()
                        .push(GlassesFrame { stamp_ns: stamp, data: RgbData::Raw(img) });
                }
            }
            CAMERA_INFO => infos.entry(topic.into()).or_default().push(camera_info_from_value(&v, topic)?.1),
            GAZE => {
                let f = |n: &str| v.get(n).and_then(Value::as_f64).unwrap_or(f64::NAN) as f32;
                let worn = v.get("worn").and_then(Value::as_f64).is_none_or(|w| w != 0.0);
                gaze.entry(topic.into()).or_default().push(crate::base::gaze::GazeSample {
                    stamp_ns: stamp,
                    x_px: f("x_px"),
                    y_px: f("y_px"),
                    worn,
                });
            }
            POINT_STAMPED => {
                let p = v.get("point");
                let f = |n: &str| p.and_then(|p| p.get(n)).and_then(Value::as_f64).unwrap_or(f64::NAN) as f32;
                gaze.entry(topic.into()).or_default().push(crate::base::gaze::GazeSample {
                    stamp_ns: stamp,
                    x_px: f("x"),
                    y_px: f("y"),
                    worn: true,
                });
            }
            _ => {}
        }
        Ok(())
    })?;
    let listing = || seen.iter().map(|(t, s)| format!("{t} ({s})")).collect::<Vec<_>>().join(", ");
    let image_topic = match &opts.image_topic {
        Some(t) => frames.contains_key(t).then(|| t.clone()),
        None => GLASSES_IMAGE_TOPICS
            .iter()
            .map(|t| t.to_string())
            .find(|t| frames.contains_key(t))
            .or_else(|| frames.keys().find(|t| t.contains("glasses")).cloned()),
    }
    .ok_or_else(|| Error::Log {
        topic: opts.image_topic.clone().unwrap_or_else(|| "-".into()),
        message: format!("no glasses scene images (colour Image or CompressedImage); topics: [{}]", listing()),
    })?;
    let info_topic = opts.camera_info_topic.clone().unwrap_or_else(|| {
        let base = image_topic.strip_suffix("/compressed").unwrap_or(&image_topic);
        base.rsplit_once('/').map(|(ns, _)| format!("{ns}/camera_info")).unwrap_or_default()
    });
    let info = infos.get(&info_topic).and_then(|v| v.last()).ok_or_else(|| Error::Log {
        topic: info_topic.clone(),
        message: format!("no scene camera info for {image_topic}; topics: [{}]", listing()),
    })?;
    let camera = CameraModel::from_camera_info(info)
        .map_err(|e| Error::Log { topic: info_topic.clone(), message: e.to_string() })?;
    let gaze_topic = match &opts.gaze_topic {
        Some(t) => gaze.contains_key(t).then(|| t.clone()),
        None => gaze.keys().next().cloned(),
    }
    .ok_or_else(|| Error::Log {
        topic: opts.gaze_topic.clone().unwrap_or_else(|| "-".into()),
        message: format!(
            "no gaze (gazepick_msgs/msg/Gaze or geometry_msgs/PointStamped on a *gaze* topic); topics: [{}]",
            listing()
        ),
    })?;
    let mut frames = frames.remove(&image_topic).unwrap_or_default();
    frames.sort_by_key(|f| f.stamp_ns);
    let mut gaze = gaze.remove(&gaze_topic).unwrap_or_default();
    gaze.sort_by_key(|g| g.stamp_ns);
    let frame_id = frame_ids.remove(&image_topic).unwrap_or_default();
    Ok(GlassesLog { image_topic, gaze_topic, frame_id, camera, frames, gaze })
}
