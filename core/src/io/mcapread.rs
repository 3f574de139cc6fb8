//! Reading MCAP messages with an explicit size cap.
//!
//! `mcap::MessageStream` (0.26) does not bound the length of records inside chunks, so one flipped
//! bit in a record length can ask for petabytes (found by the damaged-file tests); its chunk
//! reader subtracts an unchecked record length from the chunk's remaining size (an overflow panic
//! with overflow checks, found by fuzzing); and its record parser reserves a string's declared
//! length before reading it (a corrupt length in a 2 KB record asked for 1.9 GB). So this reader
//! uses the crate's sans-io `LinearReader` only to frame the top-level records (with a record
//! length limit, [`MAX_RECORD_BYTES`] unless the caller gives another), opens chunks itself
//! (declared sizes capped, CRC checked), parses the schema, channel and message records with
//! bounds checks, and hands each message to a callback with its channel and schema.

use std::collections::BTreeMap;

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
    stream_messages(bytes, limit, |m| f(m).map(|()| Flow::Go))
}

/// What a message callback wants next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    /// Read on.
    Go,
    /// Stop reading (the rest of the log is not read, nor checked).
    Stop,
}

/// Call `f` on every message read from `source` in file order, until it says [`Flow::Stop`]:
/// one pass, holding one top-level record (a chunk, at most `limit` bytes, and its decompressed
/// records) at a time, so memory does not grow with the log. Chunk CRCs are checked; records
/// longer than `limit` bytes are an error, as is a message on an unknown channel or a log that
/// ends early.
pub fn stream_messages(
    mut source: impl std::io::Read,
    limit: usize,
    mut f: impl FnMut(Message<'_>) -> Result<Flow>,
) -> Result<()> {
    // The crate's reader frames the top-level records (magic, lengths, footer, data-end CRC);
    // chunks come out whole and are opened here, with their sizes and CRCs checked.
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default().with_emit_chunks(true).with_record_length_limit(limit),
    );
    let mut state = State::default();
    while let Some(event) = reader.next_event() {
        let flow = match event.map_err(|e| Error::Mcap { message: e.to_string() })? {
            LinearReadEvent::ReadRequest(n) => {
                let dst = reader.insert(n);
                let got = read_some(&mut source, dst)?;
                reader.notify_read(got);
                Flow::Go
            }
            LinearReadEvent::Record { data, opcode: OP_CHUNK } => {
                let records = open_chunk(data, limit)?;
                let mut r = Fields::new(&records, "chunk");
                let mut flow = Flow::Go;
                while r.left() > 0 && flow == Flow::Go {
                    let opcode = r.take(1)?[0];
                    let len = usize::try_from(r.u64()?).unwrap_or(usize::MAX);
                    let body = r.take(len)?;
                    flow = state.record(opcode, body, &mut f)?;
                }
                flow
            }
            LinearReadEvent::Record { data, opcode } => state.record(opcode, data, &mut f)?,
        };
        if flow == Flow::Stop {
            break;
        }
    }
    Ok(())
}

/// Fill as much of `dst` as the source gives in one read (0 at its end), retrying interrupts.
fn read_some(source: &mut impl std::io::Read, dst: &mut [u8]) -> Result<usize> {
    loop {
        match source.read(dst) {
            Ok(n) => return Ok(n),
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(Error::Mcap { message: format!("reading the log: {e}") }),
        }
    }
}

/// `zstd` or `lz4` (frame format) in pure Rust (the browser build), at most `size + 1` bytes out
/// (one more than declared shows a lying chunk without decoding a bomb).
#[cfg(feature = "pure-decode")]
// With `native` too the C decoders win; this stays for the test that checks the two agree.
#[cfg_attr(feature = "native", allow(dead_code))]
fn decompress_pure(compression: &str, compressed: &[u8], size: usize) -> std::io::Result<Vec<u8>> {
    use std::io::Read;
    let mut out = Vec::with_capacity(size);
    let cap = size as u64 + 1;
    match compression {
        "zstd" => ruzstd::decoding::StreamingDecoder::new(compressed)
            .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, e.to_string()))?
            .take(cap)
            .read_to_end(&mut out)?,
        "lz4" => lz4_flex::frame::FrameDecoder::new(compressed).take(cap).read_to_end(&mut out)?,
        other => {
            return Err(std::io::Error::new(std::io::ErrorKind::Unsupported, format!("compression {other:?}")));
        }
    };
    Ok(out)
}

