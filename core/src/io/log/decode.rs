//! Messages decoded from a log's own schemas into our types: images (raw and compressed),
//! depth, camera info, transforms.

use std::collections::BTreeMap;

use glam::DAffine3;

use super::tf::*;
use crate::base::cloud::{DepthData, DepthImage};
use crate::base::image::RgbImage;
use crate::error::Error;
use crate::io::mcapread::ChannelInfo;
use crate::io::ros2::{Header, Image, Time};
use crate::io::rosmsg::{Schema, Value, Wire};
use crate::Result;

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

/// The message types the robot log uses, by normalised schema name.
pub(super) const IMAGE: &str = "sensor_msgs/Image";

pub(super) const COMPRESSED: &str = "sensor_msgs/CompressedImage";

pub(super) const CAMERA_INFO: &str = "sensor_msgs/CameraInfo";

pub(super) const TF_MESSAGE: &str = "tf2_msgs/TFMessage";

pub(super) fn header_of(v: &Value) -> Header {
    let h = v.get("header");
    Header {
        stamp: Time::from_ns(h.and_then(|h| h.get("stamp")).and_then(Value::as_stamp_ns).unwrap_or(0)),
        frame_id: h.and_then(|h| h.get("frame_id")).and_then(Value::as_str).unwrap_or("").to_string(),
    }
}

pub(super) fn field<'v>(v: &'v Value, names: &[&str], topic: &str, ty: &str) -> Result<&'v Value> {
    v.any(names)
        .ok_or_else(|| Error::Log { topic: topic.into(), message: format!("{ty} has no field {}", names.join("/")) })
}

pub(super) fn num(v: &Value, names: &[&str], topic: &str, ty: &str) -> Result<f64> {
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
    let rgb = rgb_from_compressed(data, &format).map_err(|e| match e {
        Error::Log { message, .. } => bad(message),
        other => other,
    })?;
    let (width, height) = (rgb.width_px, rgb.height_px);
    // ROS's image_transport names the *source* encoding: "bgr8; jpeg compressed bgr8" still
    // decodes to RGB here, since JPEG stores colour, not channel order.
    Ok(Image { header, height, width, encoding: "rgb8".into(), is_bigendian: 0, step: 3 * width, data: rgb.data })
}

/// Decode JPEG or PNG bytes to RGB8 (`format` is a hint: `jpeg`, `png`; the magic bytes decide
/// otherwise). Images over 16384 px on a side are refused.
pub fn rgb_from_compressed(data: &[u8], format: &str) -> Result<RgbImage> {
    let format = format.to_lowercase();
    let bad = |message: String| Error::Log { topic: "-".into(), message };
    let (width, height, rgb) = if format.contains("jpeg") || format.contains("jpg") || data.starts_with(&[0xff, 0xd8]) {
        // A JPEG ends with its end-of-image marker (padding after it allowed); without one the
        // decoder fills the missing rows with grey and says nothing.
        let tail = &data[data.len().saturating_sub(64)..];
        if !tail.windows(2).any(|w| w == [0xff, 0xd9]) {
            return Err(bad(format!("JPEG of {} bytes is truncated: no end-of-image marker", data.len())));
        }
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
    RgbImage::new(width, height, rgb)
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

/// One transform of a TF message.
#[derive(Debug, Clone)]
pub struct Transform {
    /// The parent frame.
    pub parent: String,
    /// The child frame.
    pub child: String,
    /// Its stamp, ns.
    pub stamp_ns: i64,
    /// `parent_from_child`, or why it is not a rigid transform.
    pub parent_from_child: std::result::Result<DAffine3, String>,
}

/// The transforms of a `tf2_msgs/TFMessage`: `(parent, child, stamp ns, parent_from_child)`.
pub fn transforms_from_value(v: &Value, topic: &str) -> Result<Vec<Transform>> {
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
        out.push(Transform {
            parent: h.frame_id,
            child,
            stamp_ns: h.stamp.to_ns(),
            parent_from_child: affine(translation, [x, y, z, w]),
        });
    }
    Ok(out)
}

/// Parsed schemas of a log, by schema id, with their wire format.
#[derive(Debug, Default)]
pub(super) struct Schemas {
    parsed: BTreeMap<u16, Option<(Schema, Wire)>>,
}

impl Schemas {
    /// The schema of `ch` when it is a ROS message in a wire format we read; `Ok(None)` for
    /// other channels (JSON, protobuf, ...). A broken ROS schema is an error.
    pub(super) fn of(&mut self, ch: &ChannelInfo) -> Result<Option<&(Schema, Wire)>> {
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
