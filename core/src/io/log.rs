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

use glam::{DAffine3, DQuat, DVec3};

use crate::base::camera::CameraModel;
use crate::base::cloud::{DepthData, DepthImage};
use crate::error::Error;
use crate::io::mcapread::{for_each_message, ChannelInfo, MAX_RECORD_BYTES};
use crate::io::ros2::{Header, Image, Time};
use crate::io::rosmsg::{Schema, Value, Wire};
use crate::Result;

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

/// A transform buffer: static transforms (timeless) and stamped ones per child frame, looked up
/// at a time stamp with linear / spherical interpolation between the neighbouring samples.
#[derive(Debug, Clone, Default)]
pub struct TfBuffer {
    statics: BTreeMap<String, (String, DAffine3)>,
    dynamic: BTreeMap<String, Vec<(i64, String, DAffine3)>>,
}

/// How far outside its samples a dynamic transform is still used, ns (beyond: no transform).
pub const TF_EXTRAPOLATION_NS: i64 = 500_000_000;

impl TfBuffer {
    /// Add `parent_from_child` (static: valid at all times).
    pub fn insert(&mut self, parent: &str, child: &str, stamp_ns: i64, parent_from_child: DAffine3, is_static: bool) {
        if is_static {
            self.statics.insert(child.to_string(), (parent.to_string(), parent_from_child));
        } else {
            let v = self.dynamic.entry(child.to_string()).or_default();
            let at = v.partition_point(|s| s.0 <= stamp_ns);
            v.insert(at, (stamp_ns, parent.to_string(), parent_from_child));
        }
    }

    fn hop(&self, child: &str, stamp_ns: i64) -> Option<(String, DAffine3)> {
        if let Some((p, t)) = self.statics.get(child) {
            return Some((p.clone(), *t));
        }
        let v = self.dynamic.get(child)?;
        let i = v.partition_point(|s| s.0 <= stamp_ns);
        match (i.checked_sub(1).and_then(|j| v.get(j)), v.get(i)) {
            (Some(a), Some(b)) if a.1 == b.1 && b.0 > a.0 => {
                let s = (stamp_ns - a.0) as f64 / (b.0 - a.0) as f64;
                let (qa, qb) = (DQuat::from_mat3(&a.2.matrix3), DQuat::from_mat3(&b.2.matrix3));
                let t = a.2.translation.lerp(b.2.translation, s);
                Some((a.1.clone(), DAffine3::from_rotation_translation(qa.slerp(qb, s).normalize(), t)))
            }
            (Some(a), _) if stamp_ns - a.0 <= TF_EXTRAPOLATION_NS => Some((a.1.clone(), a.2)),
            (None, Some(b)) if b.0 - stamp_ns <= TF_EXTRAPOLATION_NS => Some((b.1.clone(), b.2)),
            _ => None,
        }
    }

    /// Add the transforms of a `tf2_msgs/TFMessage` as a log's reader does (rotation as a
    /// quaternion; transforms that do not make a rotation are left out).
    pub fn insert_message(&mut self, msg: &crate::io::ros2::TfMessage, is_static: bool) {
        for t in &msg.transforms {
            if let Some(a) = affine(t.translation, t.rotation) {
                self.insert(&t.header.frame_id, &t.child_frame_id, t.header.stamp.to_ns(), a, is_static);
            }
        }
    }

    /// `target_from_frame` at `stamp_ns`, walking up from `frame` to `target` (at most 32 hops).
    pub fn lookup(&self, target: &str, frame: &str, stamp_ns: i64) -> Option<DAffine3> {
        let mut t = DAffine3::IDENTITY;
        let mut f = frame.to_string();
        for _ in 0..32 {
            if f == target {
                return Some(t);
            }
            let (parent, a) = self.hop(&f, stamp_ns)?;
            t = a * t;
            f = parent;
        }
        None
    }

    /// Every frame the buffer knows, sorted.
    pub fn frames(&self) -> Vec<String> {
        let mut f: Vec<String> = self
            .statics
            .iter()
            .flat_map(|(c, (p, _))| [c.clone(), p.clone()])
            .chain(
                self.dynamic.iter().flat_map(|(c, v)| std::iter::once(c.clone()).chain(v.iter().map(|s| s.1.clone()))),
            )
            .collect();
        f.sort();
        f.dedup();
        f
    }
}

fn affine(translation: [f64; 3], rotation_xyzw: [f64; 4]) -> Option<DAffine3> {
    let [x, y, z, w] = rotation_xyzw;
    let q = DQuat::from_xyzw(x, y, z, w);
    let n = q.length();
    if !n.is_finite() || n < 1e-6 || !translation.iter().all(|v| v.is_finite()) {
        return None;
    }
    Some(DAffine3::from_rotation_translation(q / n, DVec3::from(translation)))
}