/// A chunk's records, decompressed (`""`, and with the `native` or `pure-decode` feature `zstd`
/// and `lz4`), with the declared sizes capped at `limit` and the CRC checked.
fn open_chunk(data: &[u8], limit: usize) -> Result<Vec<u8>> {
    let bad = |message: String| Error::Log { topic: "-".into(), message: format!("MCAP chunk: {message}") };
    let mut r = Fields::new(data, "chunk");
    let _start = r.u64()?;
    let _end = r.u64()?;
    let size = r.u64()?;
    let crc = r.u32()?;
    let compression = r.string()?;
    let len = usize::try_from(r.u64()?).unwrap_or(usize::MAX);
    let compressed = r.take(len)?;
    let size = usize::try_from(size)
        .ok()
        .filter(|&s| s <= limit)
        .ok_or_else(|| bad(format!("declares {size} uncompressed bytes, more than the {limit}-byte limit")))?;
    let records = match compression.as_str() {
        "" => compressed.to_vec(),
        #[cfg(feature = "native")]
        "zstd" => zstd::bulk::decompress(compressed, size).map_err(|e| bad(format!("zstd: {e}")))?,
        #[cfg(feature = "native")]
        "lz4" => {
            use std::io::Read;
            let mut out = Vec::with_capacity(size);
            lz4::Decoder::new(compressed)
                .and_then(|d| d.take(size as u64 + 1).read_to_end(&mut out))
                .map_err(|e| bad(format!("lz4: {e}")))?;
            out
        }
        #[cfg(all(feature = "pure-decode", not(feature = "native")))]
        "zstd" | "lz4" => {
            decompress_pure(&compression, compressed, size).map_err(|e| bad(format!("{compression}: {e}")))?
        }
        other => return Err(bad(format!("compression {other:?} is not supported in this build"))),
    };
    if records.len() != size {
        return Err(bad(format!("{} bytes after decompression, the chunk declares {size}", records.len())));
    }
    if crc != 0 {
        let calculated = crc32fast::hash(&records);
        if calculated != crc {
            return Err(Error::BadChunkCrc { saved: crc, calculated });
        }
    }
    Ok(records)
}

/// Schemas and channels seen so far.
#[derive(Default)]
struct State {
    schemas: BTreeMap<u16, (String, String, Vec<u8>)>,
    channels: BTreeMap<u16, ChannelInfo>,
}

impl State {
    /// Only the three record kinds a reader needs, parsed here with bounds checks: mcap's binrw
    /// parser reserves a string's declared length before reading it, so a corrupt length inside
    /// a small record asked for gigabytes (found by fuzzing).
    fn record(&mut self, opcode: u8, data: &[u8], f: &mut impl FnMut(Message<'_>) -> Result<Flow>) -> Result<Flow> {
        match opcode {
            OP_SCHEMA => {
                let mut r = Fields::new(data, "schema");
                let id = r.u16()?;
                let name = r.string()?;
                let encoding = r.string()?;
                let text = r.bytes()?.to_vec();
                self.schemas.insert(id, (name, encoding, text));
            }
            OP_CHANNEL => {
                let mut r = Fields::new(data, "channel");
                let id = r.u16()?;
                let schema_id = r.u16()?;
                let topic = r.string()?;
                let message_encoding = r.string()?;
                let (name, enc, text) = self.schemas.get(&schema_id).cloned().unwrap_or_default();
                self.channels.insert(
                    id,
                    ChannelInfo {
                        id,
                        topic,
                        message_encoding,
                        schema_id,
                        schema_name: name,
                        schema_encoding: enc,
                        schema_data: text,
                    },
                );
            }
            OP_MESSAGE => {
                let mut r = Fields::new(data, "message");
                let channel_id = r.u16()?;
                let _sequence = r.u32()?;
                let log_time = r.u64()?;
                let _publish_time = r.u64()?;
                let payload = r.rest();
                let channel = self.channels.get(&channel_id).ok_or_else(|| Error::Log {
                    topic: "-".into(),
                    message: format!("message on channel {channel_id} which no channel record declares"),
                })?;
                return f(Message { channel, log_time, data: payload });
            }
            _ => {}
        }
        Ok(Flow::Go)
    }
}

const OP_SCHEMA: u8 = 0x03;
const OP_CHANNEL: u8 = 0x04;
const OP_MESSAGE: u8 = 0x05;
const OP_CHUNK: u8 = 0x06;

/// Little-endian fields of one MCAP record, every length checked against the record.
struct Fields<'a> {
    buf: &'a [u8],
    pos: usize,
    what: &'static str,
}

