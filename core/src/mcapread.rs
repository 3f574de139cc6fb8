//! Reading MCAP messages with an explicit size cap.
//!
//! `mcap::MessageStream` does not bound the length of records inside chunks, so one flipped bit
//! in a record length can ask for petabytes (found by the damaged-file tests). This reader drives
//! the crate's sans-io `LinearReader` with chunk CRC validation and a record length limit
//! ([`MAX_RECORD_BYTES`] unless the caller gives another), and hands each message to a callback
//! with its channel and schema.

use std::collections::BTreeMap;

use mcap::records::Record;
use mcap::sans_io::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::{Error, Result};

/// Largest record (message, schema, chunk record) read, bytes: a 4K 32-bit depth image is 33 MB.
pub const MAX_RECORD_BYTES: usize = 256 << 20;

/// A channel with its schema.
#[derive(Debug, Clone, Default)]
pub struct ChannelInfo {
    /// Channel id.
    pub id: u16,
    /// Topic.
    pub topic: String,
    /// Message encoding (`cdr`, `ros1`, `json`).
    pub message_encoding: String,
    /// Schema id (0: none).
    pub schema_id: u16,
    /// Schema name (`sensor_msgs/msg/Image`).
    pub schema_name: String,
    /// Schema encoding (`ros2msg`, `ros1msg`, `jsonschema`).
    pub schema_encoding: String,
    /// Schema text.
    pub schema_data: Vec<u8>,
}

/// One message.
#[derive(Debug)]
pub struct Message<'a> {
    /// Its channel.
    pub channel: &'a ChannelInfo,
    /// Log time, ns.
    pub log_time: u64,
    /// Payload.
    pub data: &'a [u8],
}

/// Call `f` on every message of `bytes` in file order. Chunk CRCs are checked; records longer
/// than `limit` bytes are an error. A message on an unknown channel is an error.
pub fn for_each_message(bytes: &[u8], limit: usize, mut f: impl FnMut(Message<'_>) -> Result<()>) -> Result<()> {
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default().with_validate_chunk_crcs(true).with_record_length_limit(limit),
    );
    let mut schemas: BTreeMap<u16, (String, String, Vec<u8>)> = BTreeMap::new();
    let mut channels: BTreeMap<u16, ChannelInfo> = BTreeMap::new();
    let mut pos = 0usize;
    while let Some(event) = reader.next_event() {
        match event? {
            LinearReadEvent::ReadRequest(n) => {
                let n = n.min(bytes.len() - pos);
                let dst = reader.insert(n);
                dst.copy_from_slice(bytes.get(pos..pos + n).unwrap_or(&[]));
                reader.notify_read(n);
                pos += n;
                if n == 0 {
                    // The reader wants more than there is: its next event reports the truncation.
                    continue;
                }
            }
            LinearReadEvent::Record { data, opcode } => match mcap::parse_record(opcode, data)? {
                Record::Schema { header, data } => {
                    schemas.insert(header.id, (header.name, header.encoding, data.into_owned()));
                }
                Record::Channel(c) => {
                    let (name, enc, text) = schemas.get(&c.schema_id).cloned().unwrap_or_default();
                    channels.insert(
                        c.id,
                        ChannelInfo {
                            id: c.id,
                            topic: c.topic,
                            message_encoding: c.message_encoding,
                            schema_id: c.schema_id,
                            schema_name: name,
                            schema_encoding: enc,
                            schema_data: text,
                        },
                    );
                }
                Record::Message { header, data } => {
                    let channel = channels.get(&header.channel_id).ok_or_else(|| Error::Log {
                        topic: "-".into(),
                        message: format!("message on channel {} which no channel record declares", header.channel_id),
                    })?;
                    f(Message { channel, log_time: header.log_time, data: &data })?;
                }
                _ => {}
            },
        }
    }
    Ok(())
}
