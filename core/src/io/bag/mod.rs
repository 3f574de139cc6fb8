//! ROS 1 bags (format 2.0, `rosbag record`'s), streamed: one record, or one decompressed chunk,
//! in memory at a time, every declared size checked against the limit before it is allocated.
//!
//! A bag is `#ROSBAG V2.0\n` and records, each `header_len: u32, header, data_len: u32, data`;
//! the header is `field_len: u32, name=value` fields, `op` saying which record it is. Chunks
//! (`op` 5: `compression` none / bz2 / lz4, `size` uncompressed) hold connection records (`op` 7:
//! `conn`, `topic`; the data is the publisher's connection header with `type`, `md5sum` and
//! `message_definition`) and message records (`op` 2: `conn`, `time` as u32 seconds + u32
//! nanoseconds). Index data, chunk infos and the connection records repeated at the end are
//! skipped: reading is one pass in file order, as for MCAP, so an unindexed bag (recording cut
//! short) reads up to its last whole record.
//!
//! Each connection becomes a [`ChannelInfo`] with message encoding `ros1` and schema encoding
//! `ros1msg` (the definition is the bag's own), so the schema-driven decoder reads bags and
//! MCAP alike.

use std::collections::BTreeMap;
use std::io::Read;

use crate::io::mcapread::{ChannelInfo, Flow, Message};
use crate::{Error, Result};

/// The first bytes of a ROS 1 bag.
pub const MAGIC: &[u8] = b"#ROSBAG V2.0\n";
/// Largest record header, bytes (a few fields; a connection header's definition is in its data).
const MAX_HEADER_BYTES: usize = 1 << 20;

const OP_MESSAGE: u8 = 0x02;
#[cfg(test)]
const OP_BAG_HEADER: u8 = 0x03;
const OP_CHUNK: u8 = 0x05;
const OP_CONNECTION: u8 = 0x07;

fn bad(message: String) -> Error {
    Error::Log { topic: "-".into(), message: format!("ROS 1 bag: {message}") }
}

/// Call `f` on every message of the bag read from `source` (which starts with [`MAGIC`]) in
/// file order until it says [`Flow::Stop`]. Records and decompressed chunks longer than `limit`
/// bytes are an error, as is a message on a connection no record declared, or a bag that ends
/// inside a record.
pub fn stream_bag_messages(
    mut source: impl Read,
    limit: usize,
    mut f: impl FnMut(Message<'_>) -> Result<Flow>,
) -> Result<()> {
    let mut magic = [0u8; MAGIC.len()];
    read_exact(&mut source, &mut magic, "the magic")?;
    if magic != MAGIC {
        return Err(bad(format!("starts with {magic:02x?}, not \"#ROSBAG V2.0\\n\"")));
    }
    let mut state = Connections::default();
    let mut offset = MAGIC.len() as u64;
    while let Some(owned) = next_record(&mut source, limit, &mut offset)? {
        let record = parse_record(&owned.header, &owned.data)?;
        let flow = if record.op == OP_CHUNK {
            let records = open_chunk(&record, limit)?;
            let mut at = 0;
            let mut flow = Flow::Go;
            while at < records.len() && flow == Flow::Go {
                let (header, data) = record_in(&records, &mut at, limit)?;
                flow = state.record(&parse_record(header, data)?, &mut f)?;
            }
            flow
        } else {
            state.record(&record, &mut f)?
        };
        if flow == Flow::Stop {
            break;
        }
    }
    Ok(())
}

/// One record: its `op` and header fields, and its data.
struct Record<'a> {
    op: u8,
    fields: Vec<(&'a [u8], &'a [u8])>,
    data: &'a [u8],
}

/// A top-level record read from the stream.
struct OwnedRecord {
    header: Vec<u8>,
    data: Vec<u8>,
}

/// The next top-level record, `None` at the end of the bag (a clean end between records).
fn next_record(source: &mut impl Read, limit: usize, offset: &mut u64) -> Result<Option<OwnedRecord>> {
    let mut len = [0u8; 4];
    let got = read_some_exact(source, &mut len)?;
    if got == 0 {
        return Ok(None);
    }
    if got < 4 {
        return Err(bad(format!("ends inside the record at byte {offset}")));
    }
    let header_len = u32::from_le_bytes(len) as usize;
    if header_len > MAX_HEADER_BYTES {
        return Err(bad(format!(
            "the record at byte {offset} declares a {header_len}-byte header, more than {MAX_HEADER_BYTES}"
        )));
    }
    let mut header = vec![0u8; header_len];
    read_exact(source, &mut header, "a record header")?;
    read_exact(source, &mut len, "a record's data length")?;
    let data_len = u32::from_le_bytes(len) as usize;
    if data_len > limit {
        return Err(bad(format!(
            "the record at byte {offset} declares {data_len} data bytes, more than the {limit}-byte limit"
        )));
    }
    let mut data = Vec::new();
    source.by_ref().take(data_len as u64).read_to_end(&mut data).map_err(io)?;
    if data.len() < data_len {
        return Err(bad(format!("ends inside the record at byte {offset} ({} of {data_len} data bytes)", data.len())));
    }
    *offset += 8 + header_len as u64 + data_len as u64;
    Ok(Some(OwnedRecord { header, data }))
}

