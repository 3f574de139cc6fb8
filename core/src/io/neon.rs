//! Native Pupil Labs recordings (Neon and Pupil Invisible), as the Companion app writes them.
//!
//! Streams are split in parts `psN` (`gaze ps1.raw`, `gaze ps2.raw`, ... in numeric order), each a
//! flat array of little-endian records plus a `.time` file of `int64` ns stamps, one per record.
//! Record layouts come from the recording's `.dtype` files (numpy-style text such as
//! `[("x", "float32"), ("y", "float32")]`), with the documented defaults where a file is absent.
//!
//! | files | read as |
//! | --- | --- |
//! | `gaze psN.raw` / `.time` (else `gaze_200hz.raw` / `.time`) | gaze samples `x, y` px (`gaze.dtype`) |
//! | `worn psN.raw` (else `worn_200hz.raw`) | `uint8` per gaze sample, non-zero = worn |
//! | `fixations psN.raw` + `fixations.dtype` | events: `event_type` 1 fixation, 0 saccade; start/end ns; mean gaze |
//! | `blinks psN.raw` + `blinks.dtype` | blinks: start/end ns |
//! | `Neon Scene Camera v1 psN.time` / `PI world v1 psN.time` | scene frame stamps |
//! | `info.json` | start time, duration, `gaze_offset` (px, reported, not applied), `gaze_frequency` |
//! | `calibration.bin` (Neon) | scene camera matrix and 8 distortion coefficients (CRC-32 checked) |
//! | `manifest.json` | per-file CRC-32s: every file read is checked against it when listed |
//!
//! Bytes in, structs out: [`read_native`] takes the files as a name -> bytes map (wasm-safe);
//! `read_native_dir` (feature `native`) reads a folder.

use std::collections::BTreeMap;

use serde::Deserialize;

use crate::base::camera::{CameraModel, Distortion};
use crate::base::gaze::{Blink, Fixation, GazeRecording, GazeSample};
use crate::{Error, Result};

/// Largest file read from a recording folder (a Neon gaze stream is ~1.6 MB per 20 min).
pub const MAX_FILE_BYTES: u64 = 512 << 20;

/// A scalar type of a `.dtype` field.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scalar {
    /// `uint8`.
    U8,
    /// `int8`.
    I8,
    /// `uint16`.
    U16,
    /// `int16`.
    I16,
    /// `uint32`.
    U32,
    /// `int32`.
    I32,
    /// `uint64`.
    U64,
    /// `int64`.
    I64,
    /// `float32`.
    F32,
    /// `float64`.
    F64,
}

impl Scalar {
    fn parse(s: &str) -> Option<Self> {
        Some(match s.trim_start_matches(['<', '=']) {
            "uint8" | "u1" => Scalar::U8,
            "int8" | "i1" => Scalar::I8,
            "uint16" | "u2" => Scalar::U16,
            "int16" | "i2" => Scalar::I16,
            "uint32" | "u4" => Scalar::U32,
            "int32" | "i4" => Scalar::I32,
            "uint64" | "u8" => Scalar::U64,
            "int64" | "i8" => Scalar::I64,
            "float32" | "f4" => Scalar::F32,
            "float64" | "f8" => Scalar::F64,
            _ => return None,
        })
    }
    /// Size in bytes.
    pub fn size(self) -> usize {
        match self {
            Scalar::U8 | Scalar::I8 => 1,
            Scalar::U16 | Scalar::I16 => 2,
            Scalar::U32 | Scalar::I32 | Scalar::F32 => 4,
            Scalar::U64 | Scalar::I64 | Scalar::F64 => 8,
        }
    }
}

/// A record layout: named little-endian scalars, packed (numpy's default for these files).
#[derive(Debug, Clone, PartialEq)]
pub struct Dtype {
    /// `(name, type, byte offset)`.
    pub fields: Vec<(String, Scalar, usize)>,
    /// Record size in bytes.
    pub size: usize,
}

