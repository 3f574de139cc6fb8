//! ROS 2 messages in CDR (little-endian, XCDR1 as rosbag2 and Foxglove write it) and their
//! `ros2msg` schema texts: `sensor_msgs/msg/Image`, `sensor_msgs/msg/CameraInfo`,
//! `tf2_msgs/msg/TFMessage`.
//!
//! Encoding: a 4-byte encapsulation header (`00 01 00 00` = CDR little-endian), then the fields,
//! each aligned to its own size counted from the end of the header; strings are a `u32` length
//! that includes the terminating NUL, the bytes and the NUL; sequences a `u32` count and the
//! elements. The reader checks every length against the bytes left, so a truncated or lying
//! message is an error naming the type, the field and the offset, never a panic or a huge
//! allocation.

use crate::error::Error;
use crate::Result;

/// `builtin_interfaces/msg/Time`.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Time {
    /// Seconds.
    pub sec: i32,
    /// Nanoseconds, `< 1e9`.
    pub nanosec: u32,
}

impl Time {
    /// From nanoseconds since the epoch (saturating outside the `i32` seconds range).
    pub fn from_ns(ns: i64) -> Self {
        let sec = ns.div_euclid(1_000_000_000);
        Self {
            sec: sec.clamp(i64::from(i32::MIN), i64::from(i32::MAX)) as i32,
            nanosec: ns.rem_euclid(1_000_000_000) as u32,
        }
    }
    /// Nanoseconds since the epoch.
    pub fn to_ns(self) -> i64 {
        i64::from(self.sec) * 1_000_000_000 + i64::from(self.nanosec)
    }
}

/// `std_msgs/msg/Header`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Header {
    /// Stamp.
    pub stamp: Time,
    /// Frame of the data.
    pub frame_id: String,
}

/// `sensor_msgs/msg/Image`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Image {
    /// Header (`frame_id` = the optical frame).
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// `rgb8`, `bgr8`, `mono8`, `16UC1`, `32FC1`, ...
    pub encoding: String,
    /// 1 if the data is big-endian.
    pub is_bigendian: u8,
    /// Bytes per row.
    pub step: u32,
    /// Pixels.
    pub data: Vec<u8>,
}

/// `sensor_msgs/msg/CameraInfo` (ROS 2 field names).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct CameraInfo {
    /// Header.
    pub header: Header,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// `plumb_bob`, `rational_polynomial`, ...
    pub distortion_model: String,
    /// Distortion coefficients.
    pub d: Vec<f64>,
    /// Intrinsics, row-major 3x3.
    pub k: [f64; 9],
    /// Rectification rotation.
    pub r: [f64; 9],
    /// Projection, row-major 3x4.
    pub p: [f64; 12],
    /// Binning.
    pub binning_x: u32,
    /// Binning.
    pub binning_y: u32,
    /// Region of interest `[x_offset, y_offset, height, width]` and `do_rectify`.
    pub roi: ([u32; 4], bool),
}

/// `geometry_msgs/msg/TransformStamped`: `header.frame_id` is the parent, the transform maps
/// child-frame points into the parent frame (`parent_from_child`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TransformStamped {
    /// Header; `frame_id` = parent.
    pub header: Header,
    /// Child frame.
    pub child_frame_id: String,
    /// Translation, m.
    pub translation: [f64; 3],
    /// Rotation quaternion `[x, y, z, w]`.
    pub rotation: [f64; 4],
}

/// `tf2_msgs/msg/TFMessage`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TfMessage {
    /// Transforms.
    pub transforms: Vec<TransformStamped>,
}

const SEP: &str = "================================================================================\n";
const TIME_DEF: &str = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec\n";
const HEADER_DEF: &str = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id\n";

/// `ros2msg` schema text of `sensor_msgs/msg/Image`, dependencies appended.
pub fn image_schema() -> String {
    format!(
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n{SEP}{HEADER_DEF}{SEP}{TIME_DEF}"
    )
}

