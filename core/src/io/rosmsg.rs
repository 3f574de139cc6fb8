//! ROS messages decoded from the schema a log carries, not from a layout compiled in.
//!
//! [`Schema::parse`] reads a `ros1msg` or `ros2msg` definition as MCAP stores it: the root
//! message's fields, then each dependency after a line of `=` and `MSG: pkg/Type`.
//! [`Schema::decode`] turns one message into a [`Value`] tree in either wire format:
//!
//! - **ROS 1** (`ros1` encoding, what `mcap convert` makes of a bag): little-endian, packed (no
//!   alignment), strings and dynamic arrays with a `u32` length, `time`/`duration` as two 32-bit
//!   fields, `Header` = `std_msgs/Header` (with its `seq`).
//! - **CDR** (`cdr` encoding, ROS 2): a 4-byte encapsulation header (little-endian only), each
//!   primitive aligned to its size from the end of the header, strings with a `u32` length that
//!   counts the terminating NUL.
//!
//! Field types: `bool byte char int8..uint64 float32 float64 string time duration` (and ROS 2's
//! bounded `string<=N`, `T[<=N]`), fixed `T[N]` and dynamic `T[]` arrays, nested messages.
//! Constants (`uint8 FOO=1`) are skipped; default values (ROS 2 `int32 x 0`) are ignored. Every
//! length is checked against the bytes left before anything is allocated, and nesting is capped,
//! so untrusted input gives an error naming the type, field and offset.

use std::collections::BTreeMap;

use crate::{Error, Result};

mod encode;

/// Wire format of the messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Wire {
    /// ROS 1 serialization.
    Ros1,
    /// CDR (ROS 2), little-endian.
    Cdr,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Prim {
    Bool,
    I8,
    U8,
    I16,
    U16,
    I32,
    U32,
    I64,
    U64,
    F32,
    F64,
    Str,
    Time,
    Duration,
}

