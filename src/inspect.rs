//! `gazepick inspect`: what an input holds, like `mcap info`, for every input the tool reads.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::{Context, Result};
use gazepick_core::io::messages::{Container, MessageSource};
use gazepick_core::io::rosmsg::{Schema, Wire};
use serde_json::{json, Value};

/// Summarise `path` (MCAP, ROS 1 bag, rosbag2 `.db3` or folder, PCD, or a Pupil Labs folder) as
/// JSON.
pub fn inspect(path: &Path) -> Result<Value> {
    if path.is_dir() && !crate::inputs::is_log(path) {
        return recording(path);
    }
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    use gazepick_core::base::file::{read_capped, MAX_PCD_BYTES};
    match ext.as_str() {
        _ if crate::inputs::is_log(path) => {
            let log = gazepick_core::io::messages::open_log(path)?;
            let kind = match log.container() {
                Container::Mcap => "mcap",
                Container::Bag => "bag",
                Container::Db3 => "db3",
            };
            log_info(log, kind).with_context(|| format!("reading {}", path.display()))
        }
        "pcd" => {
            let bytes = read_capped(path, MAX_PCD_BYTES, "PCD")?;
            let c =
                gazepick_core::io::pcd::read_pcd(&bytes).with_context(|| format!("reading PCD {}", path.display()))?;
            let valid = c.points.iter().filter(|p| p.is_finite()).count();
            let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
            for p in c.points.iter().filter(|p| p.is_finite()) {
                for k in 0..3 {
                    lo[k] = lo[k].min(p[k]);
                    hi[k] = hi[k].max(p[k]);
                }
            }
            Ok(json!({
                "kind": "pcd", "width": c.width, "height": c.height, "organized": c.height > 1,
                "points": c.points.len(), "valid_points": valid, "colors": c.colors.is_some(),
                "bounds_m": if valid > 0 { json!([lo, hi]) } else { Value::Null },
            }))
        }
        other => {
            anyhow::bail!(
                "{}: unsupported input type {other:?} (expected .mcap, .bag, .db3, .pcd or a folder)",
                path.display()
            )
        }
    }
}

fn recording(dir: &Path) -> Result<Value> {
    let r = gazepick_core::io::pupil::read_recording_dir(dir).with_context(|| format!("reading {}", dir.display()))?;
    let (rec, kind) = (r.recording, r.kind);
    let span = |s: &[i64]| match (s.first(), s.last()) {
        (Some(a), Some(b)) if b > a => {
            json!({"start_ns": a, "end_ns": b, "rate_hz": (s.len() - 1) as f64 / ((b - a) as f64 * 1e-9)})
        }
        _ => Value::Null,
    };
    let gaze_t: Vec<i64> = rec.gaze.iter().map(|g| g.stamp_ns).collect();
    Ok(json!({
        "kind": kind,
        "gaze": {"samples": rec.gaze.len(), "worn": rec.gaze.iter().filter(|g| g.worn).count(), "time": span(&gaze_t)},
        "scene_frames": {"count": rec.world_stamps_ns.len(), "time": span(&rec.world_stamps_ns)},
        "fixations": rec.fixations.len(),
        "blinks": rec.blinks.len(),
        "scene_camera": rec.camera.map(|c| json!({
            "width": c.width_px, "height": c.height_px, "fx": c.fx, "fy": c.fy, "cx": c.cx, "cy": c.cy,
            "distortion": c.distortion_coefficients(),
        })),
    }))
}

#[derive(Default)]
struct Topic {
    schema: String,
    schema_encoding: String,
    encoding: String,
    count: u64,
    first: u64,
    last: u64,
    detail: Option<Value>,
}

