//! Pupil Labs exports: the Pupil Cloud "Timeseries + Scene Video" download.
//!
//! Files (all CSV with a header row, comma-separated; time stamps in UTC ns):
//!
//! | file | columns read |
//! | --- | --- |
//! | `gaze.csv` | `timestamp [ns]`, `gaze x [px]`, `gaze y [px]`, `worn` (optional, 1/0 or true/false) |
//! | `world_timestamps.csv` | `timestamp [ns]` |
//! | `fixations.csv` | `fixation id`, `start timestamp [ns]`, `end timestamp [ns]`, `fixation x [px]`, `fixation y [px]` |
//! | `blinks.csv` | `blink id`, `start timestamp [ns]`, `end timestamp [ns]` |
//! | `scene_camera.json` | `camera_matrix` and `distortion_coefficients` (or the older `dist_coefs`) |
//!
//! Columns are found by name, so extra columns (`section id`, `azimuth [deg]`, ...) and any
//! order are fine. [`cloud_export_files`] writes the same layout (what the simulator exports).

use crate::base::camera::CameraModel;
use crate::base::gaze::{check_fixations, Blink, Fixation, GazeRecording, GazeSample};
use crate::{Error, Result};

/// The files of one export, as bytes (`None`: not in the export).
#[derive(Debug, Clone, Copy, Default)]
pub struct CloudExport<'a> {
    /// `gaze.csv` (required).
    pub gaze_csv: &'a [u8],
    /// `world_timestamps.csv`.
    pub world_timestamps_csv: Option<&'a [u8]>,
    /// `fixations.csv`.
    pub fixations_csv: Option<&'a [u8]>,
    /// `blinks.csv`.
    pub blinks_csv: Option<&'a [u8]>,
    /// `scene_camera.json`.
    pub scene_camera_json: Option<&'a [u8]>,
    /// `info.json` (checked as the native reader checks it; nothing of it is used yet).
    pub info_json: Option<&'a [u8]>,
    /// Scene image size; `None`: from the principal point (Neon 1600x1200 when `cx > 700`,
    /// otherwise Invisible 1088x1080), since `scene_camera.json` carries no size.
    pub size_px: Option<[u32; 2]>,
}

impl<'a> CloudExport<'a> {
    /// The files an export is read from; `gaze.csv` (the first) is required.
    pub const FILES: [&'static str; 6] =
        ["gaze.csv", "world_timestamps.csv", "fixations.csv", "blinks.csv", "scene_camera.json", "info.json"];

    /// The export made of the files `get` finds by name; `None` without `gaze.csv`.
    pub fn from_files(get: impl Fn(&str) -> Option<&'a [u8]>) -> Option<Self> {
        Some(Self {
            gaze_csv: get("gaze.csv")?,
            world_timestamps_csv: get("world_timestamps.csv"),
            fixations_csv: get("fixations.csv"),
            blinks_csv: get("blinks.csv"),
            scene_camera_json: get("scene_camera.json"),
            info_json: get("info.json"),
            size_px: None,
        })
    }
}

/// Rows of a CSV with named columns.
struct Table {
    file: &'static str,
    header: Vec<String>,
    rows: Vec<(u64, csv::StringRecord)>,
}

impl Table {
    fn parse(file: &'static str, bytes: &[u8]) -> Result<Self> {
        let mut reader = csv::ReaderBuilder::new().has_headers(true).flexible(false).from_reader(bytes);
        let header = reader
            .headers()
            .map_err(|e| Error::Table { file: file.into(), line: 1, column: "-".into(), message: e.to_string() })?
            .iter()
            .map(|h| h.trim().to_string())
            .collect();
        let mut rows = Vec::new();
        for record in reader.records() {
            let record = record.map_err(|e| Error::Table {
                file: file.into(),
                line: e.position().map_or(0, |p| p.line()),
                column: "-".into(),
                message: e.to_string(),
            })?;
            let line = record.position().map_or(0, |p| p.line());
            rows.push((line, record));
        }
        Ok(Self { file, header, rows })
    }

    fn column(&self, name: &str) -> Result<usize> {
        self.header.iter().position(|h| h == name).ok_or_else(|| Error::Table {
            file: self.file.into(),
            line: 1,
            column: name.into(),
            message: format!("missing (header has {:?})", self.header),
        })
    }

