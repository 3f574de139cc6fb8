//! PCL's PCD point cloud files: `ascii`, `binary` and `binary_compressed` (LZF), reader and writer.
//!
//! Fields `x y z` are required (F4 or F8); `rgb` (packed in an F4) or `rgba` (U4) give colours;
//! other fields are skipped. The reader takes bytes (wasm-safe) and treats the header as untrusted:
//! every size is checked against the data actually present before anything is allocated, and
//! [`PcdLimits`] caps the rest.

use glam::{Quat, Vec3};

use crate::base::cloud::PointCloud;
use crate::{Error, Result};

/// Limits for untrusted PCD input, checked against the header before anything is allocated.
#[derive(Debug, Clone, Copy)]
pub struct PcdLimits {
    /// Most points accepted (default 50 million).
    pub max_points: u64,
    /// Most header bytes (default 64 KiB).
    pub max_header_bytes: usize,
    /// Most bytes the decode may allocate: the decompressed data (binary_compressed) plus the
    /// points and colours (default 2 GiB, so a cloud and the estimate after it fit a 24 GiB
    /// machine; a 640x480 frame needs 5 MB).
    pub max_decode_bytes: u64,
}

impl Default for PcdLimits {
    fn default() -> Self {
        Self { max_points: 50_000_000, max_header_bytes: 64 * 1024, max_decode_bytes: 2 << 30 }
    }
}

/// The fields a cloud is read from.
struct Columns {
    x: Field,
    y: Field,
    z: Field,
    /// Packed colour (`rgb` or `rgba`).
    color: Option<Field>,
}

/// Points and (when the file has them) colours.
type Decoded = (Vec<Vec3>, Vec<[u8; 3]>);

fn unpack_color(packed: u32) -> [u8; 3] {
    [(packed >> 16) as u8, (packed >> 8) as u8, packed as u8]
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    F,
    I,
    U,
}

#[derive(Debug, Clone)]
struct Field {
    name: String,
    size: usize,
    kind: Kind,
    count: usize,
    /// Byte offset within a point (binary) or value index (ascii).
    offset: usize,
    value_index: usize,
}

#[derive(Debug)]
struct Header {
    fields: Vec<Field>,
    width: u64,
    height: u64,
    points: u64,
    viewpoint: (Vec3, Quat),
    data: String,
    point_bytes: usize,
    values_per_point: usize,
}

fn header_err(field: &'static str, message: impl Into<String>) -> Error {
    Error::PcdHeader { field, message: message.into() }
}

