//! Whole MCAP logs through the stream readers: the robot side (chunks, CRCs, schemas, messages,
//! the pairing window) whole and one frame a second, and the glasses side.
#![no_main]
use libfuzzer_sys::fuzz_target;

use gazepick_core::io::log::{read_glasses_log, read_robot_log, stream_robot_frames, GlassesOptions, LogOptions};
use gazepick_core::io::mcapread::Flow;

fuzz_target!(|data: &[u8]| {
    let _ = read_robot_log(data, &LogOptions::default());
    let mut last = None;
    let _ = stream_robot_frames(
        data,
        &LogOptions::default(),
        &mut |s, _| last.is_none_or(|l: i64| s.saturating_sub(l) >= 1_000_000_000) && { last = Some(s); true },
        &mut |_| Ok(Flow::Go),
    );
    let _ = read_glasses_log(data, &GlassesOptions::default());
});