    fn field<'r>(&self, row: &'r (u64, csv::StringRecord), col: usize, name: &str) -> Result<&'r str> {
        row.1.get(col).map(str::trim).ok_or_else(|| Error::Table {
            file: self.file.into(),
            line: row.0,
            column: name.into(),
            message: "missing value".into(),
        })
    }

    fn parse_field<T: std::str::FromStr>(&self, row: &(u64, csv::StringRecord), col: usize, name: &str) -> Result<T> {
        let v = self.field(row, col, name)?;
        v.parse().map_err(|_| Error::Table {
            file: self.file.into(),
            line: row.0,
            column: name.into(),
            message: format!("{v:?} is not a valid {}", std::any::type_name::<T>()),
        })
    }

    /// An `i64` time stamp; Pupil's exports write integers, but a float in ns is accepted.
    fn stamp(&self, row: &(u64, csv::StringRecord), col: usize, name: &str) -> Result<i64> {
        let v = self.field(row, col, name)?;
        if let Ok(ns) = v.parse::<i64>() {
            return Ok(ns);
        }
        match v.parse::<f64>() {
            Ok(f) if f.is_finite() && f.abs() < 9.2e18 => Ok(f.round() as i64),
            _ => Err(Error::Table {
                file: self.file.into(),
                line: row.0,
                column: name.into(),
                message: format!("{v:?} is not a time stamp in ns"),
            }),
        }
    }

    fn ordered(&self, stamps: &[i64], name: &str) -> Result<()> {
        // Equal stamps are refused as backward ones are (the native reader does the same).
        if let Some(i) = stamps.windows(2).position(|w| w[1] <= w[0]) {
            let line = self.rows.get(i + 1).map_or(0, |r| r.0);
            let how = if stamps[i + 1] == stamps[i] { "does not advance" } else { "goes backwards" };
            return Err(Error::Table {
                file: self.file.into(),
                line,
                column: name.into(),
                message: format!("time {how}: {} after {}", stamps[i + 1], stamps[i]),
            });
        }
        Ok(())
    }
}

/// Read a Pupil Cloud "Timeseries + Scene Video" export. Errors name the file, line, column and
/// value; time stamps must not go backwards. NaN gaze (no detection) is kept as NaN.
pub fn read_cloud_export(export: &CloudExport<'_>) -> Result<GazeRecording> {
    if let Some(info) = export.info_json {
        // The same rule as a native folder's: a garbage info.json is an error in both.
        serde_json::from_slice::<crate::io::neon::RecordingInfo>(info)
            .map_err(|error| Error::Json { what: "info.json", error })?;
    }
    let mut rec = GazeRecording::default();
    let gaze = Table::parse("gaze.csv", export.gaze_csv)?;
    let (ts, gx, gy) = (gaze.column("timestamp [ns]")?, gaze.column("gaze x [px]")?, gaze.column("gaze y [px]")?);
    let worn = gaze.column("worn").ok();
    for row in &gaze.rows {
        let worn = match worn {
            None => true,
            Some(c) => match gaze.field(row, c, "worn")? {
                "1" | "1.0" | "true" | "True" | "TRUE" => true,
                "0" | "0.0" | "false" | "False" | "FALSE" => false,
                other => {
                    return Err(Error::Table {
                        file: "gaze.csv".into(),
                        line: row.0,
                        column: "worn".into(),
                        message: format!("{other:?} is not 1/0 or true/false"),
                    })
                }
            },
        };
        rec.gaze.push(GazeSample {
            stamp_ns: gaze.stamp(row, ts, "timestamp [ns]")?,
            x_px: gaze.parse_field(row, gx, "gaze x [px]")?,
            y_px: gaze.parse_field(row, gy, "gaze y [px]")?,
            worn,
        });
    }
    gaze.ordered(&rec.gaze.iter().map(|g| g.stamp_ns).collect::<Vec<_>>(), "timestamp [ns]")?;
    if let Some(bytes) = export.world_timestamps_csv {
        let t = Table::parse("world_timestamps.csv", bytes)?;
        let c = t.column("timestamp [ns]")?;
        rec.world_stamps_ns = t.rows.iter().map(|r| t.stamp(r, c, "timestamp [ns]")).collect::<Result<_>>()?;
        t.ordered(&rec.world_stamps_ns, "timestamp [ns]")?;
    }
    if let Some(bytes) = export.fixations_csv {
        let t = Table::parse("fixations.csv", bytes)?;
        let cols = [
            t.column("fixation id")?,
            t.column("start timestamp [ns]")?,
            t.column("end timestamp [ns]")?,
            t.column("fixation x [px]")?,
            t.column("fixation y [px]")?,
        ];
        for r in &t.rows {
            let f = Fixation {
                id: t.parse_field(r, cols[0], "fixation id")?,
                start_ns: t.stamp(r, cols[1], "start timestamp [ns]")?,
                end_ns: t.stamp(r, cols[2], "end timestamp [ns]")?,
                x_px: t.parse_field(r, cols[3], "fixation x [px]")?,
                y_px: t.parse_field(r, cols[4], "fixation y [px]")?,
            };
            if f.end_ns < f.start_ns {
                return Err(Error::Table {
                    file: "fixations.csv".into(),
                    line: r.0,
                    column: "end timestamp [ns]".into(),
                    message: format!("{} is before the start {}", f.end_ns, f.start_ns),
                });
            }
            rec.fixations.push(f);
        }
        check_fixations(&rec.fixations, "fixations.csv")?;
    }
    if let Some(bytes) = export.blinks_csv {
        let t = Table::parse("blinks.csv", bytes)?;
        let cols = [t.column("blink id")?, t.column("start timestamp [ns]")?, t.column("end timestamp [ns]")?];
        for r in &t.rows {
            rec.blinks.push(Blink {
                id: t.parse_field(r, cols[0], "blink id")?,
                start_ns: t.stamp(r, cols[1], "start timestamp [ns]")?,
                end_ns: t.stamp(r, cols[2], "end timestamp [ns]")?,
            });
        }
    }
    if let Some(bytes) = export.scene_camera_json {
        let [w, h] = match export.size_px {
            Some(s) => s,
            None => {
                let probe = CameraModel::from_pupil_scene_camera_json(bytes, 1088, 1080)?;
                if probe.cx > 700.0 {
                    [1600, 1200]
                } else {
                    [1088, 1080]
                }
            }
        };
        rec.camera = Some(CameraModel::from_pupil_scene_camera_json(bytes, w, h)?);
    }
    Ok(rec)
}

