//! Truncated and bit-flipped copies of the real PCL files go through the PCD reader: a typed
//! error or a cloud, never a panic (the Neon files get the same in `neon_demo.rs`, MCAP logs in
//! the sim's `mcap.rs`).

use std::path::PathBuf;

use gazepick_core::base::rng::SplitMix64;
use gazepick_core::io::pcd::read_pcd;

mod common;

fn pcl() -> Option<PathBuf> {
    common::shared_data("pcl", "milk.pcd")
}

#[test]
fn damaged_real_pcd_files_never_panic() {
    let Some(dir) = pcl() else { return };
    let mut rng = SplitMix64::new(5);
    for name in ["milk.pcd", "milk_cartoon_all_small_clorox.pcd"] {
        let bytes = std::fs::read(dir.join(name)).expect("read");
        assert!(read_pcd(&bytes).is_ok());
        // Truncated before the end of the compressed payload: always an error (PCL pads
        // binary_compressed files, so bytes after the payload may go).
        let data_line = bytes.windows(5).position(|w| w == b"DATA ").unwrap_or(0);
        let header_len = data_line + bytes[data_line..].iter().position(|&b| b == b'\n').unwrap_or(0) + 1;
        let compressed = u32::from_le_bytes(bytes[header_len..header_len + 4].try_into().expect("4 bytes")) as usize;
        let payload_end = header_len + 8 + compressed;
        assert!(payload_end <= bytes.len());
        for k in 0..40 {
            let cut = payload_end * k / 40;
            assert!(read_pcd(&bytes[..cut]).is_err(), "{name} cut at {cut} of {payload_end} was read");
        }
        // Bit flips anywhere (header or data): an error or a cloud, never a panic.
        for _ in 0..300 {
            let mut b = bytes.clone();
            let at = rng.below(b.len());
            b[at] ^= 1 << rng.below(8);
            if let Err(e) = read_pcd(&b) {
                assert!(!e.to_string().is_empty());
            }
        }
        for at in 0..header_len {
            let mut b = bytes.clone();
            b[at] = b'#';
            let _ = read_pcd(&b);
        }
    }
}
