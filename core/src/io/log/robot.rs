//! The robot side of a log as a stream: messages in, robot frames out, memory bounded by a few
//! frames whatever the log's length.
//!
//! A depth image waits until the log has moved [`HOLD_NS`] past its stamp (the newest header
//! stamp the caller has seen, on any topic), so the colour image nearest to it, its camera info
//! and the transforms around it have arrived even when topics interleave a little out of order.
//! Then the caller's `keep` decides, from the stamp alone, whether the frame is used (a run keeps
//! one per robot period, `estimate --at` the nearest to a time): only kept frames are converted
//! (depth decoded, colour decompressed and paired). Colour images, camera infos and transforms
//! older than the frames still waiting are dropped, except the latest one before them (a log
//! that publishes its camera info once keeps it). Topics are chosen by the rules of
//! [`super::LogOptions`] among those seen when the first frame is due, waiting up to
//! [`RGB_WAIT_NS`] for a colour topic when none has shown up yet.
//!
//! [`super::read_robot_log`] is this stream with every frame kept and nothing dropped.

use std::collections::{BTreeMap, VecDeque};

use super::decode::*;
use super::*;
use crate::base::camera::CameraInfo;
use crate::io::mcapread::Message;

/// How far behind the newest stamp a depth image is paired and handed on, ns: the reorder
/// window the stream allows between topics.
pub const HOLD_NS: i64 = 1_000_000_000;

/// How long past the first depth image the topics wait for a colour topic to show up before
/// they are chosen without one (and every frame is an error: crops need colour), ns.
pub const RGB_WAIT_NS: i64 = 2_000_000_000;

/// How much transform history is kept behind the newest stamp, ns (tf2's default cache).
pub const TF_CACHE_NS: i64 = 10_000_000_000;

/// A robot log read message by message.
pub struct RobotStream {
    opts: LogOptions,
    schemas: Schemas,
    topics: BTreeMap<String, TopicInfo>,
    /// Depth images not handed on yet, per candidate topic (only the chosen one once chosen).
    depth: BTreeMap<String, VecDeque<Image>>,
    /// Depth images seen per topic (at most [`LogOptions::max_frames`] are used).
    depth_count: BTreeMap<String, usize>,
    // Compressed colour images stay compressed until one is paired with a kept depth frame.
    rgb: BTreeMap<String, Vec<RgbMsg>>,
    infos: BTreeMap<String, Vec<(Header, CameraInfo)>>,
    tf: TfBuffer,
    chosen: Option<Topics>,
}

impl std::fmt::Debug for RobotStream {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RobotStream").field("chosen", &self.chosen).field("held", &self.held()).finish_non_exhaustive()
    }
}

/// The topics and frame a log's robot frames come from.
#[derive(Debug, Clone)]
struct Topics {
    base_frame: String,
    depth_topic: String,
    info_topic: String,
    rgb_topic: String,
    rgb_info_topic: String,
}

impl RobotStream {
    /// A stream reading the topics `opts` names (or finds).
    pub fn new(opts: LogOptions) -> Self {
        Self {
            opts,
            schemas: Schemas::default(),
            topics: BTreeMap::new(),
            depth: BTreeMap::new(),
            depth_count: BTreeMap::new(),
            rgb: BTreeMap::new(),
            infos: BTreeMap::new(),
            tf: TfBuffer::default(),
            chosen: None,
        }
    }

