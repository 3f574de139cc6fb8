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

use crate::base::gaze::GazeRecording;
use crate::{Error, Result};

mod calibration;
mod dtype;
mod streams;

pub use calibration::neon_scene_camera;
pub use dtype::{Dtype, Scalar};
use streams::{read_events_of_the_eyes, read_extras, read_gaze, read_streams, Taken};

/// Largest file read from a recording folder (a Neon gaze stream is ~1.6 MB per 20 min).
pub const MAX_FILE_BYTES: u64 = 512 << 20;

impl RecordingInfo {
    /// The stored gaze offset, px: `Ok(None)` when `info.json` has none, `Err` (the reason, with
    /// the value) when it is not two finite numbers.
    pub fn gaze_offset_px(&self) -> std::result::Result<Option<[f64; 2]>, String> {
        let Some(v) = &self.gaze_offset else { return Ok(None) };
        let pair: Option<[f64; 2]> = v.as_array().filter(|a| a.len() == 2).and_then(|a| {
            let x = a[0].as_f64().filter(|x| x.is_finite())?;
            let y = a[1].as_f64().filter(|y| y.is_finite())?;
            Some([x, y])
        });
        match (v.is_null(), pair) {
            (true, _) => Ok(None),
            (false, Some(p)) => Ok(Some(p)),
            (false, None) => Err(format!("gaze_offset = {v} is not two finite numbers (px)")),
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
    /// The wearer's gaze offset correction, scene pixels, as written (Pupil Labs: "gaze offset
    /// applied to this recording using the offset correction": the gaze files already carry it).
    /// Kept raw so that a malformed value is a warning ([`RecordingInfo::gaze_offset_px`]), not a
    /// failed recording.
    #[serde(default)]
    pub gaze_offset: Option<serde_json::Value>,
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
    if let (Some(m), Some(crc)) = (files.get("manifest.json"), files.get("manifest.json.crc")) {
        // The manifest's own CRC-32, as hex text beside it.
        let text = String::from_utf8_lossy(crc);
        let saved = u32::from_str_radix(text.trim(), 16).map_err(|_| Error::Table {
            file: "manifest.json.crc".into(),
            line: 1,
            column: "-".into(),
            message: format!("{:?} is not a hexadecimal CRC-32", text.trim()),
        })?;
        let calculated = crc32fast::hash(m);
        if saved != calculated {
            return Err(Error::BadFileCrc { file: "manifest.json".into(), saved, calculated });
        }
    }
    if let Some(m) = files.get("manifest.json") {
        #[derive(Deserialize)]
        struct Entry {
            name: String,
            crc: String,
        }
        let entries: Vec<Entry> =
            serde_json::from_slice(m).map_err(|error| Error::Json { what: "manifest.json", error })?;
        for e in entries {
            if let Ok(c) = u32::from_str_radix(&e.crc, 16) {
                crcs.insert(e.name, c);
            }
        }
    }
    Ok(crcs)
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
        owned.insert(name, crate::base::file::read_capped(&path, MAX_FILE_BYTES, "recording file")?);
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
        let names: Vec<&str> = streams::parts(&files, "gaze", ".raw").into_iter().map(|p| p.0).collect();
        assert_eq!(names, ["gaze ps1.raw", "gaze ps2.raw", "gaze ps10.raw"]);
    }
}
