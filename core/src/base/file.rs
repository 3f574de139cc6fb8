//! Reading a file the user named, with a size cap checked before the bytes are allocated
//! (not in the browser). A regular file larger than the cap is refused from its metadata; a
//! device or a pipe (`/dev/zero`, `<(cmd)`) is read up to the cap and refused past it, so no
//! input grows the process without bound before an error. The caps are chosen for a 24 GiB
//! machine and listed in docs/FORMATS.md.

use std::io::Read;
use std::path::Path;

use crate::{Error, Result};

/// Largest MCAP log read whole ([`read_mcap`]: the tests and tools that want a log's bytes). The
/// CLI streams logs (`core::io::messages::open_log`) and has no cap on their length.
pub const MAX_LOG_BYTES: u64 = 4 << 30;
/// Largest text file: a scene spec, a catalog, a camera info, a pose, an index line file.
pub const MAX_TEXT_BYTES: u64 = 64 << 20;
/// Largest PCD file (a cloud of [`crate::io::pcd::PcdLimits::default`]'s points fits in it).
pub const MAX_PCD_BYTES: u64 = 2 << 30;
/// Largest image file (a 16-bit depth PNG, a crop).
pub const MAX_IMAGE_BYTES: u64 = 256 << 20;

/// An I/O error on `path`.
pub fn io_error(path: &Path, error: std::io::Error) -> Error {
    Error::Io { path: path.display().to_string(), error }
}

/// The bytes of `path` (a `what`, for messages), at most `limit` of them.
pub fn read_capped(path: &Path, limit: u64, what: &'static str) -> Result<Vec<u8>> {
    let file = std::fs::File::open(path).map_err(|e| io_error(path, e))?;
    let meta = file.metadata().map_err(|e| io_error(path, e))?;
    if meta.is_dir() {
        return Err(Error::NotAFile { path: path.display().to_string(), what, found: "a directory" });
    }
    if meta.is_file() && meta.len() > limit {
        return Err(Error::FileTooLarge { path: path.display().to_string(), what, size: meta.len(), limit });
    }
    let mut bytes = Vec::with_capacity(if meta.is_file() { meta.len() as usize } else { 0 });
    file.take(limit + 1).read_to_end(&mut bytes).map_err(|e| io_error(path, e))?;
    if bytes.len() as u64 > limit {
        return Err(Error::FileTooLarge { path: path.display().to_string(), what, size: bytes.len() as u64, limit });
    }
    Ok(bytes)
}

/// The bytes of the MCAP log at `path`, at most [`MAX_LOG_BYTES`]. The first bytes are checked
/// for MCAP's magic before the rest is read, so `/dev/zero` or a text file named as a log is
/// refused at once.
pub fn read_mcap(path: &Path) -> Result<Vec<u8>> {
    const MAGIC: &[u8] = b"\x89MCAP0\r\n";
    let mut file = std::fs::File::open(path).map_err(|e| io_error(path, e))?;
    let mut head = Vec::new();
    (&mut file).take(MAGIC.len() as u64).read_to_end(&mut head).map_err(|e| io_error(path, e))?;
    if head != MAGIC {
        return Err(Error::NotMcap { path: path.display().to_string(), head: format!("{head:02x?}") });
    }
    let mut bytes = read_capped(path, MAX_LOG_BYTES, "MCAP log")?;
    bytes.shrink_to_fit();
    Ok(bytes)
}

/// The UTF-8 text of `path`, at most `limit` bytes.
pub fn read_text_capped(path: &Path, limit: u64, what: &'static str) -> Result<String> {
    let bytes = read_capped(path, limit, what)?;
    String::from_utf8(bytes).map_err(|e| Error::NotText {
        path: path.display().to_string(),
        what,
        offset: e.utf8_error().valid_up_to() as u64,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn caps_hold_for_files_devices_and_folders() {
        let dir = tempfile::tempdir().expect("tmp");
        let big = dir.path().join("big.json");
        std::fs::write(&big, vec![b' '; 2048]).expect("write");
        assert_eq!(read_capped(&big, 4096, "spec").expect("under").len(), 2048);
        let e = read_capped(&big, 1000, "spec").expect_err("over").to_string();
        assert!(e.contains("big.json") && e.contains("2048") && e.contains("1000"), "{e}");
        let e = read_capped(dir.path(), 1000, "spec").expect_err("a folder").to_string();
        assert!(e.contains("a directory"), "{e}");
        #[cfg(unix)]
        {
            let e = read_capped(Path::new("/dev/zero"), 1 << 20, "camera info").expect_err("endless").to_string();
            assert!(e.contains("/dev/zero") && e.contains("camera info"), "{e}");
        }
        let e = read_mcap(&big).expect_err("not a log").to_string();
        assert!(e.contains("not an MCAP log"), "{e}");
        #[cfg(unix)]
        {
            let e = read_mcap(Path::new("/dev/zero")).expect_err("zeros").to_string();
            assert!(e.contains("not an MCAP log") && e.contains("00"), "{e}");
        }
        std::fs::write(&big, [b'a', 0xff, b'b']).expect("write");
        let e = read_text_capped(&big, 100, "spec").expect_err("not UTF-8").to_string();
        assert!(e.contains("byte 1"), "{e}");
    }
}