    /// Take in one message of the log: counted, and kept when it is a depth or colour image, a
    /// camera info or a transform of the robot side. Returns its header stamp when it has one
    /// (the caller's clock for [`RobotStream::ready`]).
    pub fn push(&mut self, msg: &Message<'_>) -> Result<Option<i64>> {
        let ch = msg.channel;
        let entry = self.topics.entry(ch.topic.clone()).or_insert_with(|| TopicInfo {
            topic: ch.topic.clone(),
            schema: ch.schema_name.clone(),
            encoding: ch.message_encoding.clone(),
            messages: 0,
        });
        entry.messages += 1;
        let topic = ch.topic.as_str();
        let kind = normalise_name(&ch.schema_name);
        if !matches!(kind.as_str(), IMAGE | COMPRESSED | CAMERA_INFO | TF_MESSAGE) || !self.wants(topic, &kind) {
            return Ok(None);
        }
        let Some((schema, wire)) = self.schemas.of(ch)? else {
            return Err(Error::Log {
                topic: topic.into(),
                message: format!(
                    "{} in message encoding {:?} with schema encoding {:?}: only ros1/ros1msg and cdr/ros2msg are read",
                    ch.schema_name, ch.message_encoding, ch.schema_encoding
                ),
            });
        };
        let v =
            schema.decode(msg.data, *wire).map_err(|e| Error::Log { topic: topic.into(), message: e.to_string() })?;
        let rgb_wanted = self.opts.rgb_topic.as_deref().is_none_or(|t| t == topic);
        let mut stamp = None;
        match schema.name.as_str() {
            IMAGE => {
                let img = image_from_value(&v, topic)?;
                stamp = Some(img.header.stamp.to_ns());
                let is_depth = match &self.opts.depth_topic {
                    Some(t) => t == topic,
                    None => matches!(img.encoding.as_str(), "16UC1" | "32FC1" | "mono16"),
                };
                if is_depth {
                    let n = self.depth_count.entry(topic.to_string()).or_default();
                    if *n < self.opts.max_frames {
                        *n += 1;
                        self.depth.entry(topic.to_string()).or_default().push_back(img);
                    }
                } else if rgb_wanted && matches!(img.encoding.as_str(), "rgb8" | "bgr8" | "rgba8" | "bgra8" | "mono8") {
                    let raw = RgbMsg::Raw(rgb8_from_image(&img, topic)?);
                    self.rgb.entry(topic.to_string()).or_default().push(raw);
                }
            }
            COMPRESSED if rgb_wanted => {
                stamp = Some(header_of(&v).stamp.to_ns());
                self.rgb.entry(topic.to_string()).or_default().push(RgbMsg::Compressed(v));
            }
            CAMERA_INFO => {
                let info = camera_info_from_value(&v, topic)?;
                stamp = Some(info.0.stamp.to_ns());
                self.infos.entry(topic.to_string()).or_default().push(info);
            }
            TF_MESSAGE => {
                let is_static = topic.ends_with("tf_static");
                for t in transforms_from_value(&v, topic)? {
                    if !is_static {
                        stamp = stamp.max(Some(t.stamp_ns));
                    }
                    match &t.parent_from_child {
                        Ok(a) => self.tf.insert(&t.parent, &t.child, t.stamp_ns, *a, is_static),
                        Err(why) => self.tf.reject(&t.parent, &t.child, t.stamp_ns, why),
                    }
                }
            }
            _ => {}
        }
        Ok(stamp)
    }

    /// Whether a message on `topic` of type `kind` can still matter: everything until the topics
    /// are chosen, then only the chosen ones (and every transform).
    fn wants(&self, topic: &str, kind: &str) -> bool {
        let Some(c) = &self.chosen else { return true };
        match kind {
            IMAGE => topic == c.depth_topic || topic == c.rgb_topic,
            COMPRESSED => topic == c.rgb_topic,
            CAMERA_INFO => topic == c.info_topic || topic == c.rgb_info_topic || self.opts.camera_info_topic.is_none(),
            _ => true,
        }
    }

    /// The robot frames due now that the log has reached `newest_ns`: each depth image at least
    /// [`LogOptions::hold_ns`] ([`HOLD_NS`] for logs) older, offered to `keep(stamp, next_stamp)` in log order and converted when
    /// kept. Then what no waiting frame can need any more is dropped.
    pub fn ready(&mut self, newest_ns: i64, keep: &mut dyn FnMut(i64, Option<i64>) -> bool) -> Result<Vec<RobotFrame>> {
        let hold = self.opts.hold_ns;
        let due =
            |q: &VecDeque<Image>| q.front().is_some_and(|f| f.header.stamp.to_ns().saturating_add(hold) <= newest_ns);
        if self.chosen.is_none() && !self.depth.values().any(due) {
            // No depth yet: colour, infos and TF still only need the window.
            self.drop_older(newest_ns);
            return Ok(Vec::new());
        }
        let out = self.take(Some(newest_ns), keep)?;
        self.drop_older(newest_ns);
        Ok(out)
    }

