//! The streams of a native recording: gaze with `worn`, the device's fixations, saccades and
//! blinks, every other `.dtype` stream, scene stamps, events and `info.json`. Every file taken is
//! checked against the manifest's CRC-32.

use std::collections::BTreeMap;

use crate::base::camera::CameraModel;
use crate::base::gaze::{check_fixations, Blink, Fixation, GazeSample};
use crate::io::neon::dtype::{Dtype, Scalar};
use crate::io::neon::{neon_scene_camera, NativeRecording, Stream};
use crate::{Error, Result};

/// The parts of stream `stem` (`"gaze"` -> `gaze ps1.raw`, `gaze ps2.raw`, ...) with suffix
/// `ext`, in part order.
pub(super) fn parts<'a>(files: &'a BTreeMap<String, &'a [u8]>, stem: &str, ext: &str) -> Vec<(&'a str, &'a [u8])> {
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

/// The files a read checked (against the manifest's CRC-32) and took, in order.
pub(super) struct Taken<'c> {
    pub(super) crcs: &'c BTreeMap<String, u32>,
    pub(super) read: Vec<String>,
}

impl Taken<'_> {
    fn take(&mut self, name: &str, bytes: &[u8]) -> Result<()> {
        verify(self.crcs, name, bytes)?;
        self.read.push(name.to_string());
        Ok(())
    }
}

/// Gaze (with `worn`): the real-time parts, else the 200 Hz post-hoc stream. Required.
pub(super) fn read_gaze(
    files: &BTreeMap<String, &[u8]>,
    taken: &mut Taken<'_>,
    out: &mut NativeRecording,
) -> Result<()> {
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
    // Equal stamps are refused as backward ones are (the Pupil Cloud reader does the same).
    if let Some(i) = out.recording.gaze.windows(2).position(|w| w[1].stamp_ns <= w[0].stamp_ns) {
        let g = &out.recording.gaze;
        let how = if g[i + 1].stamp_ns == g[i].stamp_ns { "does not advance" } else { "goes backwards" };
        return Err(Error::Table {
            file: "gaze".into(),
            line: i as u64 + 2,
            column: "timestamp".into(),
            message: format!(
                "time {how} at record {}: {} after {}",
                i + 1,
                out.recording.gaze[i + 1].stamp_ns,
                out.recording.gaze[i].stamp_ns
            ),
        });
    }
    Ok(())
}

/// Fixations and saccades, blinks, and the scene frames' stamps.
pub(super) fn read_events_of_the_eyes(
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

    check_fixations(&out.recording.fixations, "fixations psN.raw")?;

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
pub(super) fn read_streams(
    files: &BTreeMap<String, &[u8]>,
    taken: &mut Taken<'_>,
    out: &mut NativeRecording,
) -> Result<()> {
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
pub(super) fn read_extras(
    files: &BTreeMap<String, &[u8]>,
    taken: &mut Taken<'_>,
    out: &mut NativeRecording,
) -> Result<()> {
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
        out.info = serde_json::from_slice(b).map_err(|error| Error::Json { what: "info.json", error })?;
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
