//! MCAP round trips: our own reader (core::log) and the Python mcap-ros2-support package.

use std::io::Cursor;

use gazepick_core::cloud::DepthData;
use gazepick_core::log::{messages_on, read_robot_log, LogOptions};
use gazepick_sim::catalog::Catalog;
use gazepick_sim::record::{topics, write_scene};
use gazepick_sim::scene::{Scene, World};
use gazepick_sim::spec::{SceneSpec, DEFAULT_SPEC};

fn scene() -> anyhow::Result<Scene> {
    let mut w = World::new(Catalog::builtin()?)?;
    let spec = SceneSpec::parse(DEFAULT_SPEC, "default")?;
    let pool = spec.pool_indices(&w.catalog, "default")?;
    Ok(w.generate(&spec, &pool, 3)?)
}

fn mcap_bytes(s: &Scene) -> anyhow::Result<Vec<u8>> {
    let mut buf = Cursor::new(Vec::new());
    write_scene(&mut buf, s, 5_000_000_000)?;
    Ok(buf.into_inner())
}

#[test]
fn our_reader_gets_back_depth_rgb_camera_tf_and_truth() -> anyhow::Result<()> {
    let s = scene()?;
    let bytes = mcap_bytes(&s)?;
    let log = read_robot_log(&bytes, &LogOptions::default())?;
    assert_eq!(log.frames.len(), 1);
    let f = &log.frames[0];
    assert_eq!(f.stamp_ns, 5_000_000_000);
    assert_eq!(f.depth.data, DepthData::Millimetres(s.depth_mm.clone()));
    let rgb = f.rgb.as_ref().ok_or_else(|| anyhow::anyhow!("no rgb"))?;
    assert_eq!(rgb.encoding, "rgb8");
    assert_eq!(rgb.data, s.rgb);
    let c = &s.layout.camera;
    assert_eq!((f.camera.fx, f.camera.fy, f.camera.cx, f.camera.cy), (c.fx, c.fy, c.cx, c.cy));
    // base_link -> xtion_rgb_frame -> xtion_rgb_optical_frame composes back to the layout's pose.
    let t = f.base_from_camera.ok_or_else(|| anyhow::anyhow!("no TF chain to base_link"))?;
    let d = t.matrix3 - s.layout.base_from_camera.matrix3;
    assert!(d.x_axis.length() + d.y_axis.length() + d.z_axis.length() < 1e-9);
    assert!(t.translation.distance(s.layout.base_from_camera.translation) < 1e-12);
    let topics_seen: Vec<&str> = log.topics.iter().map(|t| t.topic.as_str()).collect();
    for name in [topics::TF_STATIC, topics::RGB, topics::RGB_INFO, topics::DEPTH, topics::DEPTH_INFO, topics::TRUTH] {
        assert!(topics_seen.contains(&name), "{name} missing from {topics_seen:?}");
    }
    let truth = messages_on(&bytes, topics::TRUTH)?;
    assert_eq!(truth.len(), 1);
    let v: serde_json::Value = serde_json::from_slice(&truth[0])?;
    assert_eq!(v["objects"].as_array().map(Vec::len), Some(s.truth.objects.len()));
    assert_eq!(v["pose_hash"], s.truth.pose_hash);
    Ok(())
}

#[test]
fn truncated_and_corrupt_logs_are_errors_not_panics() -> anyhow::Result<()> {
    let s = scene()?;
    let bytes = mcap_bytes(&s)?;
    for cut in [0, 8, 100, bytes.len() / 3, bytes.len() / 2, bytes.len() - 10] {
        let r = read_robot_log(&bytes[..cut], &LogOptions::default());
        assert!(r.is_err(), "a log cut at {cut} of {} bytes was read", bytes.len());
    }
    let mut flipped = bytes.clone();
    let mid = flipped.len() / 2;
    flipped[mid] ^= 0xff;
    assert!(read_robot_log(&flipped, &LogOptions::default()).is_err());
    // A log without depth names what it did find.
    let e = read_robot_log(&bytes, &LogOptions { depth_topic: Some("/nope".into()), ..LogOptions::default() })
        .map(|_| ())
        .map_err(|e| e.to_string());
    let m = e.err().unwrap_or_default();
    assert!(m.contains("/nope") && m.contains("/xtion/depth/image_raw"), "{m}");
    Ok(())
}

