//! Shared helpers of the core's integration tests.

use std::path::PathBuf;

/// `../shared/data/SUB` (or `GAZEPICK_SHARED_DATA/SUB`) when `SUB/PROBE` exists. Absent data fails
/// under CI and is reported loudly elsewhere (a user's clone has no `../shared`).
pub fn shared_data(sub: &str, probe: &str) -> Option<PathBuf> {
    let dir = std::env::var_os("GAZEPICK_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data"))
        .join(sub);
    if dir.join(probe).is_file() {
        return Some(dir);
    }
    let msg = format!("real-data test NOT RUN: {} is missing (set GAZEPICK_SHARED_DATA)", dir.join(probe).display());
    assert!(std::env::var_os("CI").is_none(), "{msg}");
    eprintln!("\n*** {msg} ***\n");
    None
}
