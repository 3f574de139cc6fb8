//! Whole MCAP logs through the robot-log reader (chunks, CRCs, schemas, messages).
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = gazepick_core::io::log::read_robot_log(data, &gazepick_core::io::log::LogOptions::default());
});