/// `ros2msg` schema text of `sensor_msgs/msg/CompressedImage`.
pub fn compressed_image_schema() -> String {
    format!("std_msgs/Header header\nstring format\nuint8[] data\n{SEP}{HEADER_DEF}{SEP}{TIME_DEF}")
}

/// `ros2msg` schema text of `gazepick_msgs/msg/Gaze` (one gaze sample in scene-camera pixels;
/// docs/FORMATS.md).
pub fn gaze_schema() -> String {
    format!("std_msgs/Header header\nfloat32 x_px\nfloat32 y_px\nbool worn\n{SEP}{HEADER_DEF}{SEP}{TIME_DEF}")
}

/// `ros2msg` schema text of `sensor_msgs/msg/CameraInfo`.
pub fn camera_info_schema() -> String {
    format!(
        "std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\nuint32 binning_y\nsensor_msgs/RegionOfInterest roi\n{SEP}{HEADER_DEF}{SEP}{TIME_DEF}{SEP}MSG: sensor_msgs/RegionOfInterest\nuint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n"
    )
}

/// `ros2msg` schema text of `tf2_msgs/msg/TFMessage`.
pub fn tf_message_schema() -> String {
    format!(
        "geometry_msgs/TransformStamped[] transforms\n{SEP}MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n{SEP}{HEADER_DEF}{SEP}{TIME_DEF}{SEP}MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n{SEP}MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n{SEP}MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n"
    )
}

/// CDR little-endian writer.
#[derive(Debug, Default)]
pub struct CdrWriter {
    buf: Vec<u8>,
}