    /// The frames still waiting at the end of the log, offered to `keep` as in
    /// [`RobotStream::ready`]. Errors when the log held no depth image.
    pub fn finish(&mut self, keep: &mut dyn FnMut(i64, Option<i64>) -> bool) -> Result<Vec<RobotFrame>> {
        self.take(None, keep)
    }

    /// Hand on the depth frames stamped `hold_ns` before `newest_ns` (all without it).
    fn take(
        &mut self,
        newest_ns: Option<i64>,
        keep: &mut dyn FnMut(i64, Option<i64>) -> bool,
    ) -> Result<Vec<RobotFrame>> {
        if self.chosen.is_none() {
            // Topics are chosen once: a live node's first colour image may come after its first
            // depth (or be lost on the way), and a choice without colour would last the run.
            let first_depth = self.depth.values().filter_map(|q| q.front()).map(|f| f.header.stamp.to_ns()).min();
            let young = |n: i64| first_depth.is_some_and(|f| f.saturating_add(RGB_WAIT_NS) > n);
            if self.rgb_candidate().is_none() && newest_ns.is_some_and(young) {
                return Ok(Vec::new());
            }
            self.chosen = Some(self.choose()?);
            let depth_topic = self.chosen.as_ref().map(|c| c.depth_topic.clone()).unwrap_or_default();
            let rgb_topic = self.chosen.as_ref().map(|c| c.rgb_topic.clone()).unwrap_or_default();
            self.depth.retain(|t, _| *t == depth_topic);
            self.rgb.retain(|t, _| *t == rgb_topic);
        }
        let Some(topics) = self.chosen.clone() else { return Ok(Vec::new()) };
        let hold = self.opts.hold_ns;
        let mut out = Vec::new();
        while let Some(q) = self.depth.get_mut(&topics.depth_topic) {
            let Some(stamp) = q.front().map(|f| f.header.stamp.to_ns()) else { break };
            if newest_ns.is_some_and(|n| stamp.saturating_add(hold) > n) {
                break;
            }
            let Some(img) = q.pop_front() else { break };
            let next = q.front().map(|f| f.header.stamp.to_ns());
            if keep(stamp, next) {
                out.push(self.frame(&topics, img)?);
            }
        }
        Ok(out)
    }

    /// The topics by the rules of [`LogOptions`], among those seen so far.
    fn choose(&self) -> Result<Topics> {
        let opts = &self.opts;
        let depth_topic = match &opts.depth_topic {
            Some(t) => self.depth.contains_key(t).then(|| t.clone()),
            None => TIAGO_DEPTH_TOPICS
                .iter()
                .map(|t| t.to_string())
                .find(|t| self.depth.contains_key(t))
                .or_else(|| self.depth.keys().next().cloned()),
        };
        let Some(depth_topic) = depth_topic else {
            let seen =
                self.topics.values().map(|t| format!("{} ({})", t.topic, t.schema)).collect::<Vec<_>>().join(", ");
            return Err(Error::Log {
                topic: opts.depth_topic.clone().unwrap_or_else(|| "-".into()),
                message: format!("no depth images; topics: [{seen}]"),
            });
        };
        let rgb_topic = match &opts.rgb_topic {
            Some(t) => t.clone(),
            None => self.rgb_candidate().unwrap_or_default(),
        };
        Ok(Topics {
            base_frame: self.tf.base_frame(&opts.base_frame),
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
        })
    }

    /// The colour topic the rules choose among those seen (Tiago's names first, else any image
    /// topic that is not the glasses'); `None` before one has shown up.
    fn rgb_candidate(&self) -> Option<String> {
        match &self.opts.rgb_topic {
            Some(t) => self.rgb.contains_key(t).then(|| t.clone()),
            None => ["/xtion/rgb/image_raw", "/xtion/rgb/image_rect_color"]
                .iter()
                .map(|t| t.to_string())
                .find(|t| self.rgb.contains_key(t))
                .or_else(|| self.rgb.keys().find(|t| !t.contains("glasses")).cloned()),
        }
    }

