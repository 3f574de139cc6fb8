//! A [`Value`] written as CDR by a (ROS 2) [`Schema`]: how `gazepick play` publishes a ROS 1
//! bag's messages as ROS 2 ones. The value may come from either wire format; fields are matched
//! by name, ignoring case (ROS 1's `CameraInfo.D` is ROS 2's `d`), fields the value lacks are
//! written as zero or empty (ROS 1's `Header.seq` is simply not read), and a ROS 1 `time` or
//! `duration` fills a ROS 2 `builtin_interfaces` message's `sec` and `nanosec`. CDR layout as
//! [`Schema::decode`] reads it: the little-endian encapsulation header, each primitive aligned
//! to its size from the end of the header, strings with a `u32` length counting the NUL.

use super::*;

impl Schema {
    /// `value` as one CDR message of this schema. Errors name the field whose value does not
    /// fit its type (a string where a number goes, a fixed array of the wrong length, a number
    /// out of range).
    pub fn encode_cdr(&self, value: &Value) -> Result<Vec<u8>> {
        let mut w = Writer { out: vec![0x00, 0x01, 0x00, 0x00], type_name: &self.name };
        self.write_message(&mut w, &self.name, Some(value), 0)?;
        Ok(w.out)
    }

    fn write_message(&self, w: &mut Writer<'_>, name: &str, value: Option<&Value>, depth: usize) -> Result<()> {
        if depth > MAX_DEPTH {
            return Err(w.err("-", format!("nesting deeper than {MAX_DEPTH}")));
        }
        let fields = self.defs.get(name).ok_or_else(|| w.err("-", format!("type {name} not in the schema")))?;
        for f in fields {
            let v = field_of(value, &f.name);
            match f.array {
                Array::One => self.write_one(w, &f.kind, &f.name, v, depth)?,
                Array::Fixed(n) => {
                    if let (Some(Value::Bytes(b)), Kind::Prim(Prim::U8 | Prim::I8)) = (v, &f.kind) {
                        if b.len() != n {
                            return Err(w.err(&f.name, format!("{} bytes for a fixed array of {n}", b.len())));
                        }
                        w.out.extend_from_slice(b);
                        continue;
                    }
                    let items = elements(v);
                    if !items.is_empty() && items.len() != n {
                        return Err(w.err(&f.name, format!("{} elements for a fixed array of {n}", items.len())));
                    }
                    for i in 0..n {
                        self.write_one(w, &f.kind, &f.name, items.get(i).copied(), depth)?;
                    }
                }
                Array::Dynamic => {
                    let items = elements(v);
                    let len = match v {
                        Some(Value::Bytes(b)) => b.len(),
                        _ => items.len(),
                    };
                    let n = u32::try_from(len)
                        .map_err(|_| w.err(&f.name, format!("{len} elements do not fit a u32 length")))?;
                    w.align(4);
                    w.out.extend(n.to_le_bytes());
                    match (v, &f.kind) {
                        (Some(Value::Bytes(b)), Kind::Prim(Prim::U8 | Prim::I8)) => w.out.extend_from_slice(b),
                        _ => {
                            for item in items {
                                self.write_one(w, &f.kind, &f.name, Some(item), depth)?;
                            }
                        }
                    }
                }
            }
        }
        Ok(())
    }