impl Dtype {
    /// Parse `.dtype` text: a list of `("name", "type")` pairs. `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Self> {
        let bad = |message: String| Error::Table { file: file.into(), line: 0, column: "dtype".into(), message };
        let mut fields = Vec::new();
        let mut offset = 0;
        let mut rest = text;
        while let Some(open) = rest.find('(') {
            let close = rest[open..].find(')').ok_or_else(|| bad("unclosed '('".into()))? + open;
            let inner = &rest[open + 1..close];
            let parts: Vec<&str> = inner.split(',').map(|p| p.trim().trim_matches(['"', '\''])).collect();
            let (name, ty) = match parts.as_slice() {
                [name, ty] | [name, ty, ""] => (*name, *ty),
                _ => return Err(bad(format!("field {inner:?} is not (\"name\", \"type\")"))),
            };
            let scalar = Scalar::parse(ty).ok_or_else(|| bad(format!("field {name:?}: unknown type {ty:?}")))?;
            fields.push((name.to_string(), scalar, offset));
            offset += scalar.size();
            rest = &rest[close + 1..];
        }
        if fields.is_empty() {
            return Err(bad("no fields".into()));
        }
        Ok(Self { fields, size: offset })
    }

    fn field(&self, name: &str, file: &str) -> Result<(Scalar, usize)> {
        self.fields.iter().find(|f| f.0 == name).map(|f| (f.1, f.2)).ok_or_else(|| Error::Table {
            file: file.into(),
            line: 0,
            column: name.into(),
            message: format!("missing from the dtype ({:?})", self.fields.iter().map(|f| &f.0).collect::<Vec<_>>()),
        })
    }

    /// Number of records in `bytes`; an error when the length is not a whole number of records.
    pub fn count(&self, bytes: &[u8], file: &str) -> Result<usize> {
        if self.size == 0 || !bytes.len().is_multiple_of(self.size) {
            return Err(Error::Table {
                file: file.into(),
                line: 0,
                column: "-".into(),
                message: format!(
                    "{} bytes is not a whole number of {}-byte records (truncated?)",
                    bytes.len(),
                    self.size
                ),
            });
        }
        Ok(bytes.len() / self.size)
    }

    /// Field `name` of every record, as `f64` (integers converted).
    pub fn column_f64(&self, bytes: &[u8], name: &str, file: &str) -> Result<Vec<f64>> {
        let (ty, off) = self.field(name, file)?;
        let n = self.count(bytes, file)?;
        Ok((0..n).map(|i| read_scalar(bytes, i * self.size + off, ty).0).collect())
    }

    /// Field `name` of every record, as `i64` (floats truncated; `u64` above `i64::MAX` saturate).
    pub fn column_i64(&self, bytes: &[u8], name: &str, file: &str) -> Result<Vec<i64>> {
        let (ty, off) = self.field(name, file)?;
        let n = self.count(bytes, file)?;
        Ok((0..n).map(|i| read_scalar(bytes, i * self.size + off, ty).1).collect())
    }
}

/// `(as f64, as i64)` of the scalar at `at` (zero past the end; callers check lengths first).
fn read_scalar(b: &[u8], at: usize, ty: Scalar) -> (f64, i64) {
    let mut a = [0u8; 8];
    let n = ty.size();
    if let Some(src) = b.get(at..at + n) {
        a[..n].copy_from_slice(src);
    }
    match ty {
        Scalar::U8 => (f64::from(a[0]), i64::from(a[0])),
        Scalar::I8 => (f64::from(a[0] as i8), i64::from(a[0] as i8)),
        Scalar::U16 => {
            let v = u16::from_le_bytes([a[0], a[1]]);
            (f64::from(v), i64::from(v))
        }
        Scalar::I16 => {
            let v = i16::from_le_bytes([a[0], a[1]]);
            (f64::from(v), i64::from(v))
        }
        Scalar::U32 => {
            let v = u32::from_le_bytes([a[0], a[1], a[2], a[3]]);
            (f64::from(v), i64::from(v))
        }
        Scalar::I32 => {
            let v = i32::from_le_bytes([a[0], a[1], a[2], a[3]]);
            (f64::from(v), i64::from(v))
        }
        Scalar::F32 => {
            let v = f32::from_le_bytes([a[0], a[1], a[2], a[3]]);
            (f64::from(v), v as i64)
        }
        Scalar::U64 => {
            let v = u64::from_le_bytes(a);
            (v as f64, i64::try_from(v).unwrap_or(i64::MAX))
        }
        Scalar::I64 => {
            let v = i64::from_le_bytes(a);
            (v as f64, v)
        }
        Scalar::F64 => {
            let v = f64::from_le_bytes(a);
            (v, v as i64)
        }
    }
}