#[test]
fn python_mcap_ros2_support_decodes_the_log() -> anyhow::Result<()> {
    let probe = std::process::Command::new("python3").args(["-c", "import mcap_ros2.decoder"]).output();
    if !probe.as_ref().is_ok_and(|o| o.status.success()) {
        // CI installs it (.ci/run); elsewhere say why the test did nothing.
        assert!(std::env::var_os("CI").is_none(), "python3 with mcap-ros2-support is required under CI");
        eprintln!("skipped: python3 -c 'import mcap_ros2' failed (pip install mcap-ros2-support)");
        return Ok(());
    }
    let s = scene()?;
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("scene.mcap");
    std::fs::write(&path, mcap_bytes(&s)?)?;
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../scripts/read_mcap_ros2.py");
    let out = std::process::Command::new("python3").arg(script).arg(&path).output()?;
    assert!(out.status.success(), "python: {}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout)?;
    let msgs = v["messages"].as_array().ok_or_else(|| anyhow::anyhow!("no messages"))?;
    let by_topic = |t: &str| msgs.iter().find(|m| m["topic"] == t).cloned().unwrap_or_default();
    let (w, h) = (s.frame.width_px, s.frame.height_px);
    let depth = by_topic(topics::DEPTH);
    assert_eq!(depth["encoding"], "16UC1");
    assert_eq!((depth["width"].as_u64(), depth["height"].as_u64()), (Some(u64::from(w)), Some(u64::from(h))));
    assert_eq!(depth["bytes"].as_u64(), Some(u64::from(2 * w * h)));
    let first: Vec<u8> = s.depth_mm.iter().take(4).flat_map(|d| d.to_le_bytes()).collect();
    assert_eq!(depth["first_bytes"], serde_json::json!(first));
    let rgb = by_topic(topics::RGB);
    assert_eq!(rgb["encoding"], "rgb8");
    assert_eq!(rgb["first_bytes"], serde_json::json!(s.rgb[..8].to_vec()));
    let info = by_topic(topics::RGB_INFO);
    assert_eq!(info["k"][0].as_f64(), Some(s.layout.camera.fx));
    assert_eq!(info["k"][5].as_f64(), Some(s.layout.camera.cy));
    let tf = by_topic(topics::TF_STATIC);
    assert_eq!(tf["transforms"][0]["parent"], "base_link");
    assert_eq!(tf["transforms"][1]["child"], "xtion_rgb_optical_frame");
    assert_eq!(v["ground_truth_objects"], serde_json::json!([s.truth.objects.len()]));
    Ok(())
}

/// A scene with a wearer trial: the glasses topics decode (ours and Python's) to what was written.
#[test]
fn glasses_topics_round_trip() -> anyhow::Result<()> {
    use gazepick_core::ros2::{CameraInfo as Info, CompressedImage, Gaze};
    use gazepick_sim::egocam::{EgoOptions, Egocam, Shot};
    use gazepick_sim::record::{write_log, GlassesLog};
    use gazepick_sim::wearer::{plan_trial, SceneRays};
    let mut w = World::new(Catalog::builtin()?)?;
    let spec = SceneSpec::parse(DEFAULT_SPEC, "default")?;
    let pool = spec.pool_indices(&w.catalog, "default")?;
    let s = w.generate(&spec, &pool, 3)?;
    let rays = SceneRays::new(&s.layout, &w.assets)?;
    let trial = plan_trial(&s.layout, &w.catalog, &rays, 1, &spec.wearer, 11, 5_000_000_000)?;
    let ego = Egocam::new(trial.camera);
    let mut frames = Vec::new();
    for &stamp in trial.frame_stamps_ns.iter().step_by(20) {
        frames.push((
            stamp,
            ego.render(
                &mut w,
                &Shot { layout: &s.layout, trial: &trial, stamp_ns: stamp, region: None, noise_seed: 5 },
                &EgoOptions::default(),
            )?,
        ));
    }
    let mut buf = Cursor::new(Vec::new());
    write_log(&mut buf, &s, 5_000_000_000, Some(GlassesLog { trial: &trial, frames: &frames, jpeg_quality: 90 }))?;
    let bytes = buf.into_inner();
    // The robot side still reads.
    assert_eq!(read_robot_log(&bytes, &LogOptions::default())?.frames.len(), 1);
    let gaze: Vec<Gaze> =
        messages_on(&bytes, topics::GAZE)?.iter().map(|m| Gaze::decode(m)).collect::<Result<_, _>>()?;
    assert_eq!(gaze.len(), trial.samples.len());
    for (g, s) in gaze.iter().zip(&trial.samples) {
        assert_eq!(g.header.stamp.to_ns(), s.stamp_ns);
        assert_eq!((g.x_px.to_bits(), g.y_px.to_bits(), g.worn), (s.x_px.to_bits(), s.y_px.to_bits(), s.worn));
    }
    let images = messages_on(&bytes, topics::GLASSES_IMAGE)?;
    assert_eq!(images.len(), frames.len());
    for (m, (stamp, f)) in images.iter().zip(&frames) {
        let img = CompressedImage::decode(m)?;
        assert_eq!((img.format.as_str(), img.header.stamp.to_ns()), ("jpeg", *stamp));
        let mut dec = zune_jpeg::JpegDecoder::new(zune_core::bytestream::ZCursor::new(&img.data));
        let px = dec.decode()?;
        let info = dec.info().ok_or_else(|| anyhow::anyhow!("no jpeg info"))?;
        assert_eq!((u32::from(info.width), u32::from(info.height)), (f.width_px, f.height_px));
        let mae = px.iter().zip(&f.rgb).map(|(a, b)| f64::from(a.abs_diff(*b))).sum::<f64>() / px.len() as f64;
        assert!(mae < 4.0, "JPEG mean abs error {mae} levels");
    }
    let info = Info::decode(&messages_on(&bytes, topics::GLASSES_INFO)?[0])?;
    assert_eq!(info.distortion_model, "rational_polynomial");
    assert_eq!(info.d, trial.camera.distortion_coefficients());
    assert_eq!((info.width, info.height), (1088, 1080));
    let trial_json: serde_json::Value = serde_json::from_slice(&messages_on(&bytes, topics::TRIAL)?[0])?;
    assert_eq!(trial_json["target"], 1);
    assert_eq!(trial_json["truth"].as_array().map(Vec::len), Some(trial.samples.len()));
    assert_eq!(messages_on(&bytes, topics::TF)?.len(), frames.len());

    let probe = std::process::Command::new("python3").args(["-c", "import mcap_ros2.decoder"]).output();
    if !probe.as_ref().is_ok_and(|o| o.status.success()) {
        assert!(std::env::var_os("CI").is_none(), "python3 with mcap-ros2-support is required under CI");
        eprintln!("skipped the Python half: mcap-ros2-support missing");
        return Ok(());
    }
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("trial.mcap");
    std::fs::write(&path, &bytes)?;
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../scripts/read_mcap_ros2.py");
    let out = std::process::Command::new("python3").arg(script).arg(&path).output()?;
    assert!(out.status.success(), "python: {}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout)?;
    let msgs = v["messages"].as_array().ok_or_else(|| anyhow::anyhow!("no messages"))?;
    let py_gaze: Vec<&serde_json::Value> = msgs.iter().filter(|m| m["topic"] == topics::GAZE).collect();
    assert_eq!(py_gaze.len(), trial.samples.len());
    let s0 = &trial.samples[0];
    assert_eq!(py_gaze[0]["stamp_ns"].as_i64(), Some(s0.stamp_ns));
    assert!((py_gaze[0]["x_px"].as_f64().unwrap_or(f64::NAN) - f64::from(s0.x_px)).abs() < 1e-3);
    let py_img = msgs.iter().find(|m| m["topic"] == topics::GLASSES_IMAGE).cloned().unwrap_or_default();
    assert_eq!(py_img["format"], "jpeg");
    assert_eq!(py_img["first_bytes"], serde_json::json!([0xff, 0xd8, 0xff, 0xe0]));
    Ok(())
}