impl Prim {
    fn parse(s: &str) -> Option<Self> {
        let s = s.split("<=").next().unwrap_or(s);
        Some(match s {
            "bool" => Prim::Bool,
            "int8" | "byte" => Prim::I8,
            "uint8" | "char" => Prim::U8,
            "int16" => Prim::I16,
            "uint16" => Prim::U16,
            "int32" => Prim::I32,
            "uint32" => Prim::U32,
            "int64" => Prim::I64,
            "uint64" => Prim::U64,
            "float32" => Prim::F32,
            "float64" => Prim::F64,
            "string" => Prim::Str,
            "time" => Prim::Time,
            "duration" => Prim::Duration,
            _ => return None,
        })
    }
    /// Smallest encoded size, for length checks.
    fn min_size(self) -> usize {
        match self {
            Prim::Bool | Prim::I8 | Prim::U8 => 1,
            Prim::I16 | Prim::U16 => 2,
            Prim::I32 | Prim::U32 | Prim::F32 | Prim::Str => 4,
            Prim::I64 | Prim::U64 | Prim::F64 | Prim::Time | Prim::Duration => 8,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Eq)]
enum Kind {
    Prim(Prim),
    Msg(String),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Array {
    One,
    Fixed(usize),
    Dynamic,
}

#[derive(Debug, Clone, PartialEq, Eq)]
struct Field {
    name: String,
    kind: Kind,
    array: Array,
}

/// A decoded value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    /// `bool`.
    Bool(bool),
    /// Signed integers.
    Int(i64),
    /// Unsigned integers.
    UInt(u64),
    /// Floats.
    Float(f64),
    /// Strings.
    Str(String),
    /// `uint8[]` / `byte[]` / `char[]` (images), kept as bytes.
    Bytes(Vec<u8>),
    /// Other arrays.
    Array(Vec<Value>),
    /// ROS 1 `time` / `duration`.
    Time {
        /// Seconds.
        sec: i64,
        /// Nanoseconds.
        nsec: u32,
    },
    /// A message: its fields in order.
    Msg(Vec<(String, Value)>),
}

impl Value {
    /// Field `name` of a message (`None` for other values or a missing field).
    pub fn get(&self, name: &str) -> Option<&Value> {
        match self {
            Value::Msg(fields) => fields.iter().find(|(n, _)| n == name).map(|(_, v)| v),
            _ => None,
        }
    }
    /// The first of several field names present (ROS 1 `K` / ROS 2 `k`).
    pub fn any(&self, names: &[&str]) -> Option<&Value> {
        names.iter().find_map(|n| self.get(n))
    }
    /// A number as `f64`.
    pub fn as_f64(&self) -> Option<f64> {
        match *self {
            Value::Int(v) => Some(v as f64),
            Value::UInt(v) => Some(v as f64),
            Value::Float(v) => Some(v),
            Value::Bool(b) => Some(f64::from(u8::from(b))),
            _ => None,
        }
    }
    /// A non-negative integer.
    pub fn as_u64(&self) -> Option<u64> {
        match *self {
            Value::Int(v) => u64::try_from(v).ok(),
            Value::UInt(v) => Some(v),
            Value::Bool(b) => Some(u64::from(b)),
            _ => None,
        }
    }
    /// A string.
    pub fn as_str(&self) -> Option<&str> {
        match self {
            Value::Str(s) => Some(s),
            _ => None,
        }
    }
    /// Bytes (a `uint8[]`).
    pub fn as_bytes(&self) -> Option<&[u8]> {
        match self {
            Value::Bytes(b) => Some(b),
            _ => None,
        }
    }
    /// Array elements (numbers of a fixed or dynamic array; bytes come back as numbers).
    pub fn as_f64s(&self) -> Option<Vec<f64>> {
        match self {
            Value::Array(a) => a.iter().map(Value::as_f64).collect(),
            Value::Bytes(b) => Some(b.iter().map(|&v| f64::from(v)).collect()),
            _ => None,
        }
    }
    /// Elements of an array.
    pub fn as_array(&self) -> Option<&[Value]> {
        match self {
            Value::Array(a) => Some(a),
            _ => None,
        }
    }
    /// A stamp in ns: ROS 1 `time`, or a ROS 2 `builtin_interfaces/Time` (`sec`, `nanosec`).
    pub fn as_stamp_ns(&self) -> Option<i64> {
        match self {
            Value::Time { sec, nsec } => Some(sec * 1_000_000_000 + i64::from(*nsec)),
            Value::Msg(_) => {
                let sec = self.any(&["sec", "secs"])?.as_f64()? as i64;
                let nsec = self.any(&["nanosec", "nsec", "nsecs"])?.as_f64()? as i64;
                Some(sec * 1_000_000_000 + nsec)
            }
            _ => None,
        }
    }
}

/// Normalise `pkg/msg/Type` to `pkg/Type`.
fn normalise(name: &str) -> String {
    let parts: Vec<&str> = name.split('/').collect();
    match parts.as_slice() {
        [pkg, "msg", ty] => format!("{pkg}/{ty}"),
        _ => name.to_string(),
    }
}

/// Most nested message levels decoded.
const MAX_DEPTH: usize = 32;

/// A parsed message schema with its dependencies.
#[derive(Debug, Clone, PartialEq)]
pub struct Schema {
    /// The root type, `pkg/Type`.
    pub name: String,
    defs: BTreeMap<String, Vec<Field>>,
}

impl Schema {
    /// Parse the schema text of `name` (`sensor_msgs/msg/Image` or `sensor_msgs/Image`).
    pub fn parse(name: &str, text: &str) -> Result<Self> {
        let root = normalise(name);
        let bad = |line: usize, message: String| Error::Cdr {
            message_type: "schema",
            field: "definition",
            offset: line,
            message: format!("{root}: line {line}: {message}"),
        };
        let mut defs: BTreeMap<String, Vec<Field>> = BTreeMap::new();
        let mut current = root.clone();
        let mut fields = Vec::new();
        let mut pending = Vec::new();
        for (i, raw) in text.lines().enumerate() {
            let line = raw.split('#').next().unwrap_or("").trim();
            if line.is_empty() {
                continue;
            }
            if line.starts_with("===") {
                defs.insert(std::mem::take(&mut current), std::mem::take(&mut fields));
                continue;
            }
            if let Some(dep) = line.strip_prefix("MSG:") {
                current = normalise(dep.trim());
                continue;
            }
            let mut it = line.split_whitespace();
            let (Some(ty), Some(rest)) = (it.next(), it.next()) else {
                return Err(bad(i + 1, format!("{line:?} is not `type name`")));
            };
            // Constants: `type NAME=value` or `type NAME = value`.
            if rest.contains('=') || it.clone().next().is_some_and(|t| t.starts_with('=')) {
                continue;
            }
            let (base, array) = match ty.find('[') {
                Some(open) => {
                    let inner = ty[open + 1..].trim_end_matches(']');
                    let array = if inner.is_empty() || inner.starts_with("<=") {
                        Array::Dynamic
                    } else {
                        Array::Fixed(inner.parse().map_err(|_| bad(i + 1, format!("array size {inner:?}")))?)
                    };
                    (&ty[..open], array)
                }
                None => (ty, Array::One),
            };
            let kind = match Prim::parse(base) {
                Some(p) => Kind::Prim(p),
                None if base == "wstring" || base.starts_with("wstring<=") => {
                    return Err(bad(i + 1, "wstring is not supported".into()))
                }
                None => {
                    let pkg = current.split('/').next().unwrap_or("");
                    let full = if base == "Header" {
                        "std_msgs/Header".to_string()
                    } else if base.contains('/') {
                        normalise(base)
                    } else {
                        format!("{pkg}/{base}")
                    };
                    pending.push((i + 1, full.clone()));
                    Kind::Msg(full)
                }
            };
            fields.push(Field { name: rest.to_string(), kind, array });
        }
        defs.insert(current, fields);
        defs.remove("");
        for (line, dep) in pending {
            if !defs.contains_key(&dep) {
                return Err(bad(line, format!("type {dep} is used but not defined in the schema")));
            }
        }
        if !defs.contains_key(&root) {
            return Err(bad(0, "no root definition".into()));
        }
        Ok(Self { name: root, defs })
    }