/// What `info.json` says (the fields the core uses; Neon and Invisible).
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
pub struct RecordingInfo {
    /// Recording id.
    #[serde(default)]
    pub recording_id: String,
    /// Start, UTC ns.
    #[serde(default)]
    pub start_time: i64,
    /// Length, ns.
    #[serde(default)]
    pub duration: i64,
    /// The wearer's gaze offset correction, scene pixels (reported; the gaze files already
    /// carry what the app computed).
    #[serde(default)]
    pub gaze_offset: Option<[f64; 2]>,
    /// Nominal gaze rate, Hz.
    #[serde(default)]
    pub gaze_frequency: Option<f64>,
    /// Neon: module serial; Invisible recordings carry `glasses_serial_number` instead.
    #[serde(default)]
    pub module_serial_number: Option<String>,
    /// Invisible: glasses serial.
    #[serde(default)]
    pub glasses_serial_number: Option<String>,
    /// Format version.
    #[serde(default)]
    pub data_format_version: Option<String>,
}

/// A native recording: the gaze recording plus what only the native format has.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct NativeRecording {
    /// Gaze, worn flags, fixations, blinks, scene stamps and (Neon) the scene camera.
    pub recording: GazeRecording,
    /// Saccades between the fixations, as the device's detector found them (`[start, end]` ns).
    pub saccades_ns: Vec<[i64; 2]>,
    /// `info.json`.
    pub info: RecordingInfo,
    /// Every other stream with a `.dtype` (IMU, eye state, right-eye gaze, ...): name -> columns
    /// and rows (values as `f64`), parts concatenated, with the `.time` stamps when present.
    pub streams: BTreeMap<String, Stream>,
    /// `event.txt` + `event.time`: `(stamp ns, name)` (`recording.begin`, `recording.end`, ...).
    pub events: Vec<(i64, String)>,
    /// Files read, in order (for reports).
    pub files_read: Vec<String>,
}

/// A stream read through its `.dtype`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Stream {
    /// Column names (the dtype's fields).
    pub columns: Vec<String>,
    /// Rows of values.
    pub rows: Vec<Vec<f64>>,
    /// One stamp per row from `.time` files, when the stream has them.
    pub stamps_ns: Vec<i64>,
}

/// The parts of stream `stem` (`"gaze"` -> `gaze ps1.raw`, `gaze ps2.raw`, ...) with suffix
/// `ext`, in part order.
fn parts<'a>(files: &'a BTreeMap<String, &'a [u8]>, stem: &str, ext: &str) -> Vec<(&'a str, &'a [u8])> {
    let prefix = format!("{stem} ps");
    let mut found: Vec<(u32, &str, &[u8])> = files
        .iter()
        .filter_map(|(name, bytes)| {
            let n: u32 = name.strip_prefix(&prefix)?.strip_suffix(ext)?.parse().ok()?;
            Some((n, name.as_str(), *bytes))
        })
        .collect();
    found.sort_by_key(|p| p.0);
    found.into_iter().map(|(_, name, bytes)| (name, bytes)).collect()
}

fn stamps(bytes: &[u8], file: &str) -> Result<Vec<i64>> {
    let dt = Dtype { fields: vec![("t".into(), Scalar::I64, 0)], size: 8 };
    dt.column_i64(bytes, "t", file)
}

fn dtype_of(files: &BTreeMap<String, &[u8]>, crcs: &BTreeMap<String, u32>, name: &str, default: &str) -> Result<Dtype> {
    match files.get(name) {
        Some(b) => {
            verify(crcs, name, b)?;
            Dtype::parse(&String::from_utf8_lossy(b), name)
        }
        None => Dtype::parse(default, name),
    }
}

/// Check `bytes` against the CRC-32 that `manifest.json` lists for `name` (if any).
fn verify(crcs: &BTreeMap<String, u32>, name: &str, bytes: &[u8]) -> Result<()> {
    if let Some(&want) = crcs.get(name) {
        // Pupil Labs' CRC-32 is IEEE's, as zlib's.
        let calculated = crc32fast::hash(bytes);
        if calculated != want {
            return Err(Error::BadFileCrc { file: name.into(), saved: want, calculated });
        }
    }
    Ok(())
}