fn parse_header(text: &str) -> Result<Header> {
    let mut names: Vec<String> = Vec::new();
    let mut sizes: Vec<usize> = Vec::new();
    let mut types: Vec<Kind> = Vec::new();
    let mut counts: Option<Vec<usize>> = None;
    let (mut width, mut height, mut points) = (None, None, None);
    let mut viewpoint = (Vec3::ZERO, Quat::IDENTITY);
    let mut data = None;
    for line in text.lines() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut it = line.split_whitespace();
        let key = it.next().unwrap_or("");
        let rest: Vec<&str> = it.collect();
        let int = |field: &'static str, s: Option<&&str>| -> Result<u64> {
            let s = s.ok_or_else(|| header_err(field, "missing value"))?;
            s.parse::<u64>().map_err(|_| header_err(field, format!("not a non-negative integer: {s:?}")))
        };
        match key {
            "VERSION" => {}
            "FIELDS" => names = rest.iter().map(|s| s.to_string()).collect(),
            "SIZE" => {
                sizes = rest
                    .iter()
                    .map(|s| match *s {
                        "1" => Ok(1),
                        "2" => Ok(2),
                        "4" => Ok(4),
                        "8" => Ok(8),
                        other => Err(header_err("SIZE", format!("unsupported size {other:?} (1, 2, 4 or 8)"))),
                    })
                    .collect::<Result<_>>()?
            }
            "TYPE" => {
                types = rest
                    .iter()
                    .map(|s| match *s {
                        "F" => Ok(Kind::F),
                        "I" => Ok(Kind::I),
                        "U" => Ok(Kind::U),
                        other => Err(header_err("TYPE", format!("unknown type {other:?} (F, I or U)"))),
                    })
                    .collect::<Result<_>>()?
            }
            "COUNT" => {
                counts = Some(
                    rest.iter()
                        .map(|s| match s.parse::<usize>() {
                            Ok(c) if (1..=4096).contains(&c) => Ok(c),
                            _ => Err(header_err("COUNT", format!("not a count in 1..=4096: {s:?}"))),
                        })
                        .collect::<Result<_>>()?,
                )
            }
            "WIDTH" => width = Some(int("WIDTH", rest.first())?),
            "HEIGHT" => height = Some(int("HEIGHT", rest.first())?),
            "POINTS" => points = Some(int("POINTS", rest.first())?),
            "VIEWPOINT" => {
                let v: Vec<f32> = rest.iter().filter_map(|s| s.parse().ok()).collect();
                if v.len() != 7 || v.iter().any(|x| !x.is_finite()) {
                    return Err(header_err("VIEWPOINT", format!("expected 7 finite numbers, got {:?}", rest)));
                }
                let q = Quat::from_xyzw(v[4], v[5], v[6], v[3]);
                let q = if q.length() > 1e-6 { q.normalize() } else { Quat::IDENTITY };
                viewpoint = (Vec3::new(v[0], v[1], v[2]), q);
            }
            "DATA" => {
                data = Some(rest.first().map(|s| s.to_string()).unwrap_or_default());
                break;
            }
            other => return Err(header_err("header", format!("unknown header line {other:?}"))),
        }
    }
    let data = data.ok_or_else(|| header_err("DATA", "missing DATA line"))?;
    if names.is_empty() {
        return Err(header_err("FIELDS", "missing or empty"));
    }
    let counts = counts.unwrap_or_else(|| vec![1; names.len()]);
    if sizes.len() != names.len() || types.len() != names.len() || counts.len() != names.len() {
        return Err(header_err(
            "FIELDS",
            format!(
                "{} fields but {} SIZE, {} TYPE, {} COUNT entries",
                names.len(),
                sizes.len(),
                types.len(),
                counts.len()
            ),
        ));
    }
    let width = width.ok_or_else(|| header_err("WIDTH", "missing"))?;
    let height = height.unwrap_or(1);
    let points = points.unwrap_or(width.saturating_mul(height));
    if width.checked_mul(height) != Some(points) {
        return Err(header_err("POINTS", format!("POINTS {points} != WIDTH {width} x HEIGHT {height}")));
    }
    let mut fields = Vec::with_capacity(names.len());
    let (mut offset, mut value_index) = (0usize, 0usize);
    for (((name, size), kind), count) in names.into_iter().zip(sizes).zip(types).zip(counts) {
        if kind == Kind::F && size != 4 && size != 8 {
            return Err(header_err("SIZE", format!("field {name}: float of size {size}")));
        }
        fields.push(Field { name, size, kind, count, offset, value_index });
        offset += size * count;
        value_index += count;
    }
    Ok(Header { fields, width, height, points, viewpoint, data, point_bytes: offset, values_per_point: value_index })
}

fn read_value(bytes: &[u8], kind: Kind) -> f64 {
    match (kind, bytes.len()) {
        (Kind::F, 4) => f32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]) as f64,
        (Kind::F, 8) => f64::from_le_bytes(bytes.try_into().unwrap_or([0; 8])),
        (Kind::U, 1) => bytes[0] as f64,
        (Kind::I, 1) => bytes[0] as i8 as f64,
        (Kind::U, 2) => u16::from_le_bytes([bytes[0], bytes[1]]) as f64,
        (Kind::I, 2) => i16::from_le_bytes([bytes[0], bytes[1]]) as f64,
        (Kind::U, 4) => u32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]) as f64,
        (Kind::I, 4) => i32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]) as f64,
        (Kind::U, 8) => u64::from_le_bytes(bytes.try_into().unwrap_or([0; 8])) as f64,
        (Kind::I, 8) => i64::from_le_bytes(bytes.try_into().unwrap_or([0; 8])) as f64,
        _ => f64::NAN,
    }
}