impl<'a> Fields<'a> {
    fn new(buf: &'a [u8], what: &'static str) -> Self {
        Self { buf, pos: 0, what }
    }
    fn take(&mut self, n: usize) -> Result<&'a [u8]> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.buf.len()).ok_or_else(|| Error::Log {
            topic: "-".into(),
            message: format!(
                "MCAP {} record: a field of {n} bytes at offset {} runs past the record's {} bytes",
                self.what,
                self.pos,
                self.buf.len()
            ),
        })?;
        let s = self.buf.get(self.pos..end).unwrap_or(&[]);
        self.pos = end;
        Ok(s)
    }
    fn u16(&mut self) -> Result<u16> {
        let b = self.take(2)?;
        Ok(u16::from_le_bytes([b[0], b[1]]))
    }
    fn u32(&mut self) -> Result<u32> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn u64(&mut self) -> Result<u64> {
        let b = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }
    fn bytes(&mut self) -> Result<&'a [u8]> {
        let n = self.u32()? as usize;
        self.take(n)
    }
    fn string(&mut self) -> Result<String> {
        let b = self.bytes()?;
        String::from_utf8(b.to_vec()).map_err(|_| Error::Log {
            topic: "-".into(),
            message: format!("MCAP {} record: a string is not UTF-8", self.what),
        })
    }
    fn left(&self) -> usize {
        self.buf.len().saturating_sub(self.pos)
    }
    fn rest(&mut self) -> &'a [u8] {
        let s = self.buf.get(self.pos..).unwrap_or(&[]);
        self.pos = self.buf.len();
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A record: opcode, u64 length, body.
    fn record(op: u8, body: &[u8]) -> Vec<u8> {
        let mut r = vec![op];
        r.extend((body.len() as u64).to_le_bytes());
        r.extend(body);
        r
    }

    #[test]
    fn a_lying_string_length_is_an_error_not_an_allocation() {
        let mut file = b"\x89MCAP0\r\n".to_vec();
        // Header: profile "", library "".
        file.extend(record(0x01, &[0, 0, 0, 0, 0, 0, 0, 0]));
        // Schema id 1 whose name claims 1.9 GB inside a 20-byte record.
        let mut schema = 1u16.to_le_bytes().to_vec();
        schema.extend(1_946_183_665u32.to_le_bytes());
        schema.extend(b"abcdefghijklmn");
        file.extend(record(OP_SCHEMA, &schema));
        let err = for_each_message(&file, MAX_RECORD_BYTES, |_| Ok(())).expect_err("lying length").to_string();
        assert!(err.contains("schema record") && err.contains("runs past"), "{err}");
    }

    #[test]
    fn a_chunk_record_longer_than_its_chunk_is_an_error() {
        let mut inner = vec![OP_MESSAGE];
        inner.extend(1_000u64.to_le_bytes());
        inner.extend([0u8; 10]);
        let mut chunk = Vec::new();
        for v in [0u64, 0, inner.len() as u64] {
            chunk.extend(v.to_le_bytes());
        }
        chunk.extend(0u32.to_le_bytes());
        chunk.extend(0u32.to_le_bytes()); // compression ""
        chunk.extend((inner.len() as u64).to_le_bytes());
        chunk.extend(&inner);
        let mut file = b"\x89MCAP0\r\n".to_vec();
        file.extend(record(0x01, &[0, 0, 0, 0, 0, 0, 0, 0]));
        file.extend(record(OP_CHUNK, &chunk));
        let err = for_each_message(&file, MAX_RECORD_BYTES, |_| Ok(())).expect_err("overlong record").to_string();
        assert!(err.contains("chunk record") && err.contains("runs past"), "{err}");
        // A chunk declaring more uncompressed bytes than the limit is refused before decoding.
        let err = for_each_message(&file, 4, |_| Ok(())).expect_err("limit").to_string();
        assert!(err.contains("limit") || err.contains("too large") || err.contains("Too"), "{err}");
    }

    #[test]
    fn messages_come_with_their_channel() {
        let mut file = b"\x89MCAP0\r\n".to_vec();
        file.extend(record(0x01, &[0, 0, 0, 0, 0, 0, 0, 0]));
        let mut schema = 7u16.to_le_bytes().to_vec();
        for s in [&b"pkg/T"[..], b"ros2msg", b"int32 x"] {
            schema.extend((s.len() as u32).to_le_bytes());
            schema.extend(s);
        }
        file.extend(record(OP_SCHEMA, &schema));
        let mut ch = 3u16.to_le_bytes().to_vec();
        ch.extend(7u16.to_le_bytes());
        for s in [&b"/t"[..], b"cdr"] {
            ch.extend((s.len() as u32).to_le_bytes());
            ch.extend(s);
        }
        ch.extend(0u32.to_le_bytes());
        file.extend(record(OP_CHANNEL, &ch));
        let mut msg = 3u16.to_le_bytes().to_vec();
        msg.extend(0u32.to_le_bytes());
        msg.extend(42u64.to_le_bytes());
        msg.extend(42u64.to_le_bytes());
        msg.extend([9, 9]);
        file.extend(record(OP_MESSAGE, &msg));
        file.extend(record(0x0f, &0u32.to_le_bytes()));
        // Footer: summary start, summary offset start, summary crc.
        file.extend(record(0x02, &[0; 20]));
        file.extend(b"\x89MCAP0\r\n");
        let mut seen = Vec::new();
        for_each_message(&file, MAX_RECORD_BYTES, |m| {
            seen.push((m.channel.topic.clone(), m.channel.schema_name.clone(), m.log_time, m.data.to_vec()));
            Ok(())
        })
        .expect("read");
        assert_eq!(seen, [("/t".to_string(), "pkg/T".to_string(), 42, vec![9, 9])]);
        // Cut before the end: an error.
        assert!(for_each_message(&file[..file.len() - 9], MAX_RECORD_BYTES, |_| Ok(())).is_err());
    }

    /// The browser's pure-Rust decoders read what the C libraries (the `mcap` crate's writers)
    /// compress, and refuse a chunk that decompresses to more than it declares.
    #[cfg(all(feature = "pure-decode", feature = "native"))]
    #[test]
    fn pure_rust_decoders_read_what_the_c_libraries_wrote() {
        use std::io::Write;
        let data: Vec<u8> = (0..200_000u32).flat_map(|i| (i % 251 + i / 1000).to_le_bytes()).collect();
        let z = zstd::bulk::compress(&data, 3).expect("zstd");
        assert_eq!(decompress_pure("zstd", &z, data.len()).expect("ruzstd"), data);
        let mut enc = lz4::EncoderBuilder::new().build(Vec::new()).expect("lz4");
        enc.write_all(&data).expect("lz4 write");
        let (l, r) = enc.finish();
        r.expect("lz4 finish");
        assert_eq!(decompress_pure("lz4", &l, data.len()).expect("lz4_flex"), data);
        // Declared one byte short: one byte more than declared comes out, so the size check fires.
        assert_eq!(decompress_pure("zstd", &z, data.len() - 10).expect("capped").len(), data.len() - 9);
        assert!(decompress_pure("zstd", &z[..z.len() / 2], data.len()).is_err());
        assert!(decompress_pure("brotli", &z, 10).is_err());
    }
}