/// Read an export folder (`gaze.csv` required; the other files when present).
#[cfg(feature = "native")]
pub fn read_cloud_dir(dir: &std::path::Path) -> Result<GazeRecording> {
    let read = |name: &str| -> Result<Option<Vec<u8>>> {
        let p = dir.join(name);
        match crate::base::file::read_capped(&p, crate::io::neon::MAX_FILE_BYTES, "Pupil Cloud export file") {
            Ok(b) => Ok(Some(b)),
            Err(Error::Io { error, .. }) if error.kind() == std::io::ErrorKind::NotFound && name != "gaze.csv" => {
                Ok(None)
            }
            Err(e) => Err(e),
        }
    };
    let mut files = std::collections::BTreeMap::new();
    for name in CloudExport::FILES {
        if let Some(bytes) = read(name)? {
            files.insert(name, bytes);
        }
    }
    let export = CloudExport::from_files(|n| files.get(n).map(Vec::as_slice)).ok_or_else(|| Error::Io {
        path: dir.join("gaze.csv").display().to_string(),
        error: std::io::ErrorKind::NotFound.into(),
    })?;
    read_cloud_export(&export)
}

/// The scene frames of a recording folder: `DIR/frames/*.png|jpg|jpeg` in name order (the `k`-th
/// file is row `k` of `world_timestamps.csv`; ffmpeg's `%06d.png` numbering from 1 sorts the same
/// way). Empty when there is no `frames/` folder.
#[cfg(feature = "native")]
pub fn frame_paths(dir: &std::path::Path) -> Result<Vec<std::path::PathBuf>> {
    let frames = dir.join("frames");
    if !frames.is_dir() {
        return Ok(Vec::new());
    }
    let io = |error| Error::Io { path: frames.display().to_string(), error };
    let mut paths: Vec<std::path::PathBuf> = std::fs::read_dir(&frames)
        .map_err(io)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            matches!(
                p.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref(),
                Some("png" | "jpg" | "jpeg")
            )
        })
        .collect();
    paths.sort();
    Ok(paths)
}

/// Read scene frame `index` of a recording folder as RGB8 `(width, height, pixels)`.
#[cfg(feature = "native")]
pub fn read_frame(dir: &std::path::Path, index: usize) -> Result<crate::base::image::RgbImage> {
    let paths = frame_paths(dir)?;
    let path = paths.get(index).ok_or_else(|| Error::Table {
        file: dir.join("frames").display().to_string(),
        line: 0,
        column: "-".into(),
        message: format!("frame {index} asked, the folder holds {}", paths.len()),
    })?;
    let bytes = crate::base::file::read_capped(path, crate::base::file::MAX_IMAGE_BYTES, "scene frame")?;
    let hint = path.extension().and_then(|e| e.to_str()).unwrap_or("");
    crate::io::log::rgb_from_compressed(&bytes, hint).map_err(|e| Error::Table {
        file: path.display().to_string(),
        line: 0,
        column: "-".into(),
        message: e.to_string(),
    })
}

