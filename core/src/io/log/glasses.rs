//! The glasses side of a log: scene-camera frames (decoded when asked for), their camera and
//! the gaze.

use std::collections::BTreeMap;

use super::decode::*;
use super::*;
use crate::base::camera::CameraModel;
use crate::error::Error;
use crate::io::mcapread::MAX_RECORD_BYTES;
use crate::io::messages::{for_each_message, Message};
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
    /// A frame from a decoded image (`rgb8`): what a renderer gives (the page's wearer view).
    pub fn raw(stamp_ns: i64, image: Image) -> Self {
        Self { stamp_ns, data: RgbData::Raw(image) }
    }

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
    /// Drop the frames stamped before `frames_ns` and the gaze samples before `gaze_ns` (a
    /// stream's window moving on).
    pub fn drop_before(&mut self, frames_ns: i64, gaze_ns: i64) {
        let f = self.frames.partition_point(|f| f.stamp_ns < frames_ns);
        self.frames.drain(..f);
        let g = self.gaze.partition_point(|g| g.stamp_ns < gaze_ns);
        self.gaze.drain(..g);
    }

    /// The frame stamped exactly `stamp_ns`.
    pub fn frame_at(&self, stamp_ns: i64) -> Option<&GlassesFrame> {
        let i = self.frames.partition_point(|f| f.stamp_ns < stamp_ns);
        self.frames.get(i).filter(|f| f.stamp_ns == stamp_ns)
    }
}

const GAZE: &str = "gazepick_msgs/Gaze";
const POINT_STAMPED: &str = "geometry_msgs/PointStamped";

/// Read the glasses side of a log: scene camera info, scene frames (kept encoded) and gaze, as
/// a [`GlassesStream`] keeping everything. Errors name what is missing and list the topics seen.
pub fn read_glasses_log(bytes: &[u8], opts: &GlassesOptions) -> Result<GlassesLog> {
    let mut stream = GlassesStream::new(opts.clone());
    for_each_message(bytes, opts.record_length_limit, |msg| stream.push(&msg).map(|_| ()))?;
    stream.choose()?;
    stream.into_log()
}

/// The glasses side of a log read message by message. Until [`GlassesStream::choose`] every
/// candidate topic is kept; then only the chosen ones, in a [`GlassesLog`] the caller reads and
/// trims ([`GlassesLog::drop_before`]) as the log goes by.
#[derive(Debug)]
pub struct GlassesStream {
    opts: GlassesOptions,
    schemas: Schemas,
    seen: BTreeMap<String, String>,
    frames: BTreeMap<String, Vec<GlassesFrame>>,
    frame_ids: BTreeMap<String, String>,
    infos: BTreeMap<String, crate::base::camera::CameraInfo>,
    gaze: BTreeMap<String, Vec<crate::base::gaze::GazeSample>>,
    chosen: Option<GlassesLog>,
}

impl GlassesStream {
    /// A stream reading the topics `opts` names (or finds).
    pub fn new(opts: GlassesOptions) -> Self {
        Self {
            opts,
            schemas: Schemas::default(),
            seen: BTreeMap::new(),
            frames: BTreeMap::new(),
            frame_ids: BTreeMap::new(),
            infos: BTreeMap::new(),
            gaze: BTreeMap::new(),
            chosen: None,
        }
    }

    /// Take in one message: kept when it is a scene frame, scene camera info or gaze sample (of
    /// the chosen topics once chosen). Returns its header stamp when it was one.
    pub fn push(&mut self, msg: &Message<'_>) -> Result<Option<i64>> {
        let ch = msg.channel;
        let topic = ch.topic.as_str();
        if !self.seen.contains_key(topic) {
            self.seen.insert(topic.to_string(), ch.schema_name.clone());
        }
        let name = normalise_name(&ch.schema_name);
        let opts = &self.opts;
        let named = |o: &Option<String>| o.as_deref().is_none_or(|t| t == topic);
        let want = match (&self.chosen, name.as_str()) {
            (Some(c), IMAGE | COMPRESSED) => topic == c.image_topic,
            (Some(c), GAZE | POINT_STAMPED) => topic == c.gaze_topic,
            (Some(_), _) => false,
            (None, IMAGE | COMPRESSED) => named(&opts.image_topic),
            (None, CAMERA_INFO) => named(&opts.camera_info_topic),
            (None, GAZE | POINT_STAMPED) => opts.gaze_topic.as_deref().map_or(topic.contains("gaze"), |t| t == topic),
            (None, _) => false,
        };
        if !want {
            return Ok(None);
        }
        let Some((schema, wire)) = self.schemas.of(ch)? else { return Ok(None) };
        let v =
            schema.decode(msg.data, *wire).map_err(|e| Error::Log { topic: topic.into(), message: e.to_string() })?;
        let header = header_of(&v);
        let stamp = header.stamp.to_ns();
        if matches!(name.as_str(), IMAGE | COMPRESSED) && !self.frame_ids.contains_key(topic) {
            self.frame_ids.insert(topic.to_string(), header.frame_id);
        }
        match name.as_str() {
            COMPRESSED => {
                let format = v.get("format").and_then(Value::as_str).unwrap_or("").to_string();
                let data = v.get("data").and_then(Value::as_bytes).unwrap_or(&[]).to_vec();
                self.add_frame(topic, GlassesFrame { stamp_ns: stamp, data: RgbData::Compressed { format, data } });
            }
            IMAGE => {
                let img = image_from_value(&v, topic)?;
                if matches!(img.encoding.as_str(), "rgb8" | "bgr8" | "rgba8" | "bgra8" | "mono8") {
                    self.add_frame(topic, GlassesFrame { stamp_ns: stamp, data: RgbData::Raw(img) });
                }
            }
            CAMERA_INFO => {
                self.infos.insert(topic.into(), camera_info_from_value(&v, topic)?.1);
            }
            GAZE => {
                let f = |n: &str| v.get(n).and_then(Value::as_f64).unwrap_or(f64::NAN) as f32;
                let worn = v.get("worn").and_then(Value::as_f64).is_none_or(|w| w != 0.0);
                let sample = crate::base::gaze::GazeSample { stamp_ns: stamp, x_px: f("x_px"), y_px: f("y_px"), worn };
                self.add_gaze(topic, sample);
            }
            POINT_STAMPED => {
                let p = v.get("point");
                let f = |n: &str| p.and_then(|p| p.get(n)).and_then(Value::as_f64).unwrap_or(f64::NAN) as f32;
                let sample = crate::base::gaze::GazeSample { stamp_ns: stamp, x_px: f("x"), y_px: f("y"), worn: true };
                self.add_gaze(topic, sample);
            }
            _ => return Ok(None),
        }
        Ok(Some(stamp))
    }

