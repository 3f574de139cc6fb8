//! Long logs for the memory and throughput checks: a generated log (one robot frame and one
//! wearer trial, [`crate::record::write_log`]) stretched to any length. The robot frame repeats
//! at `robot_hz` (depth, colour and their camera infos, each restamped); the wearer's trial
//! repeats back to back (scene frames, gaze, glasses pose and camera info, shifted by whole
//! cycles), so a 10-minute log holds 18,000 depth frames, 18,000 scene frames and 120,000 gaze
//! samples of a 30 Hz / 200 Hz recording. `/tf_static` is written once; the JSON truth topics
//! are left out (a repeated trial is not a new one). Messages are written in time order, one
//! cycle at a time, in large zstd chunks (repeated frames compress to almost nothing).

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use gazepick_core::io::log::{
    camera_info_from_cdr, compressed_image_from_cdr, gaze_from_cdr, image_from_cdr, tf_message_from_cdr,
};
use gazepick_core::io::mcapread::{for_each_message, MAX_RECORD_BYTES};
use gazepick_core::io::ros2::Time;

use crate::error::{Error, Result};
use crate::record::topics;

/// What [`stretch_log`] wrote.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stretched {
    /// Messages written.
    pub messages: u64,
    /// Robot frames (depth images) written.
    pub robot_frames: u64,
    /// Copies of the wearer's trial.
    pub trials: u64,
}

/// A channel of the input and its messages (stamp, payload).
struct Input {
    schema: (String, String, Vec<u8>),
    encoding: String,
    messages: Vec<(i64, Vec<u8>)>,
}

/// The payload of a message on `topic` restamped by `shift_ns` (its header, or every
/// transform's); `None` for topics that are not restamped (left out).
fn restamp(topic: &str, data: &[u8], shift_ns: i64) -> Result<Option<Vec<u8>>> {
    let at = |t: Time| Time::from_ns(t.to_ns() + shift_ns);
    Ok(Some(match topic {
        topics::DEPTH | topics::RGB => {
            let mut m = image_from_cdr(data)?;
            m.header.stamp = at(m.header.stamp);
            m.encode()
        }
        topics::DEPTH_INFO | topics::RGB_INFO | topics::GLASSES_INFO => {
            let mut m = camera_info_from_cdr(data)?;
            m.header.stamp = at(m.header.stamp);
            m.encode()
        }
        topics::GLASSES_IMAGE => {
            let mut m = compressed_image_from_cdr(data)?;
            m.header.stamp = at(m.header.stamp);
            m.encode()
        }
        topics::GAZE => {
            let mut m = gaze_from_cdr(data)?;
            m.header.stamp = at(m.header.stamp);
            m.encode()
        }
        topics::TF | topics::TF_STATIC => {
            let mut m = tf_message_from_cdr(data)?;
            for t in &mut m.transforms {
                t.header.stamp = at(t.header.stamp);
            }
            m.encode()
        }
        _ => return Ok(None),
    }))
}