    fn write_one(&self, w: &mut Writer<'_>, kind: &Kind, field: &str, v: Option<&Value>, depth: usize) -> Result<()> {
        let p = match kind {
            Kind::Msg(name) => {
                // A ROS 1 time or duration into builtin_interfaces/Time or Duration.
                let time = match v {
                    Some(Value::Time { sec, nsec }) => Some(Value::Msg(vec![
                        ("sec".into(), Value::Int(*sec)),
                        ("nanosec".into(), Value::UInt(u64::from(*nsec))),
                    ])),
                    _ => None,
                };
                return self.write_message(w, name, time.as_ref().or(v), depth + 1);
            }
            Kind::Prim(p) => *p,
        };
        let int = |lo: i128, hi: i128| -> Result<i128> {
            let x: i128 = match v {
                None => 0,
                Some(Value::Bool(b)) => i128::from(*b),
                Some(Value::Int(i)) => i128::from(*i),
                Some(Value::UInt(u)) => i128::from(*u),
                Some(Value::Float(f)) if f.fract() == 0.0 && f.is_finite() => *f as i128,
                Some(other) => return Err(w.err(field, format!("{other:?} is not an integer"))),
            };
            if !(lo..=hi).contains(&x) {
                return Err(w.err(field, format!("{x} is out of range [{lo}, {hi}]")));
            }
            Ok(x)
        };
        let float = || -> Result<f64> {
            match v {
                None => Ok(0.0),
                Some(Value::Float(f)) => Ok(*f),
                Some(Value::Int(i)) => Ok(*i as f64),
                Some(Value::UInt(u)) => Ok(*u as f64),
                Some(other) => Err(w.err(field, format!("{other:?} is not a number"))),
            }
        };
        match p {
            Prim::Bool => {
                w.out.push(u8::from(int(0, 1)? == 1));
            }
            Prim::I8 => w.out.extend((int(i8::MIN.into(), i8::MAX.into())? as i8).to_le_bytes()),
            Prim::U8 => w.out.push(int(0, u8::MAX.into())? as u8),
            Prim::I16 => w.put(&(int(i16::MIN.into(), i16::MAX.into())? as i16).to_le_bytes()),
            Prim::U16 => w.put(&(int(0, u16::MAX.into())? as u16).to_le_bytes()),
            Prim::I32 => w.put(&(int(i32::MIN.into(), i32::MAX.into())? as i32).to_le_bytes()),
            Prim::U32 => w.put(&(int(0, u32::MAX.into())? as u32).to_le_bytes()),
            Prim::I64 => w.put(&(int(i64::MIN.into(), i64::MAX.into())? as i64).to_le_bytes()),
            Prim::U64 => w.put(&(int(0, u64::MAX.into())? as u64).to_le_bytes()),
            Prim::F32 => w.put(&(float()? as f32).to_le_bytes()),
            Prim::F64 => w.put(&float()?.to_le_bytes()),
            Prim::Str => {
                let s = match v {
                    None => "",
                    Some(Value::Str(s)) => s.as_str(),
                    Some(other) => return Err(w.err(field, format!("{other:?} is not a string"))),
                };
                let n = u32::try_from(s.len() + 1).map_err(|_| w.err(field, "string too long".into()))?;
                w.put(&n.to_le_bytes());
                w.out.extend_from_slice(s.as_bytes());
                w.out.push(0);
            }
            Prim::Time | Prim::Duration => {
                let (sec, nsec) = match v {
                    None => (0, 0),
                    Some(Value::Time { sec, nsec }) => (*sec, *nsec),
                    Some(other) => return Err(w.err(field, format!("{other:?} is not a time"))),
                };
                let sec = i32::try_from(sec).map_err(|_| w.err(field, format!("{sec} s does not fit 32 bits")))?;
                w.put(&sec.to_le_bytes());
                w.put(&nsec.to_le_bytes());
            }
        }
        Ok(())
    }
}

/// The field `name` of a message value, ignoring case.
fn field_of<'v>(value: Option<&'v Value>, name: &str) -> Option<&'v Value> {
    match value? {
        Value::Msg(fields) => fields.iter().find(|(n, _)| n.eq_ignore_ascii_case(name)).map(|(_, v)| v),
        _ => None,
    }
}

/// The elements of an array value; none for a missing one (byte arrays are written whole).
fn elements(value: Option<&Value>) -> Vec<&Value> {
    match value {
        Some(Value::Array(items)) => items.iter().collect(),
        _ => Vec::new(),
    }
}

struct Writer<'a> {
    out: Vec<u8>,
    type_name: &'a str,
}