    fn add_frame(&mut self, topic: &str, frame: GlassesFrame) {
        let list = match &mut self.chosen {
            Some(c) => &mut c.frames,
            None => self.frames.entry(topic.into()).or_default(),
        };
        insert_by_stamp(list, frame, |f| f.stamp_ns);
    }

    fn add_gaze(&mut self, topic: &str, sample: crate::base::gaze::GazeSample) {
        let list = match &mut self.chosen {
            Some(c) => &mut c.gaze,
            None => self.gaze.entry(topic.into()).or_default(),
        };
        insert_by_stamp(list, sample, |g| g.stamp_ns);
    }

    /// The earliest gaze stamp seen on any candidate topic (the chosen one once chosen).
    pub fn first_gaze_ns(&self) -> Option<i64> {
        match &self.chosen {
            Some(c) => c.gaze.first().map(|g| g.stamp_ns),
            None => self.gaze.values().filter_map(|g| g.first()).map(|g| g.stamp_ns).min(),
        }
    }

    /// The earliest stamp seen on any candidate frame or gaze topic (before the topics are
    /// chosen: what the choice waits on).
    pub fn first_stamp_ns(&self) -> Option<i64> {
        let frames = self.frames.values().filter_map(|f| f.first()).map(|f| f.stamp_ns).min();
        self.first_gaze_ns().into_iter().chain(frames).min()
    }

    /// Whether every topic [`GlassesStream::choose`] needs has been seen.
    pub fn can_choose(&self) -> bool {
        self.pick().is_ok()
    }

    /// Choose the topics among those seen (the rules of [`GlassesOptions`]); from here on only
    /// they are kept. Errors name what is missing and list the topics seen.
    pub fn choose(&mut self) -> Result<()> {
        if self.chosen.is_some() {
            return Ok(());
        }
        let (image_topic, gaze_topic, camera) = self.pick()?;
        let frames = self.frames.remove(&image_topic).unwrap_or_default();
        let gaze = self.gaze.remove(&gaze_topic).unwrap_or_default();
        let frame_id = self.frame_ids.remove(&image_topic).unwrap_or_default();
        (self.frames, self.gaze, self.infos) = Default::default();
        self.chosen = Some(GlassesLog { image_topic, gaze_topic, frame_id, camera, frames, gaze });
        Ok(())
    }

    /// The image topic, gaze topic and scene camera [`GlassesStream::choose`] would take.
    fn pick(&self) -> Result<(String, String, CameraModel)> {
        let (opts, frames) = (&self.opts, &self.frames);
        let listing = || self.seen.iter().map(|(t, s)| format!("{t} ({s})")).collect::<Vec<_>>().join(", ");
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
        let info = self.infos.get(&info_topic).ok_or_else(|| Error::Log {
            topic: info_topic.clone(),
            message: format!("no scene camera info for {image_topic}; topics: [{}]", listing()),
        })?;
        let camera = CameraModel::from_camera_info(info)
            .map_err(|e| Error::Log { topic: info_topic.clone(), message: e.to_string() })?;
        let gaze_topic = match &opts.gaze_topic {
            Some(t) => self.gaze.contains_key(t).then(|| t.clone()),
            None => self.gaze.keys().next().cloned(),
        }
        .ok_or_else(|| Error::Log {
            topic: opts.gaze_topic.clone().unwrap_or_else(|| "-".into()),
            message: format!(
                "no gaze (gazepick_msgs/msg/Gaze or geometry_msgs/PointStamped on a *gaze* topic); topics: [{}]",
                listing()
            ),
        })?;
        Ok((image_topic, gaze_topic, camera))
    }

    /// The chosen side so far (after [`GlassesStream::choose`]), for reading and trimming.
    pub fn log(&mut self) -> Option<&mut GlassesLog> {
        self.chosen.as_mut()
    }

    /// The chosen side (after [`GlassesStream::choose`]).
    pub fn into_log(self) -> Result<GlassesLog> {
        self.chosen
            .ok_or_else(|| Error::Log { topic: "-".into(), message: "the glasses topics were not chosen".into() })
    }
}

/// Insert `item` into `list` (sorted by `stamp`) after every item stamped at or before it.
fn insert_by_stamp<T>(list: &mut Vec<T>, item: T, stamp: impl Fn(&T) -> i64) {
    let s = stamp(&item);
    if list.last().is_none_or(|l| stamp(l) <= s) {
        list.push(item);
    } else {
        let at = list.partition_point(|x| stamp(x) <= s);
        list.insert(at, item);
    }
}