    /// Drop the colour images, camera infos and transforms no waiting frame can need: those
    /// older than the oldest waiting depth image (or `newest_ns - HOLD_NS`) by more than
    /// [`HOLD_NS`], keeping the latest one before that on each topic.
    fn drop_older(&mut self, newest_ns: i64) {
        let waiting = self.depth.values().filter_map(|q| q.front()).map(|f| f.header.stamp.to_ns()).min();
        let hold = self.opts.hold_ns;
        let cutoff = waiting.unwrap_or(newest_ns.saturating_sub(hold)).min(newest_ns).saturating_sub(hold);
        for list in self.rgb.values_mut() {
            keep_from_last_before(list, cutoff, RgbMsg::stamp_ns);
        }
        for list in self.infos.values_mut() {
            // The first stays too: a frame before every info takes the first.
            if list.len() > 2 {
                let first = list.remove(0);
                keep_from_last_before(list, cutoff, |i| i.0.stamp.to_ns());
                list.insert(0, first);
            }
        }
        self.tf.drop_before(newest_ns.saturating_sub(hold + TF_CACHE_NS));
    }

    /// The robot frame of depth image `img`: its camera info (the latest at or before it, else
    /// the first), the colour image nearest in time with its own camera and frame, and the poses.
    fn frame(&self, topics: &Topics, img: Image) -> Result<RobotFrame> {
        let (opts, depth_topic, info_topic) = (&self.opts, &topics.depth_topic, &topics.info_topic);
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
        let nearest = self
            .rgb
            .get(&topics.rgb_topic)
            .and_then(|l| l.iter().min_by_key(|r| (r.stamp_ns() - stamp).unsigned_abs()));
        let rgb = match nearest {
            Some(RgbMsg::Raw(img)) => Some(img.clone()),
            Some(RgbMsg::Compressed(v)) => Some(image_from_compressed(v, &topics.rgb_topic)?),
            None => None,
        };
        // The RGB camera: its own camera info (beside its topic), its own frame on TF.
        let (rgb_camera, base_from_rgb) = match &rgb {
            Some(r) => {
                let rs = r.header.stamp.to_ns();
                let info = (self.infos.get(&topics.rgb_info_topic))
                    .and_then(|c| c.iter().rev().find(|c| c.0.stamp.to_ns() <= rs).or_else(|| c.first()));
                let cam = info
                    .map(|(_, i)| CameraModel::from_camera_info(i))
                    .transpose()
                    .map_err(|e| Error::Log { topic: topics.rgb_info_topic.clone(), message: e.to_string() })?;
                (cam, self.tf.lookup(&topics.base_frame, &r.header.frame_id, rs))
            }
            None => (None, None),
        };
        Ok(RobotFrame {
            stamp_ns: stamp,
            base_from_camera: self.tf.lookup(&topics.base_frame, &img.header.frame_id, stamp),
            frame_id: img.header.frame_id,
            depth,
            camera,
            rgb,
            rgb_camera,
            base_from_rgb,
            topic: depth_topic.clone(),
        })
    }

    /// Messages held (depth images waiting, colour images, camera infos), for tests and
    /// diagnostics: bounded by the window, not by the log.
    pub fn held(&self) -> usize {
        self.depth.values().map(VecDeque::len).sum::<usize>()
            + self.rgb.values().map(Vec::len).sum::<usize>()
            + self.infos.values().map(Vec::len).sum::<usize>()
    }

    /// The transforms seen (those still kept).
    pub fn tf(&self) -> &TfBuffer {
        &self.tf
    }

    /// The robot frame results are in: [`LogOptions::base_frame`] when TF knows it, else as
    /// [`TfBuffer::base_frame`] finds it (fixed when the first frame was due).
    pub fn base_frame(&self) -> String {
        match &self.chosen {
            Some(c) => c.base_frame.clone(),
            None => self.tf.base_frame(&self.opts.base_frame),
        }
    }

    /// What was read, with `frames`.
    pub fn into_log(self, frames: Vec<RobotFrame>) -> RobotLog {
        let base_frame = self.base_frame();
        RobotLog { frames, topics: self.topics.into_values().collect(), tf: self.tf, base_frame }
    }
}