/// The export's files for `rec`, as Pupil Cloud names and lays them out (`section id` and
/// `recording id` filled with the given ids; `azimuth`/`elevation` from the camera when there is
/// one). Numbers are written in their shortest exact form, so [`read_cloud_export`] reads back
/// exactly what was written.
pub fn cloud_export_files(rec: &GazeRecording, recording_id: &str) -> Vec<(&'static str, Vec<u8>)> {
    use std::fmt::Write;
    let section = "00000000-0000-0000-0000-000000000000";
    let angles = |x: f32, y: f32| -> (String, String) {
        let ray = rec.camera.as_ref().and_then(|c| c.unproject(glam::DVec2::new(f64::from(x), f64::from(y))));
        match ray {
            Some(r) => {
                let az = r.x.atan2(r.z).to_degrees();
                let el = (-r.y).atan2((r.x * r.x + r.z * r.z).sqrt()).to_degrees();
                (format!("{az:.4}"), format!("{el:.4}"))
            }
            None => (String::new(), String::new()),
        }
    };
    let in_event = |t: i64, s: i64, e: i64| t >= s && t <= e;
    let mut gaze = String::from(
        "section id,recording id,timestamp [ns],gaze x [px],gaze y [px],worn,fixation id,blink id,azimuth [deg],elevation [deg]\n",
    );
    for g in &rec.gaze {
        let fix = rec.fixations.iter().find(|f| in_event(g.stamp_ns, f.start_ns, f.end_ns)).map(|f| f.id.to_string());
        let blink = rec.blinks.iter().find(|b| in_event(g.stamp_ns, b.start_ns, b.end_ns)).map(|b| b.id.to_string());
        let (az, el) = angles(g.x_px, g.y_px);
        let _ = writeln!(
            gaze,
            "{section},{recording_id},{},{},{},{},{},{},{az},{el}",
            g.stamp_ns,
            g.x_px,
            g.y_px,
            if g.worn { "1.0" } else { "0.0" },
            fix.unwrap_or_default(),
            blink.unwrap_or_default()
        );
    }
    let mut world = String::from("section id,recording id,timestamp [ns]\n");
    for t in &rec.world_stamps_ns {
        let _ = writeln!(world, "{section},{recording_id},{t}");
    }
    let mut fixations = String::from(
        "section id,recording id,fixation id,start timestamp [ns],end timestamp [ns],duration [ms],fixation x [px],fixation y [px],azimuth [deg],elevation [deg]\n",
    );
    for f in &rec.fixations {
        let (az, el) = angles(f.x_px, f.y_px);
        let _ = writeln!(
            fixations,
            "{section},{recording_id},{},{},{},{},{},{},{az},{el}",
            f.id,
            f.start_ns,
            f.end_ns,
            (f.end_ns - f.start_ns) / 1_000_000,
            f.x_px,
            f.y_px
        );
    }
    let mut blinks =
        String::from("section id,recording id,blink id,start timestamp [ns],end timestamp [ns],duration [ms]\n");
    for b in &rec.blinks {
        let _ = writeln!(
            blinks,
            "{section},{recording_id},{},{},{},{}",
            b.id,
            b.start_ns,
            b.end_ns,
            (b.end_ns - b.start_ns) / 1_000_000
        );
    }
    let mut files = vec![
        ("gaze.csv", gaze.into_bytes()),
        ("world_timestamps.csv", world.into_bytes()),
        ("fixations.csv", fixations.into_bytes()),
        ("blinks.csv", blinks.into_bytes()),
    ];
    if let Some(c) = &rec.camera {
        let d = c.distortion_coefficients();
        let json = serde_json::json!({
            "camera_matrix": [[c.fx, 0.0, c.cx], [0.0, c.fy, c.cy], [0.0, 0.0, 1.0]],
            "distortion_coefficients": [d],
            "serial_number": "gazepick-sim",
        });
        files.push(("scene_camera.json", serde_json::to_vec_pretty(&json).unwrap_or_default()));
    }
    files
}

/// A glasses recording folder read whole, and which kind it was.
#[cfg(feature = "native")]
#[derive(Debug, Clone)]
pub struct RecordingDir {
    /// The gaze, fixations, blinks, frame stamps and camera.
    pub recording: GazeRecording,
    /// `"Pupil Cloud export"` or `"native recording"`.
    pub kind: &'static str,
    /// Its `info.json`, when it has one.
    pub info: Option<crate::io::neon::RecordingInfo>,
}