/// Decompress LZF (liblzf's format, as PCL writes it) into exactly `out_len` bytes.
pub fn lzf_decompress(input: &[u8], out_len: usize) -> Result<Vec<u8>> {
    let bad = |message: String| Error::PcdData { encoding: "binary_compressed", message };
    let mut out = Vec::with_capacity(out_len);
    let mut ip = 0usize;
    while ip < input.len() {
        let ctrl = input[ip] as usize;
        ip += 1;
        if ctrl < 32 {
            let len = ctrl + 1;
            let lit = input
                .get(ip..ip + len)
                .ok_or_else(|| bad(format!("literal run of {len} bytes at {ip} past the end")))?;
            if out.len() + len > out_len {
                return Err(bad(format!("decompressed data exceeds the declared {out_len} bytes")));
            }
            out.extend_from_slice(lit);
            ip += len;
        } else {
            let mut len = ctrl >> 5;
            if len == 7 {
                len += *input.get(ip).ok_or_else(|| bad("back-reference length past the end".into()))? as usize;
                ip += 1;
            }
            len += 2;
            let low = *input.get(ip).ok_or_else(|| bad("back-reference offset past the end".into()))? as usize;
            ip += 1;
            let back = ((ctrl & 0x1f) << 8) + low + 1;
            if back > out.len() {
                return Err(bad(format!("back-reference {back} bytes before the start at output {}", out.len())));
            }
            if out.len() + len > out_len {
                return Err(bad(format!("decompressed data exceeds the declared {out_len} bytes")));
            }
            let start = out.len() - back;
            for k in 0..len {
                let b = out[start + k];
                out.push(b);
            }
        }
    }
    if out.len() != out_len {
        return Err(bad(format!("decompressed to {} bytes, header says {out_len}", out.len())));
    }
    Ok(out)
}

/// Read a PCD file from bytes with default limits.
pub fn read_pcd(bytes: &[u8]) -> Result<PointCloud> {
    read_pcd_with_limits(bytes, &PcdLimits::default())
}

/// Read a PCD file from bytes. Points are in the file's frame; `sensor_origin` is the VIEWPOINT
/// translation. Points with a non-finite coordinate stay as NaN so organized clouds keep their layout.
pub fn read_pcd_with_limits(bytes: &[u8], limits: &PcdLimits) -> Result<PointCloud> {
    // The header ends after the DATA line.
    let scan = &bytes[..bytes.len().min(limits.max_header_bytes)];
    let data_pos = find_data_line(scan)
        .ok_or_else(|| header_err("DATA", format!("no DATA line in the first {} bytes", scan.len())))?;
    let header_text = std::str::from_utf8(&bytes[..data_pos]).map_err(|_| header_err("header", "not UTF-8 text"))?;
    let header = parse_header(header_text)?;
    if header.points > limits.max_points {
        return Err(Error::TooLarge { what: "PCD POINTS", value: header.points, limit: limits.max_points });
    }
    let field = |name: &str| header.fields.iter().find(|f| f.name == name).cloned();
    let cols = match (field("x"), field("y"), field("z")) {
        (Some(x), Some(y), Some(z)) => Columns { x, y, z, color: field("rgb").or_else(|| field("rgba")) },
        _ => {
            let names: Vec<&str> = header.fields.iter().map(|f| f.name.as_str()).collect();
            return Err(header_err("FIELDS", format!("x, y and z are required, got {names:?}")));
        }
    };
    // What the decode allocates: the data (decompressed) and the points and colours.
    let per_point = header.point_bytes as u64 + 12 + if cols.color.is_some() { 3 } else { 0 };
    let decode_bytes = header.points.saturating_mul(per_point);
    if decode_bytes > limits.max_decode_bytes {
        return Err(Error::TooLarge {
            what: "PCD decode bytes (POINTS x (point size + 12, + 3 with colour))",
            value: decode_bytes,
            limit: limits.max_decode_bytes,
        });
    }
    let body = &bytes[data_pos..];
    let header_lines = header_text.lines().count();
    let (mut points, colors) = match header.data.as_str() {
        "ascii" => read_ascii(body, &header, &cols, header_lines)?,
        "binary" => read_binary(body, &header, &cols)?,
        "binary_compressed" => read_binary_compressed(body, &header, &cols)?,
        other => {
            return Err(header_err("DATA", format!("unknown encoding {other:?} (ascii, binary, binary_compressed)")))
        }
    };
    check_integer_coordinates(&points, &cols, &header.data)?;
    for p in &mut points {
        if !p.is_finite() {
            *p = Vec3::NAN;
        }
    }
    let (t, q) = header.viewpoint;
    let _ = q; // Points are stored in the file frame; the viewpoint rotation only orients the sensor.
    Ok(PointCloud {
        points,
        colors: cols.color.map(|_| colors),
        width: header.width as u32,
        height: header.height as u32,
        sensor_origin: t,
    })
}