impl CdrWriter {
    /// A writer with the encapsulation header written.
    pub fn new() -> Self {
        Self { buf: vec![0x00, 0x01, 0x00, 0x00] }
    }
    fn align(&mut self, n: usize) {
        while !(self.buf.len() - 4).is_multiple_of(n) {
            self.buf.push(0);
        }
    }
    /// `uint8` / `bool`.
    pub fn u8(&mut self, v: u8) {
        self.buf.push(v);
    }
    /// `uint32`.
    pub fn u32(&mut self, v: u32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// `int32`.
    pub fn i32(&mut self, v: i32) {
        self.align(4);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// `float32`.
    pub fn f32(&mut self, v: f32) {
        self.u32(v.to_bits());
    }
    /// `float64`.
    pub fn f64(&mut self, v: f64) {
        self.align(8);
        self.buf.extend_from_slice(&v.to_le_bytes());
    }
    /// `string`.
    pub fn string(&mut self, s: &str) {
        self.u32(s.len() as u32 + 1);
        self.buf.extend_from_slice(s.as_bytes());
        self.buf.push(0);
    }
    /// `uint8[]`.
    pub fn bytes(&mut self, b: &[u8]) {
        self.u32(b.len() as u32);
        self.buf.extend_from_slice(b);
    }
    fn header(&mut self, h: &Header) {
        self.i32(h.stamp.sec);
        self.u32(h.stamp.nanosec);
        self.string(&h.frame_id);
    }
    /// The message bytes.
    pub fn finish(self) -> Vec<u8> {
        self.buf
    }
}

/// CDR little-endian reader over one message.
#[derive(Debug)]
pub struct CdrReader<'a> {
    buf: &'a [u8],
    pos: usize,
    message_type: &'static str,
}

impl<'a> CdrReader<'a> {
    /// Check the encapsulation header (CDR little-endian only) and start after it.
    pub fn new(buf: &'a [u8], message_type: &'static str) -> Result<Self> {
        let r = Self { buf, pos: 4, message_type };
        match buf.get(..4) {
            Some([0x00, 0x01, _, _]) => Ok(r),
            Some([0x00, 0x00, _, _]) => Err(r.err("encapsulation", "big-endian CDR is not supported".into())),
            Some(h) => Err(r.err("encapsulation", format!("unknown encapsulation header {h:02x?}"))),
            None => Err(r.err("encapsulation", format!("message of {} bytes has no header", buf.len()))),
        }
    }
    fn err(&self, field: &'static str, message: String) -> Error {
        Error::Cdr { message_type: self.message_type, field, offset: self.pos, message }
    }
    fn take(&mut self, n: usize, field: &'static str) -> Result<&'a [u8]> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.buf.len());
        match end {
            Some(e) => {
                let s = self.buf.get(self.pos..e).unwrap_or(&[]);
                self.pos = e;
                Ok(s)
            }
            None => Err(self
                .err(field, format!("needs {n} bytes, {} left (truncated)", self.buf.len().saturating_sub(self.pos)))),
        }
    }
    fn align(&mut self, n: usize, field: &'static str) -> Result<()> {
        let pad = (n - (self.pos - 4) % n) % n;
        self.take(pad, field).map(|_| ())
    }
    /// `uint8`.
    pub fn u8(&mut self, field: &'static str) -> Result<u8> {
        Ok(self.take(1, field)?.first().copied().unwrap_or(0))
    }
    /// `uint32`.
    pub fn u32(&mut self, field: &'static str) -> Result<u32> {
        self.align(4, field)?;
        let b = self.take(4, field)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    /// `int32`.
    pub fn i32(&mut self, field: &'static str) -> Result<i32> {
        Ok(self.u32(field)? as i32)
    }
    /// `float32`.
    pub fn f32(&mut self, field: &'static str) -> Result<f32> {
        Ok(f32::from_bits(self.u32(field)?))
    }
    /// `float64`.
    pub fn f64(&mut self, field: &'static str) -> Result<f64> {
        self.align(8, field)?;
        let b = self.take(8, field)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(f64::from_le_bytes(a))
    }
    /// `string` (UTF-8, NUL-terminated inside its length).
    pub fn string(&mut self, field: &'static str) -> Result<String> {
        let n = self.u32(field)? as usize;
        let b = self.take(n, field)?;
        let b = b.strip_suffix(&[0]).unwrap_or(b);
        String::from_utf8(b.to_vec()).map_err(|_| self.err(field, "string is not UTF-8".into()))
    }
    /// `uint8[]`.
    pub fn bytes(&mut self, field: &'static str) -> Result<Vec<u8>> {
        let n = self.u32(field)? as usize;
        Ok(self.take(n, field)?.to_vec())
    }
    /// A sequence count, checked against the bytes left (each element at least `min_size`).
    pub fn count(&mut self, field: &'static str, min_size: usize) -> Result<usize> {
        let n = self.u32(field)? as usize;
        let left = self.buf.len().saturating_sub(self.pos);
        if n.saturating_mul(min_size.max(1)) > left {
            return Err(self.err(field, format!("sequence of {n} elements cannot fit in the {left} bytes left")));
        }
        Ok(n)
    }
    fn header(&mut self) -> Result<Header> {
        let sec = self.i32("header.stamp.sec")?;
        let nanosec = self.u32("header.stamp.nanosec")?;
        Ok(Header { stamp: Time { sec, nanosec }, frame_id: self.string("header.frame_id")? })
    }
}

/// `sensor_msgs/msg/CompressedImage`.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CompressedImage {
    /// Header (`frame_id` = the optical frame).
    pub header: Header,
    /// `jpeg` or `png` (ROS also writes `rgb8; jpeg compressed bgr8`).
    pub format: String,
    /// The compressed bytes.
    pub data: Vec<u8>,
}

impl CompressedImage {
    /// Encode as CDR.
    pub fn encode(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        w.header(&self.header);
        w.string(&self.format);
        w.bytes(&self.data);
        w.finish()
    }
    /// Decode from CDR.
    pub fn decode(buf: &[u8]) -> Result<Self> {
        let mut r = CdrReader::new(buf, "sensor_msgs/msg/CompressedImage")?;
        Ok(Self { header: r.header()?, format: r.string("format")?, data: r.bytes("data")? })
    }
}

/// `gazepick_msgs/msg/Gaze`: one gaze sample, scene-camera pixels (distorted image).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Gaze {
    /// Header: the sample's stamp; `frame_id` = the scene camera's optical frame.
    pub header: Header,
    /// Gaze point, px (NaN: none).
    pub x_px: f32,
    /// See `x_px`.
    pub y_px: f32,
    /// The glasses were worn.
    pub worn: bool,
}

