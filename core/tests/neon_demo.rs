//! The real Neon recording (`../shared/data/neon-demo/`, by Pupil Labs): every stream parses, and
//! our I-VT fixation detector agrees with Pupil Labs' own fixations. Truncated and bit-flipped
//! copies of its files give typed errors, never panics.

use std::collections::BTreeMap;
use std::path::PathBuf;

use gazepick_core::glasses::fixations::{detect_fixations, fixation_agreement, FixationOptions};
use gazepick_core::io::neon::{read_native, read_native_dir};

mod common;

fn neon_demo() -> Option<PathBuf> {
    common::shared_data("neon-demo", "gaze ps1.raw")
}

#[test]
fn neon_demo_parses_completely() {
    let Some(dir) = neon_demo() else { return };
    let rec = read_native_dir(&dir).expect("read neon-demo");
    let r = &rec.recording;
    assert_eq!(r.gaze.len(), 1788);
    assert!(r.gaze.iter().all(|g| g.worn && g.x_px.is_finite()));
    let span_s = (r.gaze[1787].stamp_ns - r.gaze[0].stamp_ns) as f64 * 1e-9;
    let rate = 1787.0 / span_s;
    assert!((190.0..=210.0).contains(&rate), "{rate} Hz");
    // Pupil Labs' detector: 23 fixations and 22 saccades alternating, 2 blinks.
    assert_eq!(r.fixations.len(), 23);
    assert_eq!(rec.saccades_ns.len(), 22);
    assert_eq!(r.blinks.len(), 2);
    assert_eq!(r.world_stamps_ns.len(), 292);
    let cam = r.camera.expect("calibration.bin");
    assert_eq!((cam.width_px, cam.height_px), (1600, 1200));
    assert!((cam.fx - 888.411).abs() < 1e-3 && (cam.cy - 618.638).abs() < 1e-3, "{cam:?}");
    assert_eq!(rec.info.gaze_offset_px(), Ok(Some([27.237305, 6.635742])));
    assert_eq!(rec.info.gaze_frequency, Some(200.0));
    assert_eq!(rec.info.start_time, 1_760_676_788_219_000_000);
    // Every stream is inside the recording.
    let end = rec.info.start_time + rec.info.duration;
    assert!(r.gaze.iter().all(|g| g.stamp_ns >= rec.info.start_time && g.stamp_ns <= end));
    for f in &r.fixations {
        assert!(f.start_ns < f.end_ns && f.start_ns >= r.gaze[0].stamp_ns - 10_000_000);
    }
    // The other streams, through their dtypes: IMU, eye state, right-eye gaze; and the events.
    let imu = &rec.streams["imu"];
    assert_eq!(imu.columns.len(), 11);
    assert_eq!(imu.rows.len(), 46512 / 48); // int64 stamp + 10 float32
    assert_eq!(imu.stamps_ns.len(), imu.rows.len());
    let q = &imu.rows[0][7..11];
    let norm = q.iter().map(|v| v * v).sum::<f64>().sqrt();
    assert!((norm - 1.0).abs() < 1e-3, "IMU quaternion norm {norm}");
    let eye = &rec.streams["eye_state"];
    assert_eq!((eye.columns.len(), eye.rows.len()), (20, 1788));
    assert!(eye.rows.iter().all(|r| (1.0..10.0).contains(&r[0])), "pupil diameters in mm");
    assert_eq!(rec.streams["gaze_right"].rows.len(), 1788);
    let names: Vec<&str> = rec.events.iter().map(|e| e.1.as_str()).collect();
    assert_eq!(names, ["recording.begin", "recording.end"]);
    assert_eq!(rec.events[0].0, rec.info.start_time);
    // Files listed in manifest.json were CRC-checked; the ones read are reported.
    assert!(rec.files_read.iter().any(|f| f == "calibration.bin"));
}

#[test]
fn our_fixations_agree_with_pupil_labs() {
    let Some(dir) = neon_demo() else { return };
    let rec = read_native_dir(&dir).expect("read neon-demo");
    let cam = rec.recording.camera.expect("camera");
    let ours = detect_fixations(&rec.recording.gaze, &cam, &FixationOptions::default());
    let a = fixation_agreement(&rec.recording.fixations, &ours);
    eprintln!("{a:?}");
    assert!(
        a.f1 >= 0.8,
        "F1 {:.3} ({} matched of {} reference, {} detected)",
        a.f1,
        a.matched,
        a.reference,
        a.detected
    );
    // Measured: F1 0.889 (20 of 23 matched, 22 detected), onset 34 ms, offset 26 ms.
    assert!(a.onset_error_ms < 50.0 && a.offset_error_ms < 50.0, "{a:?}");
}

fn view(m: &BTreeMap<String, Vec<u8>>) -> BTreeMap<String, &[u8]> {
    m.iter().map(|(k, v)| (k.clone(), v.as_slice())).collect()
}