    /// Decode one message.
    pub fn decode(&self, data: &[u8], wire: Wire) -> Result<Value> {
        let mut r = Reader { buf: data, pos: 0, origin: 0, wire, type_name: self.name.clone() };
        if wire == Wire::Cdr {
            match data.get(..4) {
                Some([0x00, 0x01, _, _]) => {}
                Some([0x00, 0x00, _, _]) => {
                    return Err(r.err("encapsulation", "big-endian CDR is not supported".into()))
                }
                Some(h) => return Err(r.err("encapsulation", format!("unknown encapsulation header {h:02x?}"))),
                None => return Err(r.err("encapsulation", format!("{} bytes: no header", data.len()))),
            }
            r.pos = 4;
            r.origin = 4;
        }
        self.message(&mut r, &self.name, 0)
    }

    fn min_size(&self, kind: &Kind, depth: usize) -> usize {
        match kind {
            Kind::Prim(p) => p.min_size(),
            Kind::Msg(name) if depth < MAX_DEPTH => self
                .defs
                .get(name)
                .map_or(1, |f| {
                    f.iter()
                        .map(|x| match x.array {
                            Array::One => self.min_size(&x.kind, depth + 1),
                            Array::Fixed(n) => n.saturating_mul(self.min_size(&x.kind, depth + 1)),
                            Array::Dynamic => 4,
                        })
                        .sum::<usize>()
                })
                .max(1),
            Kind::Msg(_) => 1,
        }
    }

    fn message(&self, r: &mut Reader<'_>, name: &str, depth: usize) -> Result<Value> {
        if depth > MAX_DEPTH {
            return Err(r.err("-", format!("nesting deeper than {MAX_DEPTH}")));
        }
        let fields = self.defs.get(name).ok_or_else(|| r.err("-", format!("type {name} not in the schema")))?;
        let mut out = Vec::with_capacity(fields.len());
        for f in fields {
            let v = match f.array {
                Array::One => self.one(r, &f.kind, &f.name, depth)?,
                Array::Fixed(n) => self.many(r, &f.kind, &f.name, n, depth)?,
                Array::Dynamic => {
                    let n = r.u32(&f.name)? as usize;
                    let need = n.saturating_mul(self.min_size(&f.kind, depth));
                    let left = r.left();
                    if need > left {
                        return Err(
                            r.err(&f.name, format!("array of {n} elements cannot fit in the {left} bytes left"))
                        );
                    }
                    self.many(r, &f.kind, &f.name, n, depth)?
                }
            };
            out.push((f.name.clone(), v));
        }
        Ok(Value::Msg(out))
    }