/// The header and data of the record at `records[*at..]` inside a chunk, `*at` moved past it.
fn record_in<'a>(records: &'a [u8], at: &mut usize, limit: usize) -> Result<(&'a [u8], &'a [u8])> {
    let take = |at: &mut usize, n: usize, what: &str| -> Result<&'a [u8]> {
        let end = at.checked_add(n).filter(|&e| e <= records.len()).ok_or_else(|| {
            bad(format!("a chunk's {what} of {n} bytes at offset {at} runs past its {} bytes", records.len()))
        })?;
        let s = &records[*at..end];
        *at = end;
        Ok(s)
    };
    let u32_at = |at: &mut usize, what: &str| -> Result<usize> {
        let b = take(at, 4, what)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
    };
    let header_len = u32_at(at, "header length")?;
    if header_len > MAX_HEADER_BYTES {
        return Err(bad(format!("a record in a chunk declares a {header_len}-byte header")));
    }
    let header = take(at, header_len, "record header")?;
    let data_len = u32_at(at, "data length")?;
    if data_len > limit {
        return Err(bad(format!("a record in a chunk declares {data_len} data bytes, more than {limit}")));
    }
    let data = take(at, data_len, "record data")?;
    Ok((header, data))
}

/// Header fields (`field_len: u32, name=value`) and the `op` among them.
fn parse_record<'a>(header: &'a [u8], data: &'a [u8]) -> Result<Record<'a>> {
    let fields = header_fields(header)?;
    let op = match fields.iter().find(|(k, _)| *k == b"op") {
        Some((_, [op])) => *op,
        Some((_, v)) => return Err(bad(format!("a record's op field is {} bytes, not 1", v.len()))),
        None => return Err(bad("a record header has no op field".into())),
    };
    Ok(Record { op, fields, data })
}

/// `field_len: u32, name=value` fields, every length checked.
fn header_fields(header: &[u8]) -> Result<Vec<(&[u8], &[u8])>> {
    let mut fields = Vec::new();
    let mut at = 0usize;
    while at < header.len() {
        let len = header
            .get(at..at + 4)
            .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as usize)
            .ok_or_else(|| bad(format!("a header field length at offset {at} runs past the header")))?;
        at += 4;
        let field = at.checked_add(len).and_then(|end| header.get(at..end)).ok_or_else(|| {
            bad(format!("a {len}-byte header field at offset {at} runs past the {}-byte header", header.len()))
        })?;
        at += len;
        let eq = field
            .iter()
            .position(|&b| b == b'=')
            .ok_or_else(|| bad(format!("header field {:?} has no '='", String::from_utf8_lossy(field))))?;
        fields.push((&field[..eq], &field[eq + 1..]));
    }
    Ok(fields)
}

impl<'a> Record<'a> {
    fn field(&self, name: &str) -> Result<&'a [u8]> {
        self.fields
            .iter()
            .find(|(k, _)| *k == name.as_bytes())
            .map(|(_, v)| *v)
            .ok_or_else(|| bad(format!("a record with op {:#04x} has no {name:?} field", self.op)))
    }
    fn u32(&self, name: &str) -> Result<u32> {
        match self.field(name)? {
            [a, b, c, d] => Ok(u32::from_le_bytes([*a, *b, *c, *d])),
            v => Err(bad(format!("field {name:?} is {} bytes, not 4", v.len()))),
        }
    }
    fn string(&self, name: &str) -> Result<String> {
        String::from_utf8(self.field(name)?.to_vec()).map_err(|_| bad(format!("field {name:?} is not UTF-8")))
    }
}