/// Farthest a coordinate of an integer-typed `x`, `y` or `z` may be, in the file's unit (m, or
/// mm for some tools): 100 km. A float's bits read as a 32-bit integer are ~1e9 (1.0 is
/// 1065353216), so a TYPE that says I or U for float data shows itself here.
const MAX_INTEGER_COORDINATE: f32 = 1e5;

/// An `x`, `y` or `z` declared as an integer (`I`, `U`) of 4 or 8 bytes whose values lie past
/// [`MAX_INTEGER_COORDINATE`] is an error: most likely float data under a wrong TYPE.
fn check_integer_coordinates(points: &[Vec3], cols: &Columns, encoding: &str) -> Result<()> {
    for (axis, f) in [&cols.x, &cols.y, &cols.z].into_iter().enumerate() {
        if f.kind == Kind::F || f.size < 4 {
            continue;
        }
        let far = points.iter().enumerate().find(|(_, p)| p[axis].abs() > MAX_INTEGER_COORDINATE);
        if let Some((i, p)) = far {
            return Err(Error::PcdData {
                encoding: match encoding {
                    "ascii" => "ascii",
                    "binary" => "binary",
                    _ => "binary_compressed",
                },
                message: format!(
                    "field {} is TYPE {:?} SIZE {} but point {i} holds {:e}, past {MAX_INTEGER_COORDINATE:e}: float data read as integers? (check TYPE)",
                    f.name, f.kind, f.size, p[axis]
                ),
            });
        }
    }
    Ok(())
}

/// `ascii` data: one point a line, values split by whitespace. A value that is not a number
/// (`nan` is one), an integer field holding a fraction, a short line, too few or too many lines
/// are errors naming the line (of the file) and the field.
fn read_ascii(body: &[u8], header: &Header, cols: &Columns, header_lines: usize) -> Result<Decoded> {
    let bad = |message: String| Error::PcdData { encoding: "ascii", message };
    let text = std::str::from_utf8(body).map_err(|_| bad("not UTF-8".into()))?;
    let n = header.points as usize;
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty());
    let (mut points, mut colors) = (Vec::with_capacity(n), Vec::new());
    for i in 0..n {
        let (k, line) =
            lines.next().ok_or_else(|| bad(format!("header says POINTS {n}, data ends after {i} points")))?;
        let line_no = header_lines + k + 1;
        let vals: Vec<&str> = line.split_whitespace().collect();
        if vals.len() != header.values_per_point {
            return Err(bad(format!(
                "line {line_no}: {} values, the fields need {}",
                vals.len(),
                header.values_per_point
            )));
        }
        let token = |f: &Field| vals.get(f.value_index).copied().unwrap_or("");
        let num = |f: &Field| -> Result<f64> {
            let t = token(f);
            let v: f64 = t.parse().map_err(|_| {
                let hint = if t.contains(',') { " (a decimal comma? PCD uses points)" } else { "" };
                bad(format!("line {line_no}, field {}: {t:?} is not a number{hint}", f.name))
            })?;
            if f.kind != Kind::F && v.fract() != 0.0 {
                return Err(bad(format!("line {line_no}, field {}: {t:?} in a TYPE {:?} field", f.name, f.kind)));
            }
            Ok(v)
        };
        points.push(Vec3::new(num(&cols.x)? as f32, num(&cols.y)? as f32, num(&cols.z)? as f32));
        if let Some(c) = &cols.color {
            let t = token(c);
            // PCL writes packed rgb either as a float's bits printed as float, or as an integer.
            let packed =
                if c.kind == Kind::F { t.parse::<f32>().ok().map(f32::to_bits) } else { t.parse::<u32>().ok() };
            let packed =
                packed.ok_or_else(|| bad(format!("line {line_no}, field {}: {t:?} is not a packed colour", c.name)))?;
            colors.push(unpack_color(packed));
        }
    }
    if let Some((k, _)) = lines.next() {
        return Err(bad(format!(
            "header says POINTS {n}, the data has more (line {} is point {})",
            header_lines + k + 1,
            n + 1
        )));
    }
    Ok((points, colors))
}