/// Stretch the generated log `input` to `duration_s` seconds (robot frames at `robot_hz`) into
/// `out`. Errors when `input` lacks a depth image or a wearer trial, or the figures are not
/// positive.
pub fn stretch_log<W: Write + Seek>(input: &[u8], out: W, duration_s: f64, robot_hz: f64) -> Result<Stretched> {
    if !(duration_s.is_finite() && duration_s > 0.0 && robot_hz.is_finite() && robot_hz > 0.0) {
        return Err(Error::Encode {
            what: "long log",
            message: format!("duration {duration_s} s and robot rate {robot_hz} Hz must be positive"),
        });
    }
    let mut channels: BTreeMap<String, Input> = BTreeMap::new();
    for_each_message(input, MAX_RECORD_BYTES, |m| {
        let ch = m.channel;
        let c = channels.entry(ch.topic.clone()).or_insert_with(|| Input {
            schema: (ch.schema_name.clone(), ch.schema_encoding.clone(), ch.schema_data.clone()),
            encoding: ch.message_encoding.clone(),
            messages: Vec::new(),
        });
        c.messages.push((m.log_time as i64, m.data.to_vec()));
        Ok(())
    })?;
    let missing = |what: &str| Error::Encode { what: "long log", message: format!("the input log has no {what}") };
    let t0 = channels.get(topics::DEPTH).and_then(|c| c.messages.first()).ok_or_else(|| missing("depth image"))?.0;
    let glasses = [topics::GLASSES_IMAGE, topics::GAZE, topics::TF, topics::GLASSES_INFO];
    let end_ns = glasses
        .iter()
        .filter_map(|t| channels.get(*t))
        .flat_map(|c| c.messages.iter().map(|m| m.0))
        .max()
        .ok_or_else(|| missing("wearer trial"))?;
    // One cycle: the trial from the robot frame on, and a second's pause.
    let cycle_ns = (end_ns - t0).max(0) + 1_000_000_000;
    let duration_ns = (duration_s * 1e9) as i64;
    let period_ns = (1e9 / robot_hz) as i64;

    let mut w = mcap::WriteOptions::new()
        .profile("ros2")
        .library(concat!("gazepick-sim ", env!("CARGO_PKG_VERSION")))
        .compression(Some(mcap::Compression::Zstd))
        .chunk_size(Some(8 << 20))
        .create(out)?;
    let none = BTreeMap::new();
    let mut ids = BTreeMap::new();
    for (topic, c) in &channels {
        if restamp(topic, c.messages.first().map_or(&[][..], |m| &m.1), 0).ok().flatten().is_none() {
            continue;
        }
        let schema = w.add_schema(&c.schema.0, &c.schema.1, &c.schema.2)?;
        ids.insert(topic.clone(), w.add_channel(schema, topic, &c.encoding, &none)?);
    }
    let robot = [topics::DEPTH, topics::RGB, topics::DEPTH_INFO, topics::RGB_INFO];
    let mut stats = Stretched { messages: 0, robot_frames: 0, trials: 0 };
    let write = |w: &mut mcap::Writer<W>, batch: &mut Vec<(i64, u16, Vec<u8>)>| -> Result<()> {
        batch.sort_by_key(|m| m.0);
        for (t, channel_id, data) in batch.drain(..) {
            let t = t.max(0) as u64;
            let header = mcap::records::MessageHeader { channel_id, sequence: 0, log_time: t, publish_time: t };
            w.write_to_known_channel(&header, &data)?;
        }
        Ok(())
    };
    let mut batch = Vec::new();
    if let (Some(c), Some(&id)) = (channels.get(topics::TF_STATIC), ids.get(topics::TF_STATIC)) {
        for (t, data) in &c.messages {
            batch.push((*t, id, data.clone()));
        }
    }
    let mut next_robot_ns = t0;
    let mut k = 0i64;
    while k * cycle_ns < duration_ns {
        let to = (t0 + (k + 1) * cycle_ns).min(t0 + duration_ns);
        for topic in glasses {
            let (Some(c), Some(&id)) = (channels.get(topic), ids.get(topic)) else { continue };
            for (t, data) in c.messages.iter().filter(|m| m.0 + k * cycle_ns < to) {
                if let Some(d) = restamp(topic, data, k * cycle_ns)? {
                    batch.push((t + k * cycle_ns, id, d));
                }
            }
        }
        stats.trials += 1;
        while next_robot_ns < to {
            for topic in robot {
                let (Some(c), Some(&id)) = (channels.get(topic), ids.get(topic)) else { continue };
                for (t, data) in &c.messages {
                    if let Some(d) = restamp(topic, data, next_robot_ns - t0)? {
                        batch.push((t + next_robot_ns - t0, id, d));
                    }
                }
            }
            stats.robot_frames += 1;
            next_robot_ns += period_ns;
        }
        stats.messages += batch.len() as u64;
        write(&mut w, &mut batch)?;
        k += 1;
    }
    w.finish()?;
    Ok(stats)
}