/// Topics, counts, times and a first message's details, in one pass over the log (any length).
fn log_info(source: impl MessageSource, kind: &str) -> Result<Value> {
    let mut topics: BTreeMap<String, Topic> = BTreeMap::new();
    let mut schemas: BTreeMap<u16, Option<(Schema, Wire)>> = BTreeMap::new();
    let mut frames = std::collections::BTreeSet::new();
    use gazepick_core::io::messages::{stream_messages, Flow, Message, MAX_RECORD_BYTES};
    let mut visit = |msg: Message<'_>| -> gazepick_core::Result<()> {
        let ch = msg.channel;
        let t = topics.entry(ch.topic.clone()).or_insert_with(|| Topic {
            schema: ch.schema_name.clone(),
            schema_encoding: ch.schema_encoding.clone(),
            encoding: ch.message_encoding.clone(),
            first: msg.log_time,
            ..Topic::default()
        });
        t.count += 1;
        t.first = t.first.min(msg.log_time);
        t.last = t.last.max(msg.log_time);
        if ch.schema_id == 0 {
            return Ok(());
        }
        let parsed = schemas.entry(ch.schema_id).or_insert_with(|| {
            let wire = match (ch.schema_encoding.as_str(), ch.message_encoding.as_str()) {
                ("ros1msg", "ros1") => Wire::Ros1,
                ("ros2msg", "cdr") => Wire::Cdr,
                _ => return None,
            };
            Schema::parse(&ch.schema_name, &String::from_utf8_lossy(&ch.schema_data)).ok().map(|p| (p, wire))
        });
        let Some((schema, wire)) = parsed.as_ref() else { return Ok(()) };
        let is_tf = schema.name == "tf2_msgs/TFMessage";
        if t.detail.is_some() && !is_tf {
            return Ok(());
        }
        let Ok(v) = schema.decode(msg.data, *wire) else { return Ok(()) };
        let topic = ch.topic.as_str();
        match schema.name.as_str() {
            "sensor_msgs/CameraInfo" => {
                if let Ok(c) = gazepick_core::io::log::camera_info_from_value(&v, topic)
                    .and_then(|(_, info)| gazepick_core::base::camera::CameraModel::from_camera_info(&info))
                {
                    t.detail = Some(json!({"width": c.width_px, "height": c.height_px, "fx": c.fx, "fy": c.fy,
                        "cx": c.cx, "cy": c.cy, "distortion": c.distortion_coefficients()}));
                }
            }
            "sensor_msgs/Image" => {
                if let Ok(i) = gazepick_core::io::log::image_from_value(&v, topic) {
                    t.detail = Some(
                        json!({"width": i.width, "height": i.height, "encoding": i.encoding, "frame_id": i.header.frame_id}),
                    );
                }
            }
            "sensor_msgs/CompressedImage" => {
                t.detail = Some(json!({"format": v.get("format").and_then(|f| f.as_str()).unwrap_or("")}));
            }
            _ if is_tf => {
                if let Ok(list) = gazepick_core::io::log::transforms_from_value(&v, topic) {
                    for t in list {
                        frames.insert(format!("{} -> {}", t.parent, t.child));
                    }
                }
            }
            _ => {}
        }
        Ok(())
    };
    stream_messages(source, MAX_RECORD_BYTES, |m| visit(m).map(|()| Flow::Go))?;
    let start = topics.values().map(|t| t.first).min().unwrap_or(0);
    let end = topics.values().map(|t| t.last).max().unwrap_or(0);
    Ok(json!({
        "kind": kind,
        "start_ns": start,
        "end_ns": end,
        "duration_s": (end.saturating_sub(start)) as f64 * 1e-9,
        "messages": topics.values().map(|t| t.count).sum::<u64>(),
        "topics": topics.iter().map(|(name, t)| json!({
            "topic": name, "schema": t.schema, "schema_encoding": t.schema_encoding, "encoding": t.encoding,
            "messages": t.count,
            "rate_hz": if t.count > 1 && t.last > t.first { Some((t.count - 1) as f64 / ((t.last - t.first) as f64 * 1e-9)) } else { None },
            "detail": t.detail,
        })).collect::<Vec<_>>(),
        "transforms": frames.into_iter().collect::<Vec<_>>(),
    }))
}

/// Human-readable form of [`inspect`]'s JSON.
pub fn print(v: &Value) {
    match v["kind"].as_str() {
        Some(kind @ ("mcap" | "bag" | "db3")) => {
            let container = match kind {
                "mcap" => "MCAP",
                "bag" => "ROS 1 bag",
                _ => "rosbag2 (sqlite3)",
            };
            println!("{container}: {} messages over {:.3} s", v["messages"], v["duration_s"].as_f64().unwrap_or(0.0));
            println!("{:<40} {:<34} {:>8} {:>9}  detail", "topic", "schema (encoding)", "messages", "rate Hz");
            for t in v["topics"].as_array().into_iter().flatten() {
                let rate = t["rate_hz"].as_f64().map_or("-".to_string(), |r| format!("{r:.1}"));
                let detail = if t["detail"].is_null() { String::new() } else { t["detail"].to_string() };
                println!(
                    "{:<40} {:<34} {:>8} {:>9}  {detail}",
                    t["topic"].as_str().unwrap_or(""),
                    format!("{} ({})", t["schema"].as_str().unwrap_or(""), t["encoding"].as_str().unwrap_or("")),
                    t["messages"],
                    rate
                );
            }
            for f in v["transforms"].as_array().into_iter().flatten() {
                println!("tf: {}", f.as_str().unwrap_or(""));
            }
        }
        _ => println!("{}", serde_json::to_string_pretty(v).unwrap_or_default()),
    }
}