/// The message types the robot log uses, by normalised schema name.
const IMAGE: &str = "sensor_msgs/Image";
const COMPRESSED: &str = "sensor_msgs/CompressedImage";
const CAMERA_INFO: &str = "sensor_msgs/CameraInfo";
const TF_MESSAGE: &str = "tf2_msgs/TFMessage";

fn header_of(v: &Value) -> Header {
    let h = v.get("header");
    Header {
        stamp: Time::from_ns(h.and_then(|h| h.get("stamp")).and_then(Value::as_stamp_ns).unwrap_or(0)),
        frame_id: h.and_then(|h| h.get("frame_id")).and_then(Value::as_str).unwrap_or("").to_string(),
    }
}

fn field<'v>(v: &'v Value, names: &[&str], topic: &str, ty: &str) -> Result<&'v Value> {
    v.any(names)
        .ok_or_else(|| Error::Log { topic: topic.into(), message: format!("{ty} has no field {}", names.join("/")) })
}

fn num(v: &Value, names: &[&str], topic: &str, ty: &str) -> Result<f64> {
    let f = field(v, names, topic, ty)?;
    f.as_f64().ok_or_else(|| Error::Log { topic: topic.into(), message: format!("{ty}.{} is not a number", names[0]) })
}

/// `sensor_msgs/Image` from a decoded value (ROS 1 or ROS 2).
pub fn image_from_value(v: &Value, topic: &str) -> Result<Image> {
    let img = Image {
        header: header_of(v),
        height: num(v, &["height"], topic, IMAGE)? as u32,
        width: num(v, &["width"], topic, IMAGE)? as u32,
        encoding: field(v, &["encoding"], topic, IMAGE)?.as_str().unwrap_or("").to_string(),
        is_bigendian: num(v, &["is_bigendian"], topic, IMAGE)? as u8,
        step: num(v, &["step"], topic, IMAGE)? as u32,
        data: field(v, &["data"], topic, IMAGE)?.as_bytes().unwrap_or(&[]).to_vec(),
    };
    let need = u64::from(img.step) * u64::from(img.height);
    if (img.data.len() as u64) < need {
        return Err(Error::Log {
            topic: topic.into(),
            message: format!(
                "image data {} bytes but step {} x height {} = {need}",
                img.data.len(),
                img.step,
                img.height
            ),
        });
    }
    Ok(img)
}

/// `sensor_msgs/CompressedImage` (`jpeg`, `png`; ROS's `rgb8; jpeg compressed bgr8` too) decoded
/// to an `rgb8` [`Image`]. Depth (`compressedDepth`) is not supported and says so.
pub fn image_from_compressed(v: &Value, topic: &str) -> Result<Image> {
    let bad = |message: String| Error::Log { topic: topic.into(), message };
    let format = field(v, &["format"], topic, COMPRESSED)?.as_str().unwrap_or("").to_lowercase();
    let data = field(v, &["data"], topic, COMPRESSED)?.as_bytes().unwrap_or(&[]);
    let header = header_of(v);
    if format.contains("compresseddepth") {
        return Err(bad(format!("CompressedImage format {format:?}: compressedDepth is not supported")));
    }
    let (width, height, rgb) = rgb_from_compressed(data, &format).map_err(|e| match e {
        Error::Log { message, .. } => bad(message),
        other => other,
    })?;
    // ROS's image_transport names the *source* encoding: "bgr8; jpeg compressed bgr8" still
    // decodes to RGB here, since JPEG stores colour, not channel order.
    Ok(Image { header, height, width, encoding: "rgb8".into(), is_bigendian: 0, step: 3 * width, data: rgb })
}