fn files(dir: &std::path::Path) -> BTreeMap<String, Vec<u8>> {
    std::fs::read_dir(dir)
        .expect("dir")
        .filter_map(|e| e.ok())
        .filter(|e| e.path().is_file())
        .map(|e| (e.file_name().to_string_lossy().to_string(), std::fs::read(e.path()).expect("read")))
        .collect()
}

#[test]
fn damaged_neon_files_are_typed_errors() {
    let Some(dir) = neon_demo() else { return };
    let all = files(&dir);
    assert!(read_native(&view(&all)).is_ok());
    for name in [
        "gaze ps1.raw",
        "gaze ps1.time",
        "fixations ps1.raw",
        "blinks ps1.raw",
        "worn ps1.raw",
        "calibration.bin",
        "info.json",
        "fixations.dtype",
    ] {
        let len = all[name].len();
        for cut in [0, 1, len / 2, len.saturating_sub(3)] {
            let mut m = all.clone();
            m.insert(name.into(), all[name][..cut].to_vec());
            let err = read_native(&view(&m)).map(|_| ()).expect_err(&format!("{name} cut at {cut} was read"));
            assert!(
                err.to_string().contains(name) || err.to_string().contains("json") || err.to_string().contains("dtype"),
                "{name}: {err}"
            );
        }
        // One flipped bit: manifest.json's CRC catches it (or the parser does).
        let mut m = all.clone();
        let mut b = all[name].clone();
        let at = b.len() / 3;
        b[at] ^= 0x10;
        m.insert(name.into(), b);
        assert!(read_native(&view(&m)).is_err(), "{name} with a flipped bit was read");
    }
    // Without the manifest, a flipped bit in the calibration is still caught by its own CRC.
    let mut m = all.clone();
    m.remove("manifest.json");
    let mut cal = all["calibration.bin"].clone();
    cal[100] ^= 1;
    m.insert("calibration.bin".into(), cal);
    let err = read_native(&view(&m)).expect_err("bad calibration").to_string();
    assert!(err.contains("calibration.bin") && err.contains("CRC"), "{err}");
    // No gaze at all names what it found.
    let mut m = all.clone();
    m.retain(|k, _| !k.starts_with("gaze"));
    let err = read_native(&view(&m)).expect_err("no gaze").to_string();
    assert!(err.contains("no gaze stream"), "{err}");
}

/// A Pupil Invisible folder built in code: two gaze parts (joined in part order), `PI world v1`
/// frame stamps, no calibration file (the nominal Invisible camera is used), no manifest.
#[test]
fn invisible_style_recording_in_parts() {
    let gaze = |pts: &[(f32, f32)]| {
        pts.iter().flat_map(|(x, y)| [x.to_le_bytes(), y.to_le_bytes()].concat()).collect::<Vec<u8>>()
    };
    let time = |ts: &[i64]| ts.iter().flat_map(|t| t.to_le_bytes()).collect::<Vec<u8>>();
    let owned: BTreeMap<String, Vec<u8>> = [
        ("gaze ps2.raw", gaze(&[(30.0, 40.0)])),
        ("gaze ps2.time", time(&[3_000])),
        ("gaze ps1.raw", gaze(&[(10.0, 20.0), (11.0, 21.0)])),
        ("gaze ps1.time", time(&[1_000, 2_000])),
        ("worn ps1.raw", vec![1, 0]),
        ("worn ps2.raw", vec![1]),
        ("PI world v1 ps1.time", time(&[1_500, 35_000_000])),
        (
            "info.json",
            br#"{"recording_id": "r", "start_time": 1000, "duration": 5000, "glasses_serial_number": "abc12"}"#
                .to_vec(),
        ),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_string(), v))
    .collect();
    let rec = read_native(&view(&owned)).expect("read");
    let r = &rec.recording;
    assert_eq!(r.gaze.iter().map(|g| g.stamp_ns).collect::<Vec<_>>(), [1_000, 2_000, 3_000]);
    assert_eq!(r.gaze.iter().map(|g| g.worn).collect::<Vec<_>>(), [true, false, true]);
    assert_eq!(r.gaze[2].x_px, 30.0);
    assert_eq!(r.world_stamps_ns, [1_500, 35_000_000]);
    assert_eq!(r.camera, Some(gazepick_core::base::camera::CameraModel::pupil_invisible()));
    // Parts out of order in time are an error naming the stream.
    let mut bad = owned.clone();
    bad.insert("gaze ps2.time".into(), time(&[500]));
    let err = read_native(&view(&bad)).expect_err("backwards").to_string();
    assert!(err.contains("backwards"), "{err}");
    // A .time that does not match its .raw names both.
    let mut bad = owned.clone();
    bad.insert("gaze ps1.time".into(), time(&[1_000]));
    let err = read_native(&view(&bad)).expect_err("mismatch").to_string();
    assert!(err.contains("gaze ps1.time") && err.contains("gaze ps1.raw"), "{err}");
}
