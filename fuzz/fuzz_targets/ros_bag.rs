//! ROS 1 bags through the stream readers (records, header fields, bz2 / lz4 / none chunks,
//! connections, messages decoded by their ROS 1 definitions): the input follows the bag magic.
#![no_main]
use libfuzzer_sys::fuzz_target;

use gazepick_core::io::bag::MAGIC;
use gazepick_core::io::log::{read_glasses_log, stream_robot_frames, GlassesOptions, LogOptions};
use gazepick_core::io::messages::Flow;

fuzz_target!(|data: &[u8]| {
    let bag = [MAGIC, data].concat();
    let _ = stream_robot_frames(&bag[..], &LogOptions::default(), &mut |_, _| true, &mut |_| Ok(Flow::Go));
    let _ = read_glasses_log(&bag, &GlassesOptions::default());
});