/// A chunk's records, decompressed, their declared size capped at `limit`.
fn open_chunk(r: &Record<'_>, limit: usize) -> Result<Vec<u8>> {
    let compression = r.string("compression")?;
    let size = r.u32("size")? as usize;
    if size > limit {
        return Err(bad(format!("a chunk declares {size} uncompressed bytes, more than the {limit}-byte limit")));
    }
    let mut out = Vec::with_capacity(size);
    let cap = size as u64 + 1;
    let got = match compression.as_str() {
        "none" => {
            out.extend_from_slice(r.data);
            Ok(out.len())
        }
        "bz2" => bzip2::read::BzDecoder::new(r.data).take(cap).read_to_end(&mut out),
        "lz4" => lz4_frame(r.data, cap, &mut out),
        other => return Err(bad(format!("chunk compression {other:?}: only none, bz2 and lz4 are read"))),
    };
    got.map_err(|e| bad(format!("a {compression} chunk does not decompress: {e}")))?;
    if out.len() != size {
        return Err(bad(format!("a {compression} chunk holds {} bytes, it declares {size}", out.len())));
    }
    Ok(out)
}

/// roslz4's chunks are LZ4 frames.
#[cfg(feature = "native")]
fn lz4_frame(data: &[u8], cap: u64, out: &mut Vec<u8>) -> std::io::Result<usize> {
    lz4::Decoder::new(data)?.take(cap).read_to_end(out)
}

#[cfg(all(feature = "pure-decode", not(feature = "native")))]
fn lz4_frame(data: &[u8], cap: u64, out: &mut Vec<u8>) -> std::io::Result<usize> {
    lz4_flex::frame::FrameDecoder::new(data).take(cap).read_to_end(out)
}

#[cfg(not(any(feature = "native", feature = "pure-decode")))]
fn lz4_frame(_data: &[u8], _cap: u64, _out: &mut Vec<u8>) -> std::io::Result<usize> {
    Err(std::io::Error::new(std::io::ErrorKind::Unsupported, "lz4 is not in this build"))
}

/// Connections declared so far, by the bag's id.
#[derive(Default)]
struct Connections {
    by_id: BTreeMap<u32, ChannelInfo>,
}

impl Connections {
    fn record(&mut self, r: &Record<'_>, f: &mut impl FnMut(Message<'_>) -> Result<Flow>) -> Result<Flow> {
        match r.op {
            OP_CONNECTION => {
                let id = r.u32("conn")?;
                let topic = r.string("topic")?;
                if self.by_id.contains_key(&id) {
                    return Ok(Flow::Go);
                }
                let conn = header_fields(r.data)?;
                let get = |name: &str| {
                    conn.iter()
                        .find(|(k, _)| *k == name.as_bytes())
                        .map(|(_, v)| String::from_utf8_lossy(v).into_owned())
                        .ok_or_else(|| {
                            bad(format!("connection {id} ({topic}) has no {name:?} in its connection header"))
                        })
                };
                let schema_name = get("type")?;
                let definition = get("message_definition")?;
                let channel_id = u16::try_from(self.by_id.len() + 1)
                    .map_err(|_| bad(format!("more than {} connections", u16::MAX - 1)))?;
                self.by_id.insert(
                    id,
                    ChannelInfo {
                        id: channel_id,
                        topic,
                        message_encoding: "ros1".into(),
                        schema_id: channel_id,
                        schema_name,
                        schema_encoding: "ros1msg".into(),
                        schema_data: definition.into_bytes(),
                    },
                );
                Ok(Flow::Go)
            }
            OP_MESSAGE => {
                let id = r.u32("conn")?;
                let time = match r.field("time")? {
                    [s0, s1, s2, s3, n0, n1, n2, n3] => {
                        let secs = u64::from(u32::from_le_bytes([*s0, *s1, *s2, *s3]));
                        let nsecs = u64::from(u32::from_le_bytes([*n0, *n1, *n2, *n3]));
                        secs * 1_000_000_000 + nsecs
                    }
                    v => return Err(bad(format!("a message's time field is {} bytes, not 8", v.len()))),
                };
                let channel = self
                    .by_id
                    .get(&id)
                    .ok_or_else(|| bad(format!("a message on connection {id}, which no connection record declares")))?;
                f(Message { channel, log_time: time, data: r.data })
            }
            // The bag header, index data, chunk infos: what a random-access reader needs.
            _ => Ok(Flow::Go),
        }
    }
}

fn io(e: std::io::Error) -> Error {
    bad(format!("reading: {e}"))
}

fn read_exact(source: &mut impl Read, buf: &mut [u8], what: &str) -> Result<()> {
    let got = read_some_exact(source, buf)?;
    if got < buf.len() {
        return Err(bad(format!("ends inside {what} ({got} of {} bytes)", buf.len())));
    }
    Ok(())
}

/// Fill `buf` as far as the source goes: its length, or fewer bytes at the end.
fn read_some_exact(source: &mut impl Read, buf: &mut [u8]) -> Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        match source.read(&mut buf[got..]) {
            Ok(0) => break,
            Ok(n) => got += n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(io(e)),
        }
    }
    Ok(got)
}

#[cfg(test)]
mod tests;