/// Read a glasses recording folder: a Pupil Cloud export when it holds `gaze.csv`, else a
/// native Neon / Pupil Invisible folder ([`crate::io::neon::read_native_dir`]). The one place
/// that tells the two apart.
#[cfg(feature = "native")]
pub fn read_recording_dir(dir: &std::path::Path) -> Result<RecordingDir> {
    let names: Vec<String> = std::fs::read_dir(dir)
        .map_err(|error| Error::Io { path: dir.display().to_string(), error })?
        .filter_map(|e| e.ok().map(|e| e.file_name().to_string_lossy().into_owned()))
        .collect();
    let native_gaze = |n: &String| n.starts_with("gaze ps") || n.starts_with("gaze_200hz");
    if !names.iter().any(|n| n == "gaze.csv" || native_gaze(n)) {
        let mut shown: Vec<&str> = names.iter().map(String::as_str).take(8).collect();
        shown.sort_unstable();
        let holds = if names.is_empty() {
            "nothing".to_string()
        } else {
            format!("{shown:?}{}", if names.len() > 8 { " ..." } else { "" })
        };
        return Err(Error::NotRecording { holds });
    }
    if dir.join("gaze.csv").is_file() {
        let recording = read_cloud_dir(dir)?;
        let path = dir.join("info.json");
        let info = match path.is_file() {
            true => {
                let bytes = crate::base::file::read_capped(&path, crate::io::neon::MAX_FILE_BYTES, "info.json")?;
                Some(serde_json::from_slice(&bytes).map_err(|error| Error::Json { what: "info.json", error })?)
            }
            false => None,
        };
        Ok(RecordingDir { recording, kind: "Pupil Cloud export", info })
    } else {
        let native = crate::io::neon::read_native_dir(dir)?;
        Ok(RecordingDir { recording: native.recording, kind: "native recording", info: Some(native.info) })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_column_is_named() {
        let err =
            read_cloud_export(&CloudExport { gaze_csv: b"timestamp [ns],gaze x [px]\n1,2\n", ..Default::default() })
                .expect_err("must fail")
                .to_string();
        assert!(err.contains("gaze.csv") && err.contains("gaze y [px]"), "{err}");
    }

    #[test]
    fn bad_value_names_line_and_column() {
        let csv = b"timestamp [ns],gaze x [px],gaze y [px],worn\n10,1.5,2.5,1\n20,abc,2.5,1\n";
        let err =
            read_cloud_export(&CloudExport { gaze_csv: csv, ..Default::default() }).expect_err("must fail").to_string();
        assert!(err.contains("gaze.csv:3") && err.contains("gaze x [px]") && err.contains("abc"), "{err}");
    }

    #[test]
    fn backwards_time_is_an_error() {
        let csv = b"timestamp [ns],gaze x [px],gaze y [px]\n20,1,2\n10,1,2\n";
        let err =
            read_cloud_export(&CloudExport { gaze_csv: csv, ..Default::default() }).expect_err("must fail").to_string();
        assert!(err.contains("backwards"), "{err}");
    }

    #[test]
    fn round_trip() {
        let rec = GazeRecording {
            gaze: vec![
                GazeSample { stamp_ns: 1_700_000_000_000_000_000, x_px: 512.3456, y_px: 1.0 / 3.0, worn: true },
                GazeSample { stamp_ns: 1_700_000_000_005_000_000, x_px: f32::NAN, y_px: f32::NAN, worn: false },
            ],
            world_stamps_ns: vec![1_700_000_000_000_000_000],
            fixations: vec![Fixation { id: 1, start_ns: 1, end_ns: 2, x_px: 3.25, y_px: 4.5 }],
            blinks: vec![Blink { id: 1, start_ns: 5, end_ns: 9 }],
            camera: Some(CameraModel::pupil_invisible()),
        };
        let files = cloud_export_files(&rec, "r1");
        let get = |n: &str| files.iter().find(|f| f.0 == n).map(|f| f.1.as_slice());
        let back = read_cloud_export(&CloudExport::from_files(get).expect("gaze.csv")).expect("read back");
        assert_eq!(back.gaze[0], rec.gaze[0]);
        assert!(back.gaze[1].x_px.is_nan() && !back.gaze[1].worn);
        assert_eq!(back.world_stamps_ns, rec.world_stamps_ns);
        assert_eq!(back.fixations, rec.fixations);
        assert_eq!(back.blinks, rec.blinks);
        assert_eq!(back.camera, rec.camera);
    }
}