/// `binary` data: points one after the other, `point_bytes` each.
fn read_binary(body: &[u8], header: &Header, cols: &Columns) -> Result<Decoded> {
    let n = header.points as usize;
    let need = n.saturating_mul(header.point_bytes);
    let bad = |message: String| Error::PcdData { encoding: "binary", message };
    if body.len() < need {
        return Err(bad(format!(
            "header says {n} points x {} bytes = {need} bytes, file has {}",
            header.point_bytes,
            body.len()
        )));
    }
    let extra = (body.len() - need) / header.point_bytes.max(1);
    if extra > 0 {
        return Err(bad(format!("header says POINTS {n}, the data holds {extra} more")));
    }
    let (mut points, mut colors) = (Vec::with_capacity(n), Vec::new());
    for i in 0..n {
        let base = i * header.point_bytes;
        let val = |f: &Field| read_value(&body[base + f.offset..base + f.offset + f.size], f.kind);
        points.push(Vec3::new(val(&cols.x) as f32, val(&cols.y) as f32, val(&cols.z) as f32));
        if let Some(c) = &cols.color {
            let b = &body[base + c.offset..base + c.offset + 4];
            colors.push(unpack_color(u32::from_le_bytes([b[0], b[1], b[2], b[3]])));
        }
    }
    Ok((points, colors))
}

/// `binary_compressed` data: compressed and uncompressed sizes, then LZF of the field-major
/// layout (all values of field 0, then field 1, ...).
fn read_binary_compressed(body: &[u8], header: &Header, cols: &Columns) -> Result<Decoded> {
    let bad = |message: String| Error::PcdData { encoding: "binary_compressed", message };
    let n = header.points as usize;
    let sizes = body.get(..8).ok_or_else(|| bad(format!("needs 8 size bytes, file has {}", body.len())))?;
    let compressed = u32::from_le_bytes([sizes[0], sizes[1], sizes[2], sizes[3]]) as usize;
    let uncompressed = u32::from_le_bytes([sizes[4], sizes[5], sizes[6], sizes[7]]) as usize;
    let need = n.saturating_mul(header.point_bytes);
    if uncompressed != need {
        return Err(bad(format!("uncompressed size {uncompressed} != POINTS {n} x {} bytes", header.point_bytes)));
    }
    let data = body.get(8..8 + compressed).ok_or_else(|| {
        bad(format!("compressed size {compressed} but only {} bytes follow", body.len().saturating_sub(8)))
    })?;
    // LZF expands at most ~264/3 times; a larger claim is a lie, refuse it before allocating.
    if uncompressed > compressed.saturating_mul(90).saturating_add(64) {
        return Err(bad(format!("uncompressed size {uncompressed} impossible from {compressed} compressed bytes")));
    }
    let raw = lzf_decompress(data, uncompressed)?;
    let mut starts = Vec::with_capacity(header.fields.len());
    let mut acc = 0usize;
    for f in &header.fields {
        starts.push(acc);
        acc += n * f.size * f.count;
    }
    let start_of = |name: &str| header.fields.iter().position(|f| f.name == name).map(|k| starts[k]);
    let (sx, sy, sz) = (start_of("x").unwrap_or(0), start_of("y").unwrap_or(0), start_of("z").unwrap_or(0));
    let sc = cols.color.as_ref().and_then(|c| start_of(&c.name));
    let (mut points, mut colors) = (Vec::with_capacity(n), Vec::new());
    for i in 0..n {
        let val = |s: usize, f: &Field| {
            let o = s + i * f.size * f.count;
            read_value(&raw[o..o + f.size], f.kind)
        };
        points.push(Vec3::new(val(sx, &cols.x) as f32, val(sy, &cols.y) as f32, val(sz, &cols.z) as f32));
        if let Some(s) = sc {
            let o = s + i * 4;
            colors.push(unpack_color(u32::from_le_bytes([raw[o], raw[o + 1], raw[o + 2], raw[o + 3]])));
        }
    }
    Ok((points, colors))
}

