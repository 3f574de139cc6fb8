//! rosbag2's sqlite3 storage (`.db3`, the default before Jazzy), streamed in timestamp order.
//!
//! The tables read: `topics (id, name, type, serialization_format, ...)`, `messages (id,
//! topic_id, timestamp, data)` and, where the bag has it (rosbag2 schema 4, Iron on),
//! `message_definitions (topic_type, encoding, encoded_message_definition)`. A Humble bag carries
//! no definitions: its types are decoded with the definitions we ship for the messages the
//! pipeline reads ([`shipped_definition`]); a topic of another type is listed with its type and
//! no schema, so asking for it says which type is unknown. Messages come `ORDER BY timestamp`
//! (rosbag2 indexes the column), one row in memory at a time; a blob longer than the limit is an
//! error before its bytes are fetched.

use std::collections::BTreeMap;
use std::path::Path;

use rusqlite::{Connection, OpenFlags};

use crate::io::mcapread::{ChannelInfo, Flow, Message};
use crate::{Error, Result};

/// The first bytes of an sqlite3 database.
pub const MAGIC: &[u8] = b"SQLite format 3\0";

fn bad(path: &Path, message: String) -> Error {
    Error::Log { topic: "-".into(), message: format!("rosbag2 sqlite3 file {}: {message}", path.display()) }
}

pub use crate::io::ros2::shipped_definition;