    fn many(&self, r: &mut Reader<'_>, kind: &Kind, field: &str, n: usize, depth: usize) -> Result<Value> {
        if matches!(kind, Kind::Prim(Prim::U8) | Kind::Prim(Prim::I8)) {
            return Ok(Value::Bytes(r.take(n, field)?.to_vec()));
        }
        let need = n.saturating_mul(self.min_size(kind, depth));
        if need > r.left() {
            return Err(r.err(field, format!("{n} elements cannot fit in the {} bytes left", r.left())));
        }
        let mut v = Vec::with_capacity(n);
        for _ in 0..n {
            v.push(self.one(r, kind, field, depth)?);
        }
        Ok(Value::Array(v))
    }

    fn one(&self, r: &mut Reader<'_>, kind: &Kind, field: &str, depth: usize) -> Result<Value> {
        let p = match kind {
            Kind::Msg(name) => return self.message(r, name, depth + 1),
            Kind::Prim(p) => *p,
        };
        Ok(match p {
            Prim::Bool => Value::Bool(r.fixed::<1>(field)?[0] != 0),
            Prim::I8 => Value::Int(i64::from(r.fixed::<1>(field)?[0] as i8)),
            Prim::U8 => Value::UInt(u64::from(r.fixed::<1>(field)?[0])),
            Prim::I16 => Value::Int(i64::from(i16::from_le_bytes(r.fixed(field)?))),
            Prim::U16 => Value::UInt(u64::from(u16::from_le_bytes(r.fixed(field)?))),
            Prim::I32 => Value::Int(i64::from(i32::from_le_bytes(r.fixed(field)?))),
            Prim::U32 => Value::UInt(u64::from(r.u32(field)?)),
            Prim::I64 => Value::Int(i64::from_le_bytes(r.fixed(field)?)),
            Prim::U64 => Value::UInt(u64::from_le_bytes(r.fixed(field)?)),
            Prim::F32 => Value::Float(f64::from(f32::from_le_bytes(r.fixed(field)?))),
            Prim::F64 => Value::Float(f64::from_le_bytes(r.fixed(field)?)),
            Prim::Str => Value::Str(r.string(field)?),
            Prim::Time => {
                let sec = r.u32(field)?;
                let nsec = r.u32(field)?;
                Value::Time { sec: i64::from(sec), nsec }
            }
            Prim::Duration => {
                let sec = i32::from_le_bytes(r.fixed(field)?);
                let nsec = i32::from_le_bytes(r.fixed(field)?);
                Value::Time { sec: i64::from(sec), nsec: nsec.max(0) as u32 }
            }
        })
    }
}

struct Reader<'a> {
    buf: &'a [u8],
    pos: usize,
    origin: usize,
    wire: Wire,
    type_name: String,
}