fn find_data_line(bytes: &[u8]) -> Option<usize> {
    let mut line_start = 0usize;
    for (i, &b) in bytes.iter().enumerate() {
        if b == b'\n' {
            let line = &bytes[line_start..i];
            if line.starts_with(b"DATA") {
                return Some(i + 1);
            }
            line_start = i + 1;
        }
    }
    None
}

/// PCD encodings the writer produces.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PcdEncoding {
    /// Text, one point a line.
    Ascii,
    /// Little-endian records.
    Binary,
    /// Field-major records, LZF-compressed.
    BinaryCompressed,
}

/// Write `x y z` (+ packed `rgb` when the cloud has colours) as PCD v0.7.
pub fn write_pcd(cloud: &PointCloud, encoding: PcdEncoding) -> Vec<u8> {
    let has_rgb = cloud.colors.is_some();
    let n = cloud.points.len();
    let o = cloud.sensor_origin;
    let mut out = format!(
        "# .PCD v0.7 - Point Cloud Data file format\nVERSION 0.7\nFIELDS x y z{}\nSIZE 4 4 4{}\nTYPE F F F{}\nCOUNT 1 1 1{}\nWIDTH {}\nHEIGHT {}\nVIEWPOINT {} {} {} 1 0 0 0\nPOINTS {}\nDATA {}\n",
        if has_rgb { " rgb" } else { "" },
        if has_rgb { " 4" } else { "" },
        if has_rgb { " F" } else { "" },
        if has_rgb { " 1" } else { "" },
        cloud.width,
        cloud.height,
        o.x,
        o.y,
        o.z,
        n,
        match encoding {
            PcdEncoding::Ascii => "ascii",
            PcdEncoding::Binary => "binary",
            PcdEncoding::BinaryCompressed => "binary_compressed",
        }
    )
    .into_bytes();
    let packed = |i: usize| -> u32 {
        cloud
            .colors
            .as_ref()
            .and_then(|c| c.get(i))
            .map_or(0, |c| (c[0] as u32) << 16 | (c[1] as u32) << 8 | c[2] as u32)
    };
    match encoding {
        PcdEncoding::Ascii => {
            for (i, p) in cloud.points.iter().enumerate() {
                let mut line = format!("{} {} {}", p.x, p.y, p.z);
                if has_rgb {
                    line.push_str(&format!(" {}", f32::from_bits(packed(i))));
                }
                line.push('\n');
                out.extend_from_slice(line.as_bytes());
            }
        }
        PcdEncoding::Binary => {
            for (i, p) in cloud.points.iter().enumerate() {
                for v in [p.x, p.y, p.z] {
                    out.extend_from_slice(&v.to_le_bytes());
                }
                if has_rgb {
                    out.extend_from_slice(&packed(i).to_le_bytes());
                }
            }
        }
        PcdEncoding::BinaryCompressed => {
            let mut raw = Vec::with_capacity(n * 16);
            for axis in 0..3 {
                for p in &cloud.points {
                    raw.extend_from_slice(&p[axis].to_le_bytes());
                }
            }
            if has_rgb {
                for i in 0..n {
                    raw.extend_from_slice(&packed(i).to_le_bytes());
                }
            }
            let compressed = lzf_compress_literal(&raw);
            out.extend_from_slice(&(compressed.len() as u32).to_le_bytes());
            out.extend_from_slice(&(raw.len() as u32).to_le_bytes());
            out.extend_from_slice(&compressed);
        }
    }
    out
}