impl Gaze {
    /// Encode as CDR.
    pub fn encode(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        w.header(&self.header);
        w.f32(self.x_px);
        w.f32(self.y_px);
        w.u8(u8::from(self.worn));
        w.finish()
    }
    /// Decode from CDR.
    pub fn decode(buf: &[u8]) -> Result<Self> {
        let mut r = CdrReader::new(buf, "gazepick_msgs/msg/Gaze")?;
        let header = r.header()?;
        let x_px = r.f32("x_px")?;
        let y_px = r.f32("y_px")?;
        let worn = match r.u8("worn")? {
            0 => false,
            1 => true,
            v => return Err(r.err("worn", format!("bool byte {v} is neither 0 nor 1"))),
        };
        Ok(Self { header, x_px, y_px, worn })
    }
}

impl Image {
    /// Encode as CDR.
    pub fn encode(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        w.header(&self.header);
        w.u32(self.height);
        w.u32(self.width);
        w.string(&self.encoding);
        w.u8(self.is_bigendian);
        w.u32(self.step);
        w.bytes(&self.data);
        w.finish()
    }
    /// Decode from CDR; checks `step * height` against the data.
    pub fn decode(buf: &[u8]) -> Result<Self> {
        let mut r = CdrReader::new(buf, "sensor_msgs/msg/Image")?;
        let header = r.header()?;
        let height = r.u32("height")?;
        let width = r.u32("width")?;
        let encoding = r.string("encoding")?;
        let is_bigendian = r.u8("is_bigendian")?;
        let step = r.u32("step")?;
        let data = r.bytes("data")?;
        let need = u64::from(step) * u64::from(height);
        if (data.len() as u64) < need {
            return Err(r.err("data", format!("{} bytes but step {step} x height {height} = {need}", data.len())));
        }
        Ok(Self { header, height, width, encoding, is_bigendian, step, data })
    }
}

impl CameraInfo {
    /// Encode as CDR.
    pub fn encode(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        w.header(&self.header);
        w.u32(self.height);
        w.u32(self.width);
        w.string(&self.distortion_model);
        w.u32(self.d.len() as u32);
        for v in self.d.iter().chain(&self.k).chain(&self.r).chain(&self.p) {
            w.f64(*v);
        }
        w.u32(self.binning_x);
        w.u32(self.binning_y);
        for v in self.roi.0 {
            w.u32(v);
        }
        w.u8(u8::from(self.roi.1));
        w.finish()
    }
    /// Decode from CDR.
    pub fn decode(buf: &[u8]) -> Result<Self> {
        let mut r = CdrReader::new(buf, "sensor_msgs/msg/CameraInfo")?;
        let header = r.header()?;
        let height = r.u32("height")?;
        let width = r.u32("width")?;
        let distortion_model = r.string("distortion_model")?;
        let nd = r.count("d", 8)?;
        let d = (0..nd).map(|_| r.f64("d")).collect::<Result<Vec<_>>>()?;
        let mut k = [0.0; 9];
        let mut rr = [0.0; 9];
        let mut p = [0.0; 12];
        for v in &mut k {
            *v = r.f64("k")?;
        }
        for v in &mut rr {
            *v = r.f64("r")?;
        }
        for v in &mut p {
            *v = r.f64("p")?;
        }
        let binning_x = r.u32("binning_x")?;
        let binning_y = r.u32("binning_y")?;
        let mut roi = [0u32; 4];
        for v in &mut roi {
            *v = r.u32("roi")?;
        }
        let rect = r.u8("roi.do_rectify")? != 0;
        Ok(Self { header, height, width, distortion_model, d, k, r: rr, p, binning_x, binning_y, roi: (roi, rect) })
    }

    /// As the core's JSON-facing camera info, for [`crate::base::camera::CameraModel::from_camera_info`].
    pub fn to_camera_info(&self) -> crate::base::camera::CameraInfo {
        crate::base::camera::CameraInfo {
            width: self.width,
            height: self.height,
            distortion_model: self.distortion_model.clone(),
            d: self.d.clone(),
            k: self.k,
        }
    }
}

