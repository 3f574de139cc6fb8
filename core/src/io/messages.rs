//! Messages from whichever container a log comes in: MCAP ([`crate::io::mcapread`]), a ROS 1
//! bag ([`crate::io::bag`]) or, natively, rosbag2's sqlite3 storage ([`crate::io::db3`]: a `.db3`
//! file or a rosbag2 folder with its `metadata.yaml`). The container is told by its first bytes,
//! never by the file name; every reader streams, so memory does not grow with the log.

use std::io::Read;

pub use crate::io::mcapread::{ChannelInfo, Flow, Message, MAX_RECORD_BYTES};
use crate::{Error, Result};

/// A log's container.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Container {
    /// MCAP.
    Mcap,
    /// ROS 1 bag, format 2.0.
    Bag,
    /// An sqlite3 database (rosbag2's `.db3`).
    Db3,
}

/// How many first bytes [`Container::sniff`] looks at.
pub const SNIFF_BYTES: usize = 16;

const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";

impl Container {
    /// The container whose magic `head` starts with (`head`: a file's first [`SNIFF_BYTES`]).
    pub fn sniff(head: &[u8]) -> Option<Self> {
        if head.starts_with(MCAP_MAGIC) {
            Some(Self::Mcap)
        } else if head.starts_with(crate::io::bag::MAGIC) {
            Some(Self::Bag)
        } else if head.starts_with(b"SQLite format 3\0") {
            Some(Self::Db3)
        } else {
            None
        }
    }

    /// Its name in messages.
    pub fn name(self) -> &'static str {
        match self {
            Self::Mcap => "MCAP",
            Self::Bag => "ROS 1 bag",
            Self::Db3 => "rosbag2 sqlite3 (.db3)",
        }
    }
}

/// What the readers say of bytes that are no log.
pub fn not_a_log(head: &[u8]) -> String {
    format!(
        "not a log: it starts with {:02x?}; MCAP starts with 89 4d 43 41 50 30 0d 0a, a ROS 1 bag with \"#ROSBAG V2.0\", a rosbag2 .db3 with \"SQLite format 3\"",
        &head[..head.len().min(SNIFF_BYTES)]
    )
}