/// Valid LZF made of literal runs only (no back-references): larger than PCL's output by 1/32, but
/// every LZF decoder reads it. Enough for writing test and export files.
fn lzf_compress_literal(raw: &[u8]) -> Vec<u8> {
    let mut out = Vec::with_capacity(raw.len() + raw.len() / 32 + 1);
    for chunk in raw.chunks(32) {
        out.push((chunk.len() - 1) as u8);
        out.extend_from_slice(chunk);
    }
    out
}

/// Read a PCD file from disk.
#[cfg(feature = "native")]
pub fn read_pcd_file(path: impl AsRef<std::path::Path>) -> Result<PointCloud> {
    let path = path.as_ref();
    let bytes = crate::base::file::read_capped(path, crate::base::file::MAX_PCD_BYTES, "PCD")?;
    read_pcd(&bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample_cloud() -> PointCloud {
        let points = vec![Vec3::new(0.1, -0.2, 1.5), Vec3::NAN, Vec3::new(-0.3, 0.25, 0.8), Vec3::new(1.0, 2.0, 3.0)];
        PointCloud {
            points,
            colors: Some(vec![[255, 0, 10], [0, 0, 0], [1, 2, 3], [200, 100, 50]]),
            width: 2,
            height: 2,
            sensor_origin: Vec3::new(0.0, 0.0, 0.5),
        }
    }

    #[test]
    fn all_encodings_round_trip() {
        let cloud = sample_cloud();
        for enc in [PcdEncoding::Ascii, PcdEncoding::Binary, PcdEncoding::BinaryCompressed] {
            let bytes = write_pcd(&cloud, enc);
            let back = read_pcd(&bytes).unwrap_or_else(|e| panic!("{enc:?}: {e}"));
            assert_eq!(back.width, 2);
            assert_eq!(back.height, 2);
            assert_eq!(back.sensor_origin, cloud.sensor_origin);
            assert_eq!(back.colors, cloud.colors, "{enc:?}");
            for (a, b) in back.points.iter().zip(&cloud.points) {
                assert!((a.is_nan() && b.is_nan()) || a == b, "{enc:?}: {a} vs {b}");
            }
        }
    }

    #[test]
    fn lzf_back_references_decode() {
        // "abcabcabc": literal "abc" then a back-reference of length 6 at distance 3.
        let data = [2u8, b'a', b'b', b'c', (4 << 5), 2];
        assert_eq!(lzf_decompress(&data, 9).expect("valid"), b"abcabcabc");
        assert!(lzf_decompress(&data, 8).is_err());
        assert!(lzf_decompress(&[(4 << 5), 5], 6).is_err(), "reference before start");
        assert!(lzf_decompress(&[5, b'a'], 6).is_err(), "literal past the end");
    }

    #[test]
    fn lying_headers_are_typed_errors_without_big_allocations() {
        let ok = String::from_utf8(write_pcd(&sample_cloud(), PcdEncoding::Ascii)).expect("utf8");
        let cases: Vec<(String, &str)> = vec![
            (ok.replace("POINTS 4", "POINTS 5"), "POINTS"),
            (ok.replace("TYPE F F F F", "TYPE F F Q F"), "unknown type"),
            (ok.replace("WIDTH 2", "WIDTH 4000000000").replace("POINTS 4", "POINTS 8000000000"), "exceeds the limit"),
            (ok.replace("WIDTH 2\nHEIGHT 2", "WIDTH 2\nHEIGHT 3").replace("POINTS 4", "POINTS 6"), "data ends after 4"),
            (ok.replace("DATA ascii", "DATA zstd"), "zstd"),
            (ok.replace("FIELDS x y z rgb", "FIELDS a b c rgb"), "x, y and z"),
            (ok.replace("SIZE 4 4 4 4", "SIZE 4 4 4"), "SIZE"),
            (ok.replace("DATA ascii\n", ""), "DATA"),
        ];
        for (text, needle) in cases {
            let err = read_pcd(text.as_bytes()).expect_err(needle);
            assert!(err.to_string().contains(needle), "expected {needle:?} in {err}");
        }
        // Binary data shorter than POINTS x point size.
        let bin = write_pcd(&sample_cloud(), PcdEncoding::Binary);
        let err = read_pcd(&bin[..bin.len() - 3]).expect_err("truncated binary");
        assert!(err.to_string().contains("binary"), "{err}");
        // Compressed: truncated payload and a lying uncompressed size.
        let comp = write_pcd(&sample_cloud(), PcdEncoding::BinaryCompressed);
        assert!(read_pcd(&comp[..comp.len() - 5]).is_err());
        let hdr_end = find_data_line(&comp).expect("data line");
        let mut lie = comp.clone();
        lie[hdr_end + 4..hdr_end + 8].copy_from_slice(&u32::MAX.to_le_bytes());
        let err = read_pcd(&lie).expect_err("lying size");
        assert!(err.to_string().contains("uncompressed size"), "{err}");
        assert!(read_pcd(b"").is_err());
        assert!(read_pcd(&[0xff; 100]).is_err());
    }

    #[test]
    fn bad_values_name_the_line_and_field_and_extra_data_is_an_error() {
        let ok = String::from_utf8(write_pcd(&sample_cloud(), PcdEncoding::Ascii)).expect("utf8");
        let first = ok.lines().position(|l| l.starts_with("DATA")).expect("DATA") + 2;
        let data: Vec<&str> = ok.lines().skip(first - 1).collect();
        let with_first = |line: &str| ok.replacen(data[0], line, 1);
        let x = data[0].split_whitespace().next().expect("x");
        let rest: Vec<&str> = data[0].split_whitespace().skip(1).collect();
        let cases = [
            (with_first(&format!("abc {}", rest.join(" "))), format!("line {first}, field x: \"abc\" is not a number")),
            (with_first(&format!("0,5 {}", rest.join(" "))), "a decimal comma".to_string()),
            (format!("{ok}{}\n", data[0]), format!("line {} is point 5", first + 4)),
        ];
        for (text, needle) in cases {
            let err = read_pcd(text.as_bytes()).expect_err(&needle).to_string();
            assert!(err.contains(&needle), "expected {needle:?} in {err}");
        }
        // `nan` is a number; a fraction in an integer field is not.
        assert!(read_pcd(with_first(&format!("nan {}", rest.join(" "))).as_bytes()).is_ok(), "{x}");
        let int = ok.replace("TYPE F F F F", "TYPE I F F F");
        let err = read_pcd(int.as_bytes()).expect_err("fraction in I").to_string();
        assert!(err.contains("TYPE I field"), "{err}");
        // Float data under TYPE I: the bits read as integers lie a million km away.
        for enc in [PcdEncoding::Binary, PcdEncoding::BinaryCompressed] {
            let bin = write_pcd(&sample_cloud(), enc);
            let at = bin.windows(12).position(|w| w == b"TYPE F F F F").expect("TYPE line");
            let mut lie = bin.clone();
            lie[at..at + 12].copy_from_slice(b"TYPE I F F F");
            let err = read_pcd(&lie).expect_err("float data as I").to_string();
            assert!(err.contains("field x is TYPE I") && err.contains("check TYPE"), "{err}");
        }
        // Binary data with a whole extra point.
        let mut bin = write_pcd(&sample_cloud(), PcdEncoding::Binary);
        bin.extend_from_slice(&[0; 16]);
        let err = read_pcd(&bin).expect_err("extra point").to_string();
        assert!(err.contains("1 more"), "{err}");
    }

    #[test]
    fn a_cloud_too_big_to_decode_is_refused_from_its_header() {
        // 40 million points of 64 bytes: under the point cap, 3 GB to decode.
        let header = "VERSION 0.7\nFIELDS x y z pad\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 13\nWIDTH 40000000\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS 40000000\nDATA binary_compressed\n";
        let mut bytes = header.as_bytes().to_vec();
        bytes.extend_from_slice(&[0; 64]);
        let err = read_pcd(&bytes).expect_err("too big").to_string();
        assert!(err.contains("PCD decode bytes") && err.contains("exceeds the limit"), "{err}");
    }
}