impl TfMessage {
    /// Encode as CDR.
    pub fn encode(&self) -> Vec<u8> {
        let mut w = CdrWriter::new();
        w.u32(self.transforms.len() as u32);
        for t in &self.transforms {
            w.header(&t.header);
            w.string(&t.child_frame_id);
            for v in t.translation.iter().chain(&t.rotation) {
                w.f64(*v);
            }
        }
        w.finish()
    }
    /// Decode from CDR.
    pub fn decode(buf: &[u8]) -> Result<Self> {
        let mut r = CdrReader::new(buf, "tf2_msgs/msg/TFMessage")?;
        let n = r.count("transforms", 72)?;
        let mut transforms = Vec::with_capacity(n);
        for _ in 0..n {
            let header = r.header()?;
            let child_frame_id = r.string("child_frame_id")?;
            let mut translation = [0.0; 3];
            let mut rotation = [0.0; 4];
            for v in &mut translation {
                *v = r.f64("transform.translation")?;
            }
            for v in &mut rotation {
                *v = r.f64("transform.rotation")?;
            }
            transforms.push(TransformStamped { header, child_frame_id, translation, rotation });
        }
        Ok(Self { transforms })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header() -> Header {
        Header { stamp: Time::from_ns(1_700_000_000_123_456_789), frame_id: "xtion_rgb_optical_frame".into() }
    }

    #[test]
    fn messages_round_trip() -> Result<()> {
        let img = Image {
            header: header(),
            height: 2,
            width: 3,
            encoding: "16UC1".into(),
            is_bigendian: 0,
            step: 6,
            data: (0..12).collect(),
        };
        assert_eq!(Image::decode(&img.encode())?, img);
        let info = CameraInfo {
            header: header(),
            height: 480,
            width: 640,
            distortion_model: "plumb_bob".into(),
            d: vec![0.1, -0.2, 0.0, 0.0, 0.01],
            k: [543.0, 0.0, 317.1, 0.0, 543.5, 255.9, 0.0, 0.0, 1.0],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: [543.0, 0.0, 317.1, 0.0, 0.0, 543.5, 255.9, 0.0, 0.0, 0.0, 1.0, 0.0],
            binning_x: 0,
            binning_y: 0,
            roi: ([0, 0, 0, 0], false),
        };
        assert_eq!(CameraInfo::decode(&info.encode())?, info);
        let tf = TfMessage {
            transforms: vec![TransformStamped {
                header: Header { stamp: Time::default(), frame_id: "base_link".into() },
                child_frame_id: "xtion_rgb_optical_frame".into(),
                translation: [0.1, 0.0, 1.2],
                rotation: [0.5, -0.5, 0.5, -0.5],
            }],
        };
        assert_eq!(TfMessage::decode(&tf.encode())?, tf);
        assert_eq!(Time::from_ns(-1).to_ns(), -1);
        Ok(())
    }

    #[test]
    fn truncated_and_lying_messages_are_errors() {
        let img = Image {
            header: header(),
            height: 2,
            width: 2,
            encoding: "rgb8".into(),
            step: 6,
            data: vec![0; 12],
            ..Default::default()
        };
        let bytes = img.encode();
        for cut in [0, 3, 5, 20, bytes.len() - 1] {
            let e = Image::decode(&bytes[..cut]);
            assert!(e.is_err(), "cut at {cut} decoded");
        }
        // step * height larger than the data.
        let lying = Image { step: 100, ..img.clone() };
        let msg = Image::decode(&lying.encode()).map(|_| ()).map_err(|e| e.to_string());
        assert!(msg.as_ref().is_err_and(|m| m.contains("data") && m.contains("100")), "{msg:?}");
        // A sequence count far beyond the message.
        let mut tf = TfMessage::default().encode();
        tf[4..8].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(TfMessage::decode(&tf).is_err());
        // Big-endian encapsulation.
        let mut be = bytes.clone();
        be[1] = 0;
        assert!(Image::decode(&be).map_err(|e| e.to_string()).is_err_and(|m| m.contains("big-endian")));
    }
}