impl Writer<'_> {
    fn err(&self, field: &str, message: String) -> Error {
        Error::Cdr {
            message_type: "cdr",
            field: "-",
            offset: self.out.len(),
            message: format!("{}.{field}: {message}", self.type_name),
        }
    }
    /// Pad to a multiple of `n` from the end of the encapsulation header.
    fn align(&mut self, n: usize) {
        while !(self.out.len() - 4).is_multiple_of(n) {
            self.out.push(0);
        }
    }
    /// A primitive, aligned to its size.
    fn put(&mut self, bytes: &[u8]) {
        self.align(bytes.len().min(8));
        self.out.extend_from_slice(bytes);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::ros2::{
        shipped_definition, CameraInfo, CompressedImage, Gaze, Header, Image, TfMessage, Time, TransformStamped,
    };

    fn header(frame: &str) -> Header {
        Header { stamp: Time { sec: 12, nanosec: 345_000 }, frame_id: frame.into() }
    }

    fn schema(name: &str) -> Schema {
        Schema::parse(name, &shipped_definition(name).unwrap_or_default()).unwrap_or_else(|e| panic!("{name}: {e}"))
    }

    #[test]
    fn every_shipped_type_decodes_and_encodes_to_the_same_bytes() {
        let info = CameraInfo {
            header: header("cam"),
            height: 480,
            width: 640,
            distortion_model: "plumb_bob".into(),
            d: vec![0.1, -0.2, 0.0, 0.0, 0.01],
            k: [500.0, 0.0, 320.0, 0.0, 500.0, 240.0, 0.0, 0.0, 1.0],
            r: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            p: [500.0, 0.0, 320.0, 0.0, 0.0, 500.0, 240.0, 0.0, 0.0, 0.0, 1.0, 0.0],
            binning_x: 0,
            binning_y: 0,
            roi: ([1, 2, 3, 4], true),
        };
        let image = Image {
            header: header("cam"),
            height: 2,
            width: 3,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: 9,
            data: (0..18).collect(),
        };
        let tf = TfMessage {
            transforms: vec![TransformStamped {
                header: header("base_link"),
                child_frame_id: "glasses".into(),
                translation: [1.0, 2.0, 3.0],
                rotation: [0.0, 0.0, 0.6, 0.8],
            }],
        };
        let jpeg = CompressedImage { header: header("g"), format: "jpeg".into(), data: vec![0xff, 0xd8, 7] };
        let gaze = Gaze { header: header("g"), x_px: 512.5, y_px: -3.0, worn: true };
        for (name, bytes) in [
            ("sensor_msgs/msg/CameraInfo", info.encode()),
            ("sensor_msgs/msg/Image", image.encode()),
            ("tf2_msgs/msg/TFMessage", tf.encode()),
            ("sensor_msgs/msg/CompressedImage", jpeg.encode()),
            ("gazepick_msgs/msg/Gaze", gaze.encode()),
        ] {
            let s = schema(name);
            let v = s.decode(&bytes, Wire::Cdr).expect("decode");
            assert_eq!(s.encode_cdr(&v).expect("encode"), bytes, "{name}");
        }
        // ROS 1's capitalised CameraInfo fields land in ROS 2's lower-case ones.
        let s = schema("sensor_msgs/msg/CameraInfo");
        let Value::Msg(fields) = s.decode(&info.encode(), Wire::Cdr).expect("decode") else { panic!("not a message") };
        let upper =
            fields.into_iter().map(|(n, v)| (if n.len() == 1 { n.to_uppercase() } else { n }, v)).collect::<Vec<_>>();
        assert!(upper.iter().any(|(n, _)| n == "K"));
        assert_eq!(s.encode_cdr(&Value::Msg(upper)).expect("encode"), info.encode());
    }

    #[test]
    fn a_ros1_message_becomes_its_ros2_twin() {
        let ros1 = "std_msgs/Header header\ngeometry_msgs/Point point\n================\nMSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n================\nMSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n";
        let ros1 = Schema::parse("geometry_msgs/PointStamped", ros1).expect("ros1 schema");
        let mut bytes = Vec::new();
        bytes.extend(7u32.to_le_bytes());
        bytes.extend(12u32.to_le_bytes());
        bytes.extend(345_000u32.to_le_bytes());
        bytes.extend(4u32.to_le_bytes());
        bytes.extend(b"base");
        for x in [1.5f64, -2.0, 0.25] {
            bytes.extend(x.to_le_bytes());
        }
        let v = ros1.decode(&bytes, Wire::Ros1).expect("ros1 decode");
        let ros2 = schema("geometry_msgs/msg/PointStamped");
        let cdr = ros2.encode_cdr(&v).expect("encode");
        let back = ros2.decode(&cdr, Wire::Cdr).expect("cdr decode");
        let stamp = back.get("header").and_then(|h| h.get("stamp"));
        assert_eq!(stamp.and_then(Value::as_stamp_ns), Some(12_000_345_000));
        assert_eq!(back.get("header").and_then(|h| h.get("frame_id")).and_then(Value::as_str), Some("base"));
        let p = back.get("point").expect("point");
        let xyz: Vec<f64> = ["x", "y", "z"].iter().filter_map(|k| p.get(k).and_then(Value::as_f64)).collect();
        assert_eq!(xyz, [1.5, -2.0, 0.25]);
        // A value that does not fit its field is an error naming it.
        let bad = Value::Msg(vec![("header".into(), Value::Msg(vec![("frame_id".into(), Value::Int(3))]))]);
        let e = ros2.encode_cdr(&bad).expect_err("a number as a string");
        assert!(e.to_string().contains("frame_id"), "{e}");
    }
}