/// Neon's `calibration.bin`: version, serial, then the scene camera's 3x3 matrix, 8 distortion
/// coefficients and 4x4 extrinsics, the same for the right and left eye cameras (f64), and a
/// CRC-32 of everything before it. Returns the scene camera at 1600x1200.
pub fn neon_scene_camera(bytes: &[u8]) -> Result<CameraModel> {
    const SIZE: usize = 1 + 6 + 3 * (9 + 8 + 16) * 8 + 4;
    let bad = |message: String| Error::Table { file: "calibration.bin".into(), line: 0, column: "-".into(), message };
    if bytes.len() != SIZE {
        return Err(bad(format!("{} bytes, a Neon calibration has {SIZE}", bytes.len())));
    }
    let (body, tail) = bytes.split_at(SIZE - 4);
    let saved = u32::from_le_bytes([tail[0], tail[1], tail[2], tail[3]]);
    let calculated = crc32fast::hash(body);
    if saved != calculated {
        return Err(Error::BadFileCrc { file: "calibration.bin".into(), saved, calculated });
    }
    let f = |i: usize| read_scalar(body, 7 + 8 * i, Scalar::F64).0;
    let mut d = [0.0; 8];
    for (k, v) in d.iter_mut().enumerate() {
        *v = f(9 + k);
    }
    let cam = CameraModel {
        width_px: 1600,
        height_px: 1200,
        fx: f(0),
        fy: f(4),
        cx: f(2),
        cy: f(5),
        distortion: Distortion::Rational(d),
    };
    // Re-validate through the public constructor's checks.
    CameraModel::pinhole(cam.width_px, cam.height_px, cam.fx, cam.fy, cam.cx, cam.cy)?;
    if d.iter().any(|v| !v.is_finite()) {
        return Err(bad(format!("non-finite distortion {d:?}")));
    }
    Ok(cam)
}

/// Read a native Neon / Pupil Invisible recording from its files (name -> bytes). Gaze is
/// required; everything else is read when present. Files listed in `manifest.json` are checked
/// against their CRC-32. Errors name the file and what is wrong.
pub fn read_native(files: &BTreeMap<String, &[u8]>) -> Result<NativeRecording> {
    let mut out = NativeRecording::default();
    let crcs = manifest_crcs(files)?;
    let mut taken = Taken { crcs: &crcs, read: Vec::new() };
    read_gaze(files, &mut taken, &mut out)?;
    read_events_of_the_eyes(files, &mut taken, &mut out)?;
    read_streams(files, &mut taken, &mut out)?;
    read_extras(files, &mut taken, &mut out)?;
    out.files_read = taken.read;
    Ok(out)
}

/// The CRC-32s `manifest.json` lists, by file name (none without a manifest).
fn manifest_crcs(files: &BTreeMap<String, &[u8]>) -> Result<BTreeMap<String, u32>> {
    // Integrity first: a listed file whose CRC differs is corrupt.
    let mut crcs = BTreeMap::new();
    if let Some(m) = files.get("manifest.json") {
        #[derive(Deserialize)]
        struct Entry {
            name: String,
            crc: String,
        }
        let entries: Vec<Entry> =
            serde_json::from_slice(m).map_err(|source| Error::Json { what: "manifest.json", source })?;
        for e in entries {
            if let Ok(c) = u32::from_str_radix(&e.crc, 16) {
                crcs.insert(e.name, c);
            }
        }
    }
    Ok(crcs)
}

/// The files a read checked (against the manifest's CRC-32) and took, in order.
struct Taken<'c> {
    crcs: &'c BTreeMap<String, u32>,
    read: Vec<String>,
}

impl Taken<'_> {
    fn take(&mut self, name: &str, bytes: &[u8]) -> Result<()> {
        verify(self.crcs, name, bytes)?;
        self.read.push(name.to_string());
        Ok(())
    }
}