/// Decode JPEG or PNG bytes to RGB8 (`format` is a hint: `jpeg`, `png`; the magic bytes decide
/// otherwise). Images over 16384 px on a side are refused.
pub fn rgb_from_compressed(data: &[u8], format: &str) -> Result<(u32, u32, Vec<u8>)> {
    let format = format.to_lowercase();
    let bad = |message: String| Error::Log { topic: "-".into(), message };
    let (width, height, rgb) = if format.contains("jpeg") || format.contains("jpg") || data.starts_with(&[0xff, 0xd8]) {
        let opts = zune_core::options::DecoderOptions::default()
            .jpeg_set_out_colorspace(zune_core::colorspace::ColorSpace::RGB)
            .set_max_width(16_384)
            .set_max_height(16_384);
        let mut dec = zune_jpeg::JpegDecoder::new_with_options(zune_core::bytestream::ZCursor::new(data), opts);
        let px = dec.decode().map_err(|e| bad(format!("JPEG: {e:?}")))?;
        let info = dec.info().ok_or_else(|| bad("JPEG: no header".into()))?;
        (u32::from(info.width), u32::from(info.height), px)
    } else if format.contains("png") || data.starts_with(b"\x89PNG") {
        let mut dec = png::Decoder::new(std::io::Cursor::new(data));
        dec.set_transformations(png::Transformations::EXPAND | png::Transformations::STRIP_16);
        let mut reader = dec.read_info().map_err(|e| bad(format!("PNG: {e}")))?;
        let (w, h) = (reader.info().width, reader.info().height);
        if u64::from(w) * u64::from(h) > 16_384 * 16_384 {
            return Err(bad(format!("PNG {w}x{h} is too large")));
        }
        let mut buf = vec![0; reader.output_buffer_size().unwrap_or(0)];
        let out = reader.next_frame(&mut buf).map_err(|e| bad(format!("PNG: {e}")))?;
        let px = buf.get(..out.buffer_size()).unwrap_or(&[]);
        let rgb: Vec<u8> = match out.color_type {
            png::ColorType::Rgb => px.to_vec(),
            png::ColorType::Rgba => px.chunks_exact(4).flat_map(|p| [p[0], p[1], p[2]]).collect(),
            png::ColorType::Grayscale => px.iter().flat_map(|&g| [g, g, g]).collect(),
            png::ColorType::GrayscaleAlpha => px.chunks_exact(2).flat_map(|p| [p[0], p[0], p[0]]).collect(),
            png::ColorType::Indexed => return Err(bad("PNG: indexed colour after expansion".into())),
        };
        (w, h, rgb)
    } else {
        return Err(bad(format!("CompressedImage format {format:?} (expected jpeg or png)")));
    };
    Ok((width, height, rgb))
}

/// An 8-bit colour or grey image as tightly packed `rgb8` (`bgr8` swapped, alpha dropped, `mono8`
/// replicated, row padding removed).
pub fn rgb8_from_image(img: &Image, topic: &str) -> Result<Image> {
    let (w, h, step) = (img.width as usize, img.height as usize, img.step as usize);
    let (bpp, order): (usize, [usize; 3]) = match img.encoding.as_str() {
        "rgb8" => (3, [0, 1, 2]),
        "bgr8" => (3, [2, 1, 0]),
        "rgba8" => (4, [0, 1, 2]),
        "bgra8" => (4, [2, 1, 0]),
        "mono8" => (1, [0, 0, 0]),
        other => {
            return Err(Error::Log { topic: topic.into(), message: format!("colour encoding {other:?} is not read") })
        }
    };
    if step < w * bpp || img.data.len() < step * h {
        return Err(Error::Log {
            topic: topic.into(),
            message: format!("{} image {w}x{h}: step {step}, {} bytes", img.encoding, img.data.len()),
        });
    }
    let mut data = Vec::with_capacity(w * h * 3);
    for y in 0..h {
        let row = img.data.get(y * step..y * step + w * bpp).unwrap_or(&[]);
        for px in row.chunks_exact(bpp) {
            data.extend(order.map(|c| px.get(c).copied().unwrap_or(0)));
        }
    }
    Ok(Image {
        header: img.header.clone(),
        height: img.height,
        width: img.width,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: img.width * 3,
        data,
    })
}

/// `sensor_msgs/CameraInfo` (ROS 1 `K D R P`, ROS 2 `k d r p`) as the camera module's struct.
pub fn camera_info_from_value(v: &Value, topic: &str) -> Result<(Header, crate::base::camera::CameraInfo)> {
    let k = field(v, &["k", "K"], topic, CAMERA_INFO)?.as_f64s().unwrap_or_default();
    let k: [f64; 9] = k.try_into().map_err(|k: Vec<f64>| Error::Log {
        topic: topic.into(),
        message: format!("CameraInfo.K has {} values, not 9", k.len()),
    })?;
    Ok((
        header_of(v),
        crate::base::camera::CameraInfo {
            width: num(v, &["width"], topic, CAMERA_INFO)? as u32,
            height: num(v, &["height"], topic, CAMERA_INFO)? as u32,
            distortion_model: field(v, &["distortion_model"], topic, CAMERA_INFO)?.as_str().unwrap_or("").to_string(),
            d: field(v, &["d", "D"], topic, CAMERA_INFO)?.as_f64s().unwrap_or_default(),
            k,
        },
    ))
}

