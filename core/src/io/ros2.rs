//! ROS 2 messages in CDR (little-endian, XCDR1 as rosbag2 and Foxglove write it) and their
//! `ros2msg` schema texts: `sensor_msgs/msg/Image`, `sensor_msgs/msg/CameraInfo`,
//! `tf2_msgs/msg/TFMessage`.
//!
//! Encoding: a 4-byte encapsulation header (`00 01 00 00` = CDR little-endian), then the fields,
//! each aligned to its own size counted from the end of the header; strings are a `u32` length
//! that includes the terminating NUL, the bytes and the NUL; sequences a `u32` count and the
//! elements. Reading them back goes through their schema texts and the log's schema-driven
//! decoder ([`crate::io::log::image_from_cdr`] and its siblings), so there is one CDR reader.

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

impl Image {
    /// An `rgb8` image (rows packed: `step` = 3 x width) of `width x height` pixels.
    pub fn rgb8(header: Header, width: u32, height: u32, data: Vec<u8>) -> Self {
        Self { header, height, width, encoding: "rgb8".into(), is_bigendian: 0, step: 3 * width, data }
    }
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

/// `ros2msg` schema text of `geometry_msgs/msg/PointStamped` (gaze as a point in pixels).
pub fn point_stamped_schema() -> String {
    format!(
        "std_msgs/Header header\ngeometry_msgs/Point point\n{SEP}{HEADER_DEF}{SEP}{TIME_DEF}{SEP}MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n"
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
    /// `std_msgs/Header`.
    pub fn header(&mut self, h: &Header) {
        self.i32(h.stamp.sec);
        self.u32(h.stamp.nanosec);
        self.string(&h.frame_id);
    }
    /// The message bytes.
    pub fn finish(self) -> Vec<u8> {
        self.buf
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
}

/// The `ros2msg` definition we ship for `type_name` (`sensor_msgs/msg/Image`, ...): the message
/// types the pipeline reads.
pub fn shipped_definition(type_name: &str) -> Option<String> {
    Some(match type_name {
        "sensor_msgs/msg/Image" => image_schema(),
        "sensor_msgs/msg/CompressedImage" => compressed_image_schema(),
        "sensor_msgs/msg/CameraInfo" => camera_info_schema(),
        "tf2_msgs/msg/TFMessage" => tf_message_schema(),
        "gazepick_msgs/msg/Gaze" => gaze_schema(),
        "geometry_msgs/msg/PointStamped" => point_stamped_schema(),
        _ => return None,
    })
}