/// Gaze (with `worn`): the real-time parts, else the 200 Hz post-hoc stream. Required.
fn read_gaze(files: &BTreeMap<String, &[u8]>, taken: &mut Taken<'_>, out: &mut NativeRecording) -> Result<()> {
    // Gaze: the real-time parts, else the 200 Hz post-hoc stream.
    let gaze_dt = dtype_of(files, taken.crcs, "gaze.dtype", r#"[("x", "float32"), ("y", "float32")]"#)?;
    let mut gaze_parts: Vec<(String, &[u8], String, &[u8])> = Vec::new();
    for (name, raw) in parts(files, "gaze", ".raw") {
        let tname = name.replace(".raw", ".time");
        let time = files.get(&tname).copied().ok_or_else(|| Error::Table {
            file: tname.clone(),
            line: 0,
            column: "-".into(),
            message: format!("missing (needed for {name})"),
        })?;
        gaze_parts.push((name.to_string(), raw, tname, time));
    }
    if gaze_parts.is_empty() {
        if let (Some(raw), Some(time)) = (files.get("gaze_200hz.raw"), files.get("gaze_200hz.time")) {
            gaze_parts.push(("gaze_200hz.raw".into(), raw, "gaze_200hz.time".into(), time));
        }
    }
    if gaze_parts.is_empty() {
        return Err(Error::Table {
            file: "gaze ps1.raw".into(),
            line: 0,
            column: "-".into(),
            message: format!("no gaze stream (files: {:?})", files.keys().collect::<Vec<_>>()),
        });
    }
    let worn_dt = dtype_of(files, taken.crcs, "worn.dtype", r#"[("worn", "uint8")]"#)?;
    let worn_parts = parts(files, "worn", ".raw");
    for (k, (name, raw, tname, time)) in gaze_parts.iter().enumerate() {
        taken.take(name, raw)?;
        taken.take(tname, time)?;
        let x = gaze_dt.column_f64(raw, "x", name)?;
        let y = gaze_dt.column_f64(raw, "y", name)?;
        let t = stamps(time, tname)?;
        if t.len() != x.len() {
            return Err(Error::Table {
                file: tname.clone(),
                line: 0,
                column: "-".into(),
                message: format!("{} stamps for {} gaze records in {name}", t.len(), x.len()),
            });
        }
        // Worn: the matching part, else the 200 Hz file for the 200 Hz stream; absent = worn.
        let worn_bytes = match worn_parts.get(k) {
            Some((wname, w)) if gaze_parts.len() == worn_parts.len() => Some((wname.to_string(), *w)),
            _ if name == "gaze_200hz.raw" => files.get("worn_200hz.raw").map(|w| ("worn_200hz.raw".to_string(), *w)),
            _ => None,
        };
        let worn = match worn_bytes {
            Some((wname, w)) => {
                taken.take(&wname, w)?;
                let v = worn_dt.column_i64(w, "worn", &wname)?;
                if v.len() != x.len() {
                    return Err(Error::Table {
                        file: wname,
                        line: 0,
                        column: "worn".into(),
                        message: format!("{} values for {} gaze samples", v.len(), x.len()),
                    });
                }
                v.into_iter().map(|w| w != 0).collect()
            }
            None => vec![true; x.len()],
        };
        for i in 0..x.len() {
            out.recording.gaze.push(GazeSample { stamp_ns: t[i], x_px: x[i] as f32, y_px: y[i] as f32, worn: worn[i] });
        }
    }
    if let Some(i) = out.recording.gaze.windows(2).position(|w| w[1].stamp_ns < w[0].stamp_ns) {
        return Err(Error::Table {
            file: "gaze".into(),
            line: i as u64 + 2,
            column: "timestamp".into(),
            message: format!(
                "time goes backwards at record {}: {} after {}",
                i + 1,
                out.recording.gaze[i + 1].stamp_ns,
                out.recording.gaze[i].stamp_ns
            ),
        });
    }
    Ok(())
}

/// Fixations and saccades, blinks, and the scene frames' stamps.
fn read_events_of_the_eyes(
    files: &BTreeMap<String, &[u8]>,
    taken: &mut Taken<'_>,
    out: &mut NativeRecording,
) -> Result<()> {
    // Fixations and saccades.
    let fix_parts = parts(files, "fixations", ".raw");
    if !fix_parts.is_empty() {
        let dt = dtype_of(
            files,
            taken.crcs,
            "fixations.dtype",
            r#"[("event_type", "int32"), ("start_timestamp_ns", "int64"), ("end_timestamp_ns", "int64"),
               ("start_gaze_x", "float32"), ("start_gaze_y", "float32"), ("end_gaze_x", "float32"),
               ("end_gaze_y", "float32"), ("mean_gaze_x", "float32"), ("mean_gaze_y", "float32"),
               ("amplitude_pixels", "float32"), ("amplitude_angle_deg", "float32"),
               ("mean_velocity", "float32"), ("max_velocity", "float32")]"#,
        )?;
        let mut id = 0;
        for (name, raw) in fix_parts {
            taken.take(name, raw)?;
            let kind = dt.column_i64(raw, "event_type", name)?;
            let s = dt.column_i64(raw, "start_timestamp_ns", name)?;
            let e = dt.column_i64(raw, "end_timestamp_ns", name)?;
            let mx = dt.column_f64(raw, "mean_gaze_x", name)?;
            let my = dt.column_f64(raw, "mean_gaze_y", name)?;
            for i in 0..kind.len() {
                if e[i] < s[i] {
                    return Err(Error::Table {
                        file: name.into(),
                        line: i as u64 + 1,
                        column: "end_timestamp_ns".into(),
                        message: format!("record {i}: end {} before start {}", e[i], s[i]),
                    });
                }
                match kind[i] {
                    1 => {
                        id += 1;
                        out.recording.fixations.push(Fixation {
                            id,
                            start_ns: s[i],
                            end_ns: e[i],
                            x_px: mx[i] as f32,
                            y_px: my[i] as f32,
                        });
                    }
                    0 => out.saccades_ns.push([s[i], e[i]]),
                    other => {
                        return Err(Error::Table {
                            file: name.into(),
                            line: i as u64 + 1,
                            column: "event_type".into(),
                            message: format!("record {i}: event_type {other} is neither 0 (saccade) nor 1 (fixation)"),
                        })
                    }
                }
            }
        }
    }

    // Blinks.
    let blink_parts = parts(files, "blinks", ".raw");
    if !blink_parts.is_empty() {
        let dt = dtype_of(
            files,
            taken.crcs,
            "blinks.dtype",
            r#"[("event_type", "int32"), ("start_timestamp_ns", "int64"), ("end_timestamp_ns", "int64")]"#,
        )?;
        for (name, raw) in blink_parts {
            taken.take(name, raw)?;
            let s = dt.column_i64(raw, "start_timestamp_ns", name)?;
            let e = dt.column_i64(raw, "end_timestamp_ns", name)?;
            for (a, b) in s.into_iter().zip(e) {
                let id = out.recording.blinks.len() as u32 + 1;
                out.recording.blinks.push(Blink { id, start_ns: a, end_ns: b });
            }
        }
    }

    // Scene frame stamps.
    for stem in ["Neon Scene Camera v1", "PI world v1"] {
        for (name, time) in parts(files, stem, ".time") {
            taken.take(name, time)?;
            out.recording.world_stamps_ns.extend(stamps(time, name)?);
        }
    }
    Ok(())
}

/// Every other dtype-described stream, generically.
fn read_streams(files: &BTreeMap<String, &[u8]>, taken: &mut Taken<'_>, out: &mut NativeRecording) -> Result<()> {
    // Every other dtype-described stream, generically. `gaze_right` shares `gaze.dtype`.
    let known = ["gaze", "worn", "fixations", "blinks"];
    let mut stems: Vec<(String, String)> = files
        .keys()
        .filter_map(|k| k.strip_suffix(".dtype").map(|s| (s.to_string(), k.clone())))
        .filter(|(s, _)| !known.contains(&s.as_str()))
        .collect();
    if files.contains_key("gaze_right ps1.raw") {
        stems.push(("gaze_right".into(), "gaze.dtype".into()));
    }
    for (stem, dtype_name) in stems {
        let raw_parts = parts(files, &stem, ".raw");
        if raw_parts.is_empty() {
            continue;
        }
        let dt = dtype_of(files, taken.crcs, &dtype_name, "")?;
        let mut stream = Stream { columns: dt.fields.iter().map(|f| f.0.clone()).collect(), ..Stream::default() };
        for (name, raw) in raw_parts {
            taken.take(name, raw)?;
            let cols: Vec<Vec<f64>> =
                dt.fields.iter().map(|f| dt.column_f64(raw, &f.0, name)).collect::<Result<_>>()?;
            let n = cols.first().map_or(0, Vec::len);
            stream.rows.extend((0..n).map(|i| cols.iter().map(|c| c[i]).collect()));
            let tname = name.replace(".raw", ".time");
            if let Some(t) = files.get(&tname) {
                taken.take(&tname, t)?;
                let st = stamps(t, &tname)?;
                if st.len() != n {
                    return Err(Error::Table {
                        file: tname,
                        line: 0,
                        column: "-".into(),
                        message: format!("{} stamps for {n} records in {name}", st.len()),
                    });
                }
                stream.stamps_ns.extend(st);
            }
        }
        out.streams.insert(stem, stream);
    }
    Ok(())
}

/// Events, `info.json` and the scene camera's calibration.
fn read_extras(files: &BTreeMap<String, &[u8]>, taken: &mut Taken<'_>, out: &mut NativeRecording) -> Result<()> {
    if let (Some(txt), Some(time)) = (files.get("event.txt"), files.get("event.time")) {
        taken.take("event.txt", txt)?;
        taken.take("event.time", time)?;
        let names: Vec<String> = String::from_utf8_lossy(txt).lines().map(str::to_string).collect();
        let st = stamps(time, "event.time")?;
        if names.len() != st.len() {
            return Err(Error::Table {
                file: "event.txt".into(),
                line: 0,
                column: "-".into(),
                message: format!("{} event names for {} stamps in event.time", names.len(), st.len()),
            });
        }
        out.events = st.into_iter().zip(names).collect();
    }

    if let Some(b) = files.get("info.json") {
        taken.take("info.json", b)?;
        out.info = serde_json::from_slice(b).map_err(|source| Error::Json { what: "info.json", source })?;
    }
    if let Some(b) = files.get("calibration.bin") {
        taken.take("calibration.bin", b)?;
        out.recording.camera = Some(neon_scene_camera(b)?);
    } else if out.info.glasses_serial_number.is_some() {
        // Pupil Invisible ships no calibration file here: its nominal scene camera.
        out.recording.camera = Some(CameraModel::pupil_invisible());
    }
    Ok(())
}

/// Read a native recording folder: every file up to [`MAX_FILE_BYTES`] except videos.
#[cfg(feature = "native")]
pub fn read_native_dir(dir: &std::path::Path) -> Result<NativeRecording> {
    let io = |p: &std::path::Path, error| Error::Io { path: p.display().to_string(), error };
    let mut owned = BTreeMap::new();
    for entry in std::fs::read_dir(dir).map_err(|e| io(dir, e))? {
        let entry = entry.map_err(|e| io(dir, e))?;
        let path = entry.path();
        let name = entry.file_name().to_string_lossy().to_string();
        let meta = entry.metadata().map_err(|e| io(&path, e))?;
        if !meta.is_file() || name.ends_with(".mp4") || name.ends_with(".mjpeg") {
            continue;
        }
        if meta.len() > MAX_FILE_BYTES {
            return Err(Error::TooLarge { what: "recording file", value: meta.len(), limit: MAX_FILE_BYTES });
        }
        owned.insert(name, std::fs::read(&path).map_err(|e| io(&path, e))?);
    }
    let files: BTreeMap<String, &[u8]> = owned.iter().map(|(k, v)| (k.clone(), v.as_slice())).collect();
    read_native(&files)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dtype_parses_numpy_text() {
        let d = Dtype::parse("[\n(\"x\", \"float32\"),\n('y', '<f8'),\n]", "t.dtype").expect("parse");
        assert_eq!(d.size, 12);
        assert_eq!(d.fields[1], ("y".to_string(), Scalar::F64, 4));
        let err = Dtype::parse("[(\"x\", \"complex64\")]", "t.dtype").expect_err("bad type").to_string();
        assert!(err.contains("complex64") && err.contains("t.dtype"), "{err}");
    }

    #[test]
    fn the_crc_is_zlibs() {
        // Pupil Labs' files carry IEEE CRC-32s, as zlib computes them.
        assert_eq!(crc32fast::hash(b"123456789"), 0xcbf4_3926);
    }

    #[test]
    fn parts_are_in_numeric_order() {
        let a: &[u8] = b"a";
        let files: BTreeMap<String, &[u8]> = ["gaze ps10.raw", "gaze ps2.raw", "gaze ps1.raw", "gazeps3.raw"]
            .iter()
            .map(|n| (n.to_string(), a))
            .collect();
        let names: Vec<&str> = parts(&files, "gaze", ".raw").into_iter().map(|p| p.0).collect();
        assert_eq!(names, ["gaze ps1.raw", "gaze ps2.raw", "gaze ps10.raw"]);
    }
}