/// The transforms of a `tf2_msgs/TFMessage`: `(parent, child, stamp ns, parent_from_child)`.
pub fn transforms_from_value(v: &Value, topic: &str) -> Result<Vec<(String, String, i64, DAffine3)>> {
    let list = field(v, &["transforms"], topic, TF_MESSAGE)?.as_array().unwrap_or(&[]);
    let mut out = Vec::with_capacity(list.len());
    for t in list {
        let h = header_of(t);
        let child = t.get("child_frame_id").and_then(Value::as_str).unwrap_or("").to_string();
        let tr = t.get("transform");
        let xyz = |v: Option<&Value>, names: [&str; 3]| {
            names.map(|n| v.and_then(|v| v.get(n)).and_then(Value::as_f64).unwrap_or(f64::NAN))
        };
        let translation = xyz(tr.and_then(|t| t.get("translation")), ["x", "y", "z"]);
        let r = tr.and_then(|t| t.get("rotation"));
        let [x, y, z] = xyz(r, ["x", "y", "z"]);
        let w = r.and_then(|r| r.get("w")).and_then(Value::as_f64).unwrap_or(f64::NAN);
        if let Some(a) = affine(translation, [x, y, z, w]) {
            out.push((h.frame_id, child, h.stamp.to_ns(), a));
        }
    }
    Ok(out)
}

/// Parsed schemas of a log, by schema id, with their wire format.
#[derive(Debug, Default)]
struct Schemas {
    parsed: BTreeMap<u16, Option<(Schema, Wire)>>,
}

impl Schemas {
    /// The schema of `ch` when it is a ROS message in a wire format we read; `Ok(None)` for
    /// other channels (JSON, protobuf, ...). A broken ROS schema is an error.
    fn of(&mut self, ch: &ChannelInfo) -> Result<Option<&(Schema, Wire)>> {
        if ch.schema_id == 0 {
            return Ok(None);
        }
        if let std::collections::btree_map::Entry::Vacant(slot) = self.parsed.entry(ch.schema_id) {
            let wire = match (ch.schema_encoding.as_str(), ch.message_encoding.as_str()) {
                ("ros1msg", "ros1") => Some(Wire::Ros1),
                ("ros2msg", "cdr") => Some(Wire::Cdr),
                _ => None,
            };
            let parsed = match wire {
                Some(w) => {
                    let text = String::from_utf8_lossy(&ch.schema_data);
                    let schema = Schema::parse(&ch.schema_name, &text)
                        .map_err(|e| Error::Log { topic: ch.topic.clone(), message: e.to_string() })?;
                    Some((schema, w))
                }
                None => None,
            };
            slot.insert(parsed);
        }
        Ok(self.parsed.get(&ch.schema_id).and_then(Option::as_ref))
    }
}

