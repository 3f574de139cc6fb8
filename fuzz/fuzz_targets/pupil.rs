//! Pupil Labs inputs: a Cloud export's CSVs and scene_camera.json, and a native recording's
//! files (dtype text, raw records, time stamps, calibration.bin, info.json).
#![no_main]
use std::collections::BTreeMap;

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // Split the input into up to six files at 0xff bytes.
    let parts: Vec<&[u8]> = data.split(|&b| b == 0xff).collect();
    let get = |i: usize| parts.get(i).copied();
    let _ = gazepick_core::io::pupil::read_cloud_export(&gazepick_core::io::pupil::CloudExport {
        gaze_csv: get(0).unwrap_or_default(),
        world_timestamps_csv: get(1),
        fixations_csv: get(2),
        blinks_csv: get(3),
        scene_camera_json: get(4),
        info_json: get(5),
        size_px: None,
    });
    let names = ["gaze ps1.raw", "gaze ps1.time", "worn ps1.raw", "fixations ps1.raw", "fixations.dtype", "calibration.bin", "info.json", "blinks ps1.raw"];
    let files: BTreeMap<String, &[u8]> = names.iter().zip(parts.iter()).map(|(n, p)| (n.to_string(), *p)).collect();
    if let Ok(rec) = gazepick_core::io::neon::read_native(&files) {
        if let Some(cam) = rec.recording.camera {
            let _ = gazepick_core::glasses::fixations::detect_fixations(&rec.recording.gaze, &cam, &Default::default());
        }
    }
});
