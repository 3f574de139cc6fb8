//! PCD files (ascii, binary, binary_compressed) through the reader.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = gazepick_core::io::pcd::read_pcd(data);
});