/// Something messages can be streamed from: any [`Read`] holding an MCAP log or a ROS 1 bag
/// (told by its first bytes), or a rosbag2 sqlite3 bag by its path ([`crate::io::db3::Db3Log`]).
pub trait MessageSource {
    /// Call `f` on every message in order until it says [`Flow::Stop`]; records longer than
    /// `limit` bytes are an error.
    fn stream_into(self, limit: usize, f: &mut dyn FnMut(Message<'_>) -> Result<Flow>) -> Result<()>;
}

impl<R: Read> MessageSource for R {
    fn stream_into(mut self, limit: usize, f: &mut dyn FnMut(Message<'_>) -> Result<Flow>) -> Result<()> {
        let mut head = [0u8; SNIFF_BYTES];
        let mut got = 0;
        while got < head.len() {
            match self.read(&mut head[got..]) {
                Ok(0) => break,
                Ok(n) => got += n,
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(Error::Log { topic: "-".into(), message: format!("reading the log: {e}") }),
            }
        }
        let head = &head[..got];
        let whole = std::io::Cursor::new(head.to_vec()).chain(self);
        match Container::sniff(head) {
            Some(Container::Mcap) => crate::io::mcapread::stream_messages(whole, limit, f),
            Some(Container::Bag) => crate::io::bag::stream_bag_messages(whole, limit, f),
            Some(Container::Db3) => Err(Error::Log {
                topic: "-".into(),
                message: "a rosbag2 .db3 (sqlite3) is read from its file, not from a stream or bytes".into(),
            }),
            None => Err(Error::Log { topic: "-".into(), message: not_a_log(head) }),
        }
    }
}

/// Call `f` on every message of `source` in order until it says [`Flow::Stop`] (see
/// [`MessageSource`]); records longer than `limit` bytes are an error.
pub fn stream_messages(
    source: impl MessageSource,
    limit: usize,
    mut f: impl FnMut(Message<'_>) -> Result<Flow>,
) -> Result<()> {
    source.stream_into(limit, &mut f)
}

/// Call `f` on every message of the log in `bytes` (MCAP or a ROS 1 bag).
pub fn for_each_message(bytes: &[u8], limit: usize, mut f: impl FnMut(Message<'_>) -> Result<()>) -> Result<()> {
    stream_messages(bytes, limit, |m| f(m).map(|()| Flow::Go))
}

/// A log the user named, opened for streaming: one MCAP or ROS 1 bag file, or the files of a
/// rosbag2 bag (a `.db3` file, or a rosbag2 folder: its `metadata.yaml`'s files, sqlite3 or MCAP).
#[cfg(feature = "native")]
pub struct LogFile {
    container: Container,
    parts: Vec<std::path::PathBuf>,
    /// The first part, opened and its magic checked (an MCAP or bag file).
    first: Option<Box<dyn Read>>,
}

#[cfg(feature = "native")]
impl std::fmt::Debug for LogFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LogFile").field("container", &self.container).field("parts", &self.parts).finish()
    }
}

#[cfg(feature = "native")]
impl LogFile {
    /// The container.
    pub fn container(&self) -> Container {
        self.container
    }

    /// The files read, in order.
    pub fn parts(&self) -> &[std::path::PathBuf] {
        &self.parts
    }
}

/// Open the log at `path` for streaming: an MCAP or ROS 1 bag file (a pipe too), a rosbag2
/// `.db3`, or a rosbag2 folder. Told by the first bytes (a folder by its `metadata.yaml`, or
/// else its `.db3` / `.mcap` files in name order), so a text file or `/dev/zero` named as a log
/// is refused at once, naming the path and what it starts with.
#[cfg(feature = "native")]
pub fn open_log(path: &std::path::Path) -> Result<LogFile> {
    let meta = std::fs::metadata(path).map_err(|e| crate::base::file::io_error(path, e))?;
    if meta.is_dir() {
        let parts = rosbag2_parts(path)?;
        let first = parts.first().cloned().unwrap_or_default();
        let (container, _) = sniff_file(&first)?;
        if parts.len() > 1 && container == Container::Bag {
            return Err(Error::LogFile {
                path: path.display().to_string(),
                message: "a folder of ROS 1 bags; name one".into(),
            });
        }
        return Ok(LogFile { container, parts, first: None });
    }
    let (container, reader) = sniff_file(path)?;
    let first = (container != Container::Db3).then_some(reader);
    Ok(LogFile { container, parts: vec![path.to_path_buf()], first })
}

/// The container of the file at `path` and the file, buffered, positioned at its start.
#[cfg(feature = "native")]
fn sniff_file(path: &std::path::Path) -> Result<(Container, Box<dyn Read>)> {
    use crate::base::file::io_error;
    let file = std::fs::File::open(path).map_err(|e| io_error(path, e))?;
    let mut file = std::io::BufReader::with_capacity(1 << 20, file);
    let mut head = Vec::new();
    (&mut file).take(SNIFF_BYTES as u64).read_to_end(&mut head).map_err(|e| io_error(path, e))?;
    let container = Container::sniff(&head)
        .ok_or_else(|| Error::LogFile { path: path.display().to_string(), message: not_a_log(&head) })?;
    Ok((container, Box::new(std::io::Cursor::new(head).chain(file))))
}

/// Whether `dir` holds a rosbag2 bag: its `metadata.yaml`, or `.db3` files.
#[cfg(feature = "native")]
pub fn is_rosbag2_folder(dir: &std::path::Path) -> bool {
    dir.join("metadata.yaml").is_file()
        || std::fs::read_dir(dir)
            .map(|d| d.filter_map(|e| e.ok()).any(|e| e.path().extension().is_some_and(|x| x == "db3")))
            .unwrap_or(false)
}

/// The storage files of the rosbag2 folder `dir`, in order: `metadata.yaml`'s
/// `relative_file_paths`, or without it the folder's `.db3` (else `.mcap`) files by name.
#[cfg(feature = "native")]
fn rosbag2_parts(dir: &std::path::Path) -> Result<Vec<std::path::PathBuf>> {
    let metadata = dir.join("metadata.yaml");
    let mut parts = Vec::new();
    if metadata.is_file() {
        let text =
            crate::base::file::read_text_capped(&metadata, crate::base::file::MAX_TEXT_BYTES, "rosbag2 metadata")?;
        let mut in_list = false;
        for line in text.lines() {
            let t = line.trim();
            if let Some(rest) = t.strip_prefix("relative_file_paths:") {
                in_list = true;
                // A flow list on the same line: [a.db3, b.db3].
                let flow = rest.trim().trim_start_matches('[').trim_end_matches(']');
                parts.extend(flow.split(',').map(unquote).filter(|s| !s.is_empty()).map(|s| dir.join(s)));
            } else if in_list {
                match t.strip_prefix("- ") {
                    Some(name) => parts.push(dir.join(unquote(name))),
                    None if t.is_empty() => {}
                    None => in_list = false,
                }
            }
        }
        if parts.is_empty() {
            return Err(Error::LogFile {
                path: metadata.display().to_string(),
                message: "no relative_file_paths listed".into(),
            });
        }
        for p in &parts {
            if !p.is_file() {
                return Err(Error::LogFile {
                    path: metadata.display().to_string(),
                    message: format!("lists {}, which is not there", p.display()),
                });
            }
        }
        return Ok(parts);
    }
    let entries = std::fs::read_dir(dir).map_err(|e| crate::base::file::io_error(dir, e))?;
    let mut names: Vec<std::path::PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
    names.sort();
    for ext in ["db3", "mcap"] {
        parts = names.iter().filter(|p| p.extension().is_some_and(|e| e == ext)).cloned().collect();
        if !parts.is_empty() {
            return Ok(parts);
        }
    }
    Err(Error::LogFile {
        path: dir.display().to_string(),
        message: "a folder, but no rosbag2 bag in it (no metadata.yaml, .db3 or .mcap file)".into(),
    })
}

#[cfg(feature = "native")]
fn unquote(s: &str) -> &str {
    s.trim().trim_matches(|c| c == '\'' || c == '"')
}

#[cfg(feature = "native")]
impl MessageSource for LogFile {
    fn stream_into(self, limit: usize, f: &mut dyn FnMut(Message<'_>) -> Result<Flow>) -> Result<()> {
        let LogFile { container, parts, first } = self;
        if parts.len() == 1 {
            return match (container, first) {
                (Container::Db3, _) => crate::io::db3::stream_db3_messages(&parts[0], limit, f),
                (_, Some(reader)) => reader.stream_into(limit, f),
                (_, None) => sniff_file(&parts[0])?.1.stream_into(limit, f),
            };
        }
        // Split bags: each file numbers its own channels, so one channel per distinct topic and
        // schema across the files, renumbered.
        let mut global: Vec<ChannelInfo> = Vec::new();
        let mut stopped = false;
        for part in &parts {
            // This part's channel ids -> the global channels (looked up once per channel, not
            // per message).
            let mut local: std::collections::BTreeMap<u16, usize> = std::collections::BTreeMap::new();
            let mut each = |m: Message<'_>| -> Result<Flow> {
                let c = m.channel;
                let at = match local.get(&c.id) {
                    Some(&i) => i,
                    None => {
                        let same = |g: &ChannelInfo| {
                            g.topic == c.topic
                                && g.schema_name == c.schema_name
                                && g.schema_data == c.schema_data
                                && g.message_encoding == c.message_encoding
                        };
                        let i = match global.iter().position(same) {
                            Some(i) => i,
                            None => {
                                let id = u16::try_from(global.len() + 1).map_err(|_| Error::Log {
                                    topic: "-".into(),
                                    message: "more than 65534 channels across the bag's files".into(),
                                })?;
                                let schema_id = if c.schema_id == 0 { 0 } else { id };
                                global.push(ChannelInfo { id, schema_id, ..c.clone() });
                                global.len() - 1
                            }
                        };
                        local.insert(c.id, i);
                        i
                    }
                };
                let flow = f(Message { channel: &global[at], log_time: m.log_time, data: m.data })?;
                stopped = flow == Flow::Stop;
                Ok(flow)
            };
            match container {
                Container::Db3 => crate::io::db3::stream_db3_messages(part, limit, &mut each)?,
                _ => sniff_file(part)?.1.stream_into(limit, &mut each)?,
            }
            if stopped {
                break;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn containers_are_told_by_their_first_bytes() {
        assert_eq!(Container::sniff(b"\x89MCAP0\r\n\x01"), Some(Container::Mcap));
        assert_eq!(Container::sniff(b"#ROSBAG V2.0\n"), Some(Container::Bag));
        assert_eq!(Container::sniff(b"SQLite format 3\0"), Some(Container::Db3));
        assert_eq!(Container::sniff(b"#ROSBAG V1.2\n"), None);
        let e = for_each_message(b"{\"json\": 1}", 1 << 20, |_| Ok(())).expect_err("text").to_string();
        assert!(e.contains("not a log") && e.contains("7b"), "{e}");
        let e = for_each_message(b"", 1 << 20, |_| Ok(())).expect_err("empty").to_string();
        assert!(e.contains("not a log"), "{e}");
        let e = for_each_message(b"SQLite format 3\0....", 1 << 20, |_| Ok(())).expect_err("db3").to_string();
        assert!(e.contains("from its file"), "{e}");
    }

    #[cfg(feature = "native")]
    #[test]
    fn logs_open_by_their_bytes_and_rosbag2_folders_by_their_metadata() {
        let dir = tempfile::tempdir().expect("tmp");
        let p = dir.path();
        // A file is told by its bytes, whatever its name; a pipe or device the same way.
        std::fs::write(p.join("x.bag"), b"\x89MCAP0\r\nrest").expect("write");
        assert_eq!(open_log(&p.join("x.bag")).expect("mcap").container(), Container::Mcap);
        std::fs::write(p.join("notes.mcap"), b"hello").expect("write");
        let e = open_log(&p.join("notes.mcap")).expect_err("text").to_string();
        assert!(e.contains("notes.mcap: not a log") && e.contains("68, 65"), "{e}");
        #[cfg(unix)]
        {
            let e = open_log(std::path::Path::new("/dev/zero")).expect_err("zeros").to_string();
            assert!(e.contains("/dev/zero: not a log"), "{e}");
        }
        let e = open_log(&p.join("missing.db3")).expect_err("missing").to_string();
        assert!(e.contains("missing.db3"), "{e}");
        // A folder: metadata.yaml's files, in its order, each checked to be there.
        let bag = p.join("bag");
        std::fs::create_dir(&bag).expect("dir");
        let e = open_log(&bag).expect_err("empty").to_string();
        assert!(e.contains("no rosbag2 bag"), "{e}");
        for name in ["b_1.db3", "b_0.db3"] {
            std::fs::write(bag.join(name), b"SQLite format 3\0").expect("write");
        }
        let by_name = open_log(&bag).expect("by name");
        assert_eq!((by_name.container(), by_name.parts().len()), (Container::Db3, 2));
        assert!(by_name.parts()[0].ends_with("b_0.db3"));
        let yaml = "rosbag2_bagfile_information:\n  version: 5\n  storage_identifier: sqlite3\n  relative_file_paths:\n    - b_1.db3\n    - 'b_0.db3'\n  duration:\n    nanoseconds: 1\n";
        std::fs::write(bag.join("metadata.yaml"), yaml).expect("yaml");
        let listed = open_log(&bag).expect("listed");
        assert!(listed.parts()[0].ends_with("b_1.db3") && listed.parts()[1].ends_with("b_0.db3"));
        std::fs::write(bag.join("metadata.yaml"), yaml.replace("b_1", "b_9")).expect("yaml");
        let e = open_log(&bag).expect_err("gone").to_string();
        assert!(e.contains("metadata.yaml") && e.contains("b_9.db3"), "{e}");
        let flow = "rosbag2_bagfile_information:\n  relative_file_paths: [b_0.db3]\n";
        std::fs::write(bag.join("metadata.yaml"), flow).expect("yaml");
        assert_eq!(open_log(&bag).expect("flow").parts().len(), 1);
    }
}