/// Call `f` on every message of the rosbag2 sqlite3 file at `path` in timestamp order, until it
/// says [`Flow::Stop`]. Messages longer than `limit` bytes, on a topic the `topics` table does not
/// list, or a file that is not a rosbag2 database are errors naming the file and the value.
pub fn stream_db3_messages(path: &Path, limit: usize, mut f: impl FnMut(Message<'_>) -> Result<Flow>) -> Result<()> {
    let sql = |e: rusqlite::Error| bad(path, e.to_string());
    let db = Connection::open_with_flags(path, OpenFlags::SQLITE_OPEN_READ_ONLY | OpenFlags::SQLITE_OPEN_NO_MUTEX)
        .map_err(sql)?;
    let channels = topics(&db, path)?;
    let limit_sql = i64::try_from(limit).unwrap_or(i64::MAX);
    let mut rows = db
        .prepare(
            "SELECT topic_id, timestamp, length(data), CASE WHEN length(data) <= ?1 THEN data END FROM messages ORDER BY timestamp, id",
        )
        .map_err(sql)?;
    let mut rows = rows.query([limit_sql]).map_err(sql)?;
    while let Some(row) = rows.next().map_err(sql)? {
        let topic_id: i64 = row.get(0).map_err(sql)?;
        let stamp: i64 = row.get(1).map_err(sql)?;
        let len: i64 = row.get(2).map_err(sql)?;
        let channel = channels.get(&topic_id).ok_or_else(|| {
            bad(path, format!("a message on topic_id {topic_id}, which the topics table does not list"))
        })?;
        let data = match row.get_ref(3).map_err(sql)? {
            rusqlite::types::ValueRef::Blob(b) => b,
            rusqlite::types::ValueRef::Null if len > limit_sql => {
                return Err(bad(
                    path,
                    format!("a message on {} is {len} bytes, more than the {limit}-byte limit", channel.topic),
                ))
            }
            other => {
                return Err(bad(
                    path,
                    format!("a message on {} holds {:?}, not a blob", channel.topic, other.data_type()),
                ))
            }
        };
        let log_time = u64::try_from(stamp).map_err(|_| bad(path, format!("a message's timestamp is {stamp}")))?;
        if f(Message { channel, log_time, data })? == Flow::Stop {
            break;
        }
    }
    Ok(())
}

/// The `topics` table as channels, with each type's definition from the file's
/// `message_definitions` (when it has one, in `ros2msg`) or the shipped one.
fn topics(db: &Connection, path: &Path) -> Result<BTreeMap<i64, ChannelInfo>> {
    let sql = |e: rusqlite::Error| bad(path, e.to_string());
    let has_table = |name: &str| -> Result<bool> {
        db.query_row("SELECT count(*) FROM sqlite_master WHERE type = 'table' AND name = ?1", [name], |r| {
            r.get::<_, i64>(0)
        })
        .map(|n| n > 0)
        .map_err(sql)
    };
    if !has_table("topics")? || !has_table("messages")? {
        return Err(bad(path, "an sqlite3 database without rosbag2's topics and messages tables".into()));
    }
    let mut definitions = BTreeMap::new();
    if has_table("message_definitions")? {
        let mut q = db
            .prepare("SELECT topic_type, encoding, encoded_message_definition FROM message_definitions")
            .map_err(sql)?;
        let mut rows = q.query([]).map_err(sql)?;
        while let Some(r) = rows.next().map_err(sql)? {
            let (ty, encoding, text): (String, String, String) =
                (r.get(0).map_err(sql)?, r.get(1).map_err(sql)?, r.get(2).map_err(sql)?);
            // rosbag2 writes encoding "unknown" with no text where it had no definition.
            if encoding == "ros2msg" && !text.trim().is_empty() {
                definitions.insert(ty, text);
            }
        }
    }
    let mut q = db.prepare("SELECT id, name, type, serialization_format FROM topics ORDER BY id").map_err(sql)?;
    let mut rows = q.query([]).map_err(sql)?;
    let mut out = BTreeMap::new();
    while let Some(r) = rows.next().map_err(sql)? {
        let (id, topic, ty, format): (i64, String, String, String) =
            (r.get(0).map_err(sql)?, r.get(1).map_err(sql)?, r.get(2).map_err(sql)?, r.get(3).map_err(sql)?);
        let channel_id =
            u16::try_from(out.len() + 1).map_err(|_| bad(path, format!("more than {} topics", u16::MAX - 1)))?;
        let text = definitions.get(&ty).cloned().or_else(|| shipped_definition(&ty));
        let (schema_id, schema_encoding) = if text.is_some() { (channel_id, "ros2msg") } else { (0, "") };
        out.insert(
            id,
            ChannelInfo {
                id: channel_id,
                topic,
                message_encoding: format,
                schema_id,
                schema_name: ty,
                schema_encoding: schema_encoding.into(),
                schema_data: text.unwrap_or_default().into_bytes(),
            },
        );
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A Humble-layout bag (no message_definitions) with one gaze topic and one unknown type.
    fn humble(path: &Path, rows: &[(i64, i64, Vec<u8>)]) {
        let db = Connection::open(path).expect("db");
        db.execute_batch(
            "CREATE TABLE topics(id INTEGER PRIMARY KEY, name TEXT NOT NULL, type TEXT NOT NULL, serialization_format TEXT NOT NULL, offered_qos_profiles TEXT NOT NULL);
             CREATE TABLE messages(id INTEGER PRIMARY KEY, topic_id INTEGER NOT NULL, timestamp INTEGER NOT NULL, data BLOB NOT NULL);
             CREATE INDEX timestamp_idx ON messages (timestamp ASC);
             INSERT INTO topics VALUES (1, '/gaze', 'gazepick_msgs/msg/Gaze', 'cdr', '');
             INSERT INTO topics VALUES (2, '/rosout', 'rcl_interfaces/msg/Log', 'cdr', '');",
        )
        .expect("schema");
        for (topic, stamp, data) in rows {
            db.execute("INSERT INTO messages (topic_id, timestamp, data) VALUES (?1, ?2, ?3)", (topic, stamp, data))
                .expect("row");
        }
    }

    #[test]
    fn a_humble_bag_streams_in_timestamp_order_with_shipped_definitions() {
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("b.db3");
        humble(&path, &[(1, 30, vec![1]), (2, 10, vec![2, 2]), (1, 20, vec![3, 3, 3])]);
        let mut seen = Vec::new();
        stream_db3_messages(&path, 1 << 20, |m| {
            seen.push((
                m.channel.topic.clone(),
                m.log_time,
                m.data.len(),
                m.channel.schema_id,
                m.channel.schema_data.len(),
            ));
            Ok(Flow::Go)
        })
        .expect("read");
        let gaze_def = shipped_definition("gazepick_msgs/msg/Gaze").expect("shipped").len();
        assert_eq!(
            seen,
            vec![
                ("/rosout".into(), 10, 2, 0, 0),
                ("/gaze".into(), 20, 3, 1, gaze_def),
                ("/gaze".into(), 30, 1, 1, gaze_def)
            ]
        );
        // A blob over the limit is refused before it is fetched; the message names topic and size.
        let e = stream_db3_messages(&path, 2, |_| Ok(Flow::Go)).expect_err("over").to_string();
        assert!(e.contains("/gaze") && e.contains("3 bytes") && e.contains("b.db3"), "{e}");
        // Stop stops.
        let mut n = 0;
        stream_db3_messages(&path, 1 << 20, |_| {
            n += 1;
            Ok(Flow::Stop)
        })
        .expect("stop");
        assert_eq!(n, 1);
    }

    #[test]
    fn what_is_not_a_rosbag2_database_is_named() {
        let dir = tempfile::tempdir().expect("tmp");
        let path = dir.path().join("other.db3");
        Connection::open(&path).expect("db").execute_batch("CREATE TABLE t(x);").expect("t");
        let e = stream_db3_messages(&path, 1 << 20, |_| Ok(Flow::Go)).expect_err("no tables").to_string();
        assert!(e.contains("other.db3") && e.contains("topics and messages"), "{e}");
        let orphan = dir.path().join("orphan.db3");
        humble(&orphan, &[(7, 1, vec![0])]);
        let e = stream_db3_messages(&orphan, 1 << 20, |_| Ok(Flow::Go)).expect_err("orphan").to_string();
        assert!(e.contains("topic_id 7"), "{e}");
    }
}