/// Drop the items of `list` (in time order) stamped before `cutoff_ns`, except the last of them.
fn keep_from_last_before<T>(list: &mut Vec<T>, cutoff_ns: i64, stamp: impl Fn(&T) -> i64) {
    let before = list.iter().take_while(|x| stamp(x) < cutoff_ns).count();
    if before > 1 {
        list.drain(..before - 1);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::mcapread::ChannelInfo;
    use crate::io::ros2::{self, CameraInfo as InfoMsg, Time};

    fn channel(id: u16, topic: &str, schema: &str, text: String) -> ChannelInfo {
        ChannelInfo {
            id,
            topic: topic.into(),
            message_encoding: "cdr".into(),
            schema_id: id,
            schema_name: schema.into(),
            schema_encoding: "ros2msg".into(),
            schema_data: text.into_bytes(),
        }
    }

    fn image(stamp_ns: i64, encoding: &str, bytes_per_px: u32, fill: u8) -> Vec<u8> {
        let (w, h) = (8u32, 6u32);
        Image {
            header: Header { stamp: Time::from_ns(stamp_ns), frame_id: "cam".into() },
            height: h,
            width: w,
            encoding: encoding.into(),
            is_bigendian: 0,
            step: w * bytes_per_px,
            data: vec![fill; (w * h * bytes_per_px) as usize],
        }
        .encode()
    }

    /// The depth camera's info channel and one message on it (8 x 6 px).
    fn depth_info() -> (ChannelInfo, Vec<u8>) {
        let info = channel(3, "/xtion/depth/camera_info", "sensor_msgs/msg/CameraInfo", ros2::camera_info_schema());
        let k = [4.0, 0.0, 3.5, 0.0, 4.0, 2.5, 0.0, 0.0, 1.0];
        let msg = InfoMsg {
            header: Header { stamp: Time::from_ns(0), frame_id: "cam".into() },
            height: 6,
            width: 8,
            distortion_model: "plumb_bob".into(),
            d: vec![0.0; 5],
            k,
            ..Default::default()
        }
        .encode();
        (info, msg)
    }

    /// A live node's hold (10 ms) and the first three colour images lost: the topics wait for
    /// the colour topic before they are chosen, so every frame is paired (chosen at the first
    /// depth, the run would have had no colour at all).
    #[test]
    fn a_short_hold_waits_for_the_colour_topic_before_choosing() {
        let depth = channel(1, "/xtion/depth/image_raw", "sensor_msgs/msg/Image", ros2::image_schema());
        let rgb = channel(2, "/xtion/rgb/image_raw", "sensor_msgs/msg/Image", ros2::image_schema());
        let (info, info_msg) = depth_info();
        let mut stream = RobotStream::new(LogOptions { hold_ns: 10_000_000, ..LogOptions::default() });
        let (mut newest, mut frames) = (i64::MIN, Vec::new());
        for i in 0..20i64 {
            let t = i * 100_000_000;
            let mut msgs = vec![(&depth, image(t, "16UC1", 2, 0x10))];
            if i == 0 {
                msgs.insert(0, (&info, info_msg.clone()));
            }
            if i >= 3 {
                msgs.push((&rgb, image(t, "rgb8", 3, i as u8)));
            }
            for (ch, data) in &msgs {
                let msg = Message { channel: ch, log_time: 0, data };
                if let Some(stamp) = stream.push(&msg).expect("push") {
                    newest = newest.max(stamp);
                }
                frames.extend(stream.ready(newest, &mut |_, _| true).expect("ready"));
            }
        }
        frames.extend(stream.finish(&mut |_, _| true).expect("finish"));
        // Each frame with the colour image nearest it: its own from the fourth on.
        let own: Vec<i64> = frames
            .iter()
            .filter(|f| f.rgb.as_ref().is_some_and(|c| c.header.stamp.to_ns() == f.stamp_ns))
            .map(|f| f.stamp_ns / 100_000_000)
            .collect();
        assert_eq!(frames.iter().filter(|f| f.rgb.is_some()).count(), 20);
        assert_eq!(own, (3..20).collect::<Vec<_>>());
    }

    /// Depth every 100 ms for 10 s, its colour image 0.5 s late in the log (out of order), one
    /// camera info at the start: every frame is paired with its own colour image, frames come out
    /// only once the log is a second past them, and what is held stays a window's worth.
    #[test]
    fn frames_pair_within_the_window_and_memory_stays_bounded() {
        let depth = channel(1, "/xtion/depth/image_raw", "sensor_msgs/msg/Image", ros2::image_schema());
        let rgb = channel(2, "/xtion/rgb/image_raw", "sensor_msgs/msg/Image", ros2::image_schema());
        let (info, info_msg) = depth_info();
        let step = 100_000_000i64;
        // (log order key, channel, payload): colour 0.5 s behind its depth in the file.
        let mut msgs: Vec<(i64, &ChannelInfo, Vec<u8>)> = vec![(-1, &info, info_msg)];
        for i in 0..100 {
            let t = i * step;
            msgs.push((t, &depth, image(t, "16UC1", 2, 0x10)));
            msgs.push((t + 5 * step, &rgb, image(t, "rgb8", 3, (i % 200) as u8)));
        }
        msgs.sort_by_key(|m| m.0);
        let mut stream = RobotStream::new(LogOptions::default());
        let (mut newest, mut frames, mut most_held) = (i64::MIN, Vec::new(), 0);
        for (_, ch, data) in &msgs {
            let msg = Message { channel: ch, log_time: 0, data };
            if let Some(stamp) = stream.push(&msg).expect("push") {
                newest = newest.max(stamp);
            }
            for f in stream.ready(newest, &mut |_, _| true).expect("ready") {
                assert!(f.stamp_ns + HOLD_NS <= newest, "frame {} handed on at {newest}", f.stamp_ns);
                frames.push(f);
            }
            most_held = most_held.max(stream.held());
        }
        frames.extend(stream.finish(&mut |_, _| true).expect("finish"));
        assert_eq!(frames.len(), 100);
        for (i, f) in frames.iter().enumerate() {
            let rgb = f.rgb.as_ref().expect("colour");
            assert_eq!(rgb.header.stamp.to_ns(), f.stamp_ns, "frame {i} paired with another colour image");
            assert_eq!(rgb.data[0], (i % 200) as u8);
        }
        // A second and a half of depth (15) and colour (20), the camera info: about 40, not 200.
        assert!(most_held <= 45, "held {most_held} messages");
        // The batch reader is the same stream: the same frames.
        let mut log = mcap::Writer::new(std::io::Cursor::new(Vec::new())).expect("writer");
        let mut ids = BTreeMap::new();
        for ch in [&depth, &rgb, &info] {
            let schema = log.add_schema(&ch.schema_name, "ros2msg", &ch.schema_data).expect("schema");
            ids.insert(ch.id, log.add_channel(schema, &ch.topic, "cdr", &BTreeMap::new()).expect("channel"));
        }
        for (t, ch, data) in &msgs {
            let t = (*t).max(0) as u64;
            let header =
                mcap::records::MessageHeader { channel_id: ids[&ch.id], sequence: 0, log_time: t, publish_time: t };
            log.write_to_known_channel(&header, data).expect("write");
        }
        log.finish().expect("finish");
        let bytes = log.into_inner().into_inner();
        let whole = super::super::read_robot_log(&bytes, &LogOptions::default()).expect("read");
        assert_eq!(whole.frames.len(), 100);
        assert!(whole.frames.iter().zip(&frames).all(|(a, b)| a.stamp_ns == b.stamp_ns && a.rgb == b.rgb));
        // Keep one frame a second (what a run's period does): only those are converted.
        let (mut kept, mut last) = (0, None::<i64>);
        let mut period = |s: i64, _| {
            let keep = last.is_none_or(|l| s - l >= 1_000_000_000);
            if keep {
                last = Some(s);
            }
            keep
        };
        super::super::stream_robot_frames(&bytes[..], &LogOptions::default(), &mut period, &mut |_| {
            kept += 1;
            Ok(crate::io::mcapread::Flow::Go)
        })
        .expect("stream");
        assert_eq!(kept, 10);
    }
}