/// Read robot frames from MCAP bytes (ROS 1 or ROS 2 messages, decoded from the log's own
/// schemas). Errors name the topic and what is wrong; a log without depth images is an error,
/// not an empty result.
pub fn read_robot_log(bytes: &[u8], opts: &LogOptions) -> Result<RobotLog> {
    let mut topics: BTreeMap<String, TopicInfo> = BTreeMap::new();
    let mut depth_msgs: BTreeMap<String, Vec<Image>> = BTreeMap::new();
    // Compressed images stay compressed until one is paired with a depth frame: a log with a
    // glasses video holds hundreds of them.
    let mut rgb_msgs: BTreeMap<String, Vec<RgbMsg>> = BTreeMap::new();
    let mut infos: BTreeMap<String, Vec<(Header, crate::base::camera::CameraInfo)>> = BTreeMap::new();
    let mut tf = TfBuffer::default();
    let mut schemas = Schemas::default();
    for_each_message(bytes, opts.record_length_limit, |msg| {
        let ch = msg.channel;
        let schema_name = ch.schema_name.clone();
        let entry = topics.entry(ch.topic.clone()).or_insert_with(|| TopicInfo {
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
        match schema.name.as_str() {
            IMAGE => {
                let img = image_from_value(&v, topic)?;
                let is_depth = match &opts.depth_topic {
                    Some(t) => t == topic,
                    None => matches!(img.encoding.as_str(), "16UC1" | "32FC1" | "mono16"),
                };
                if is_depth {
                    let list = depth_msgs.entry(topic.to_string()).or_default();
                    if list.len() < opts.max_frames {
                        list.push(img);
                    }
                } else if opts.rgb_topic.as_deref().is_none_or(|t| t == topic)
                    && matches!(img.encoding.as_str(), "rgb8" | "bgr8" | "rgba8" | "bgra8" | "mono8")
                {
                    rgb_msgs.entry(topic.to_string()).or_default().push(RgbMsg::Raw(rgb8_from_image(&img, topic)?));
                }
            }
            COMPRESSED if opts.rgb_topic.as_deref().is_none_or(|t| t == topic) => {
                rgb_msgs.entry(topic.to_string()).or_default().push(RgbMsg::Compressed(v));
            }
            CAMERA_INFO => infos.entry(topic.to_string()).or_default().push(camera_info_from_value(&v, topic)?),
            TF_MESSAGE => {
                let is_static = topic.ends_with("tf_static");
                for (parent, child, stamp, a) in transforms_from_value(&v, topic)? {
                    tf.insert(&parent, &child, stamp, a, is_static);
                }
            }
            _ => {}
        }
        Ok(())
    })?;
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
    let rgb_list: Vec<RgbMsg> = rgb_msgs.remove(&rgb_topic).unwrap_or_default();
    let mut frames = Vec::new();
    for img in depth_msgs.remove(&depth_topic).unwrap_or_default() {
        // camera_info beside the image topic: /ns/depth/image_raw -> /ns/depth/camera_info.
        let info_topic = match &opts.camera_info_topic {
            Some(t) => t.clone(),
            None => depth_topic.rsplit_once('/').map(|(ns, _)| format!("{ns}/camera_info")).unwrap_or_default(),
        };
        let stamp = img.header.stamp.to_ns();
        let candidates = infos
            .get(&info_topic)
            .or_else(|| if opts.camera_info_topic.is_none() { infos.values().next() } else { None })
            .ok_or_else(|| Error::Log {
                topic: depth_topic.clone(),
                message: format!(
                    "no sensor_msgs/CameraInfo on {info_topic} (camera info topics: {:?})",
                    infos.keys().collect::<Vec<_>>()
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
        let depth = depth_from_image(&img, &depth_topic)?;
        let rgb = match rgb_list.iter().min_by_key(|r| (r.stamp_ns() - stamp).unsigned_abs()) {
            Some(RgbMsg::Raw(img)) => Some(img.clone()),
            Some(RgbMsg::Compressed(v)) => Some(image_from_compressed(v, &rgb_topic)?),
            None => None,
        };
        // The RGB camera: its own camera info (beside its topic), its own frame on TF.
        let rgb_info_topic = {
            let base = rgb_topic.strip_suffix("/compressed").unwrap_or(&rgb_topic);
            base.rsplit_once('/').map(|(ns, _)| format!("{ns}/camera_info")).unwrap_or_default()
        };
        let (rgb_camera, base_from_rgb) = match &rgb {
            Some(r) => {
                let rs = r.header.stamp.to_ns();
                let info = infos
                    .get(&rgb_info_topic)
                    .and_then(|c| c.iter().rev().find(|c| c.0.stamp.to_ns() <= rs).or_else(|| c.first()));
                let cam = info
                    .map(|(_, i)| CameraModel::from_camera_info(i))
                    .transpose()
                    .map_err(|e| Error::Log { topic: rgb_info_topic.clone(), message: e.to_string() })?;
                (cam, tf.lookup(&opts.base_frame, &r.header.frame_id, rs))
            }
            None => (None, None),
        };
        frames.push(RobotFrame {
            stamp_ns: stamp,
            base_from_camera: tf.lookup(&opts.base_frame, &img.header.frame_id, stamp),
            frame_id: img.header.frame_id,
            depth,
            camera,
            rgb,
            rgb_camera,
            base_from_rgb,
            topic: depth_topic.clone(),
        });
    }
    Ok(RobotLog { frames, topics, tf })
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
                let (w, h, rgb) = rgb_from_compressed(data, format).map_err(|e| match e {
                    Error::Log { message, .. } => Error::Log { topic: topic.into(), message },
                    other => other,
                })?;
                return crate::base::image::RgbImage::new(w, h, rgb);
            }
            RgbData::Raw(img) => rgb8_from_image(img, topic)?,
            #[cfg(feature = "native")]
            RgbData::File(path) => {
                let bytes =
                    std::fs::read(path).map_err(|error| Error::Io { path: path.display().to_string(), error })?;
                let hint = path.extension().and_then(|e| e.to_str()).unwrap_or("");
                let (w, h, rgb) = rgb_from_compressed(&bytes, hint)
                    .map_err(|e| Error::Log { topic: path.display().to_string(), message: e.to_string() })?;
                return crate::base::image::RgbImage::new(w, h, rgb);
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