impl<'a> Reader<'a> {
    fn err(&self, field: &str, message: String) -> Error {
        Error::Cdr {
            message_type: match self.wire {
                Wire::Ros1 => "ros1",
                Wire::Cdr => "cdr",
            },
            field: "-",
            offset: self.pos,
            message: format!("{}.{field}: {message}", self.type_name),
        }
    }
    fn left(&self) -> usize {
        self.buf.len().saturating_sub(self.pos)
    }
    fn align(&mut self, n: usize, field: &str) -> Result<()> {
        if self.wire == Wire::Cdr && n > 1 {
            let pad = (n - (self.pos - self.origin) % n) % n;
            self.take(pad, field)?;
        }
        Ok(())
    }
    fn take(&mut self, n: usize, field: &str) -> Result<&'a [u8]> {
        match self.pos.checked_add(n).filter(|&e| e <= self.buf.len()) {
            Some(e) => {
                let s = self.buf.get(self.pos..e).unwrap_or(&[]);
                self.pos = e;
                Ok(s)
            }
            None => Err(self.err(field, format!("needs {n} bytes, {} left (truncated)", self.left()))),
        }
    }
    fn fixed<const N: usize>(&mut self, field: &str) -> Result<[u8; N]> {
        self.align(N, field)?;
        let mut a = [0u8; N];
        a.copy_from_slice(self.take(N, field)?);
        Ok(a)
    }
    fn u32(&mut self, field: &str) -> Result<u32> {
        Ok(u32::from_le_bytes(self.fixed(field)?))
    }
    fn string(&mut self, field: &str) -> Result<String> {
        let n = self.u32(field)? as usize;
        let b = self.take(n, field)?;
        let b = match self.wire {
            // CDR counts the NUL.
            Wire::Cdr => b.strip_suffix(&[0]).unwrap_or(b),
            Wire::Ros1 => b,
        };
        String::from_utf8(b.to_vec()).map_err(|_| self.err(field, "string is not UTF-8".into()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::ros2;

    #[test]
    fn decodes_our_cdr_messages_from_their_schemas() {
        let img = ros2::Image {
            header: ros2::Header { stamp: ros2::Time { sec: 3, nanosec: 7 }, frame_id: "cam".into() },
            height: 2,
            width: 3,
            encoding: "rgb8".into(),
            is_bigendian: 0,
            step: 9,
            data: (0..18).collect(),
        };
        let s = Schema::parse("sensor_msgs/msg/Image", &ros2::image_schema()).expect("schema");
        let v = s.decode(&img.encode(), Wire::Cdr).expect("decode");
        assert_eq!(v.get("header").and_then(|h| h.get("stamp")).and_then(Value::as_stamp_ns), Some(3_000_000_007));
        assert_eq!(v.get("encoding").and_then(Value::as_str), Some("rgb8"));
        assert_eq!(v.get("data").and_then(Value::as_bytes), Some(&img.data[..]));
        let info = ros2::CameraInfo {
            d: vec![0.1, 0.2],
            k: [1.0, 0.0, 2.0, 0.0, 3.0, 4.0, 0.0, 0.0, 1.0],
            ..Default::default()
        };
        let s = Schema::parse("sensor_msgs/msg/CameraInfo", &ros2::camera_info_schema()).expect("schema");
        let v = s.decode(&info.encode(), Wire::Cdr).expect("decode");
        assert_eq!(v.get("k").and_then(Value::as_f64s), Some(info.k.to_vec()));
        assert_eq!(v.get("d").and_then(Value::as_f64s), Some(vec![0.1, 0.2]));
    }

    #[test]
    fn ros1_schema_with_constants_header_and_time() {
        let text = "uint8 DEBUG=1 # a constant\nHeader header\nint16[3] xyz\nstring name\nfloat64[] v\n\
                    ================================================================================\n\
                    MSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n";
        let s = Schema::parse("pkg/Thing", text).expect("schema");
        let mut b = Vec::new();
        b.extend(9u32.to_le_bytes());
        b.extend(5u32.to_le_bytes());
        b.extend(6u32.to_le_bytes());
        b.extend(3u32.to_le_bytes());
        b.extend(b"map");
        for v in [1i16, -2, 3] {
            b.extend(v.to_le_bytes());
        }
        b.extend(2u32.to_le_bytes());
        b.extend(b"ab");
        b.extend(1u32.to_le_bytes());
        b.extend(2.5f64.to_le_bytes());
        let v = s.decode(&b, Wire::Ros1).expect("decode");
        let h = v.get("header").expect("header");
        assert_eq!(h.get("stamp").and_then(Value::as_stamp_ns), Some(5_000_000_006));
        assert_eq!(h.get("frame_id").and_then(Value::as_str), Some("map"));
        assert_eq!(v.get("xyz").and_then(Value::as_f64s), Some(vec![1.0, -2.0, 3.0]));
        assert_eq!(v.get("v").and_then(Value::as_f64s), Some(vec![2.5]));
        // Truncated anywhere: an error, never a panic.
        for cut in 0..b.len() {
            assert!(s.decode(&b[..cut], Wire::Ros1).is_err(), "cut at {cut}");
        }
        // A lying length cannot allocate.
        let mut lie = b.clone();
        lie[b.len() - 12..b.len() - 8].copy_from_slice(&u32::MAX.to_le_bytes());
        assert!(s.decode(&lie, Wire::Ros1).is_err());
    }

    #[test]
    fn undefined_types_are_schema_errors() {
        let err = Schema::parse("pkg/A", "pkg/B b\n").expect_err("undefined").to_string();
        assert!(err.contains("pkg/B") && err.contains("not defined"), "{err}");
    }
}
