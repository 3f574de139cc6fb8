//! MCAP round trips: our own reader (core::log) and the Python mcap-ros2-support package.

use std::io::Cursor;

use gazepick_core::base::cloud::DepthData;
use gazepick_core::io::log::{messages_on, read_robot_log, LogOptions};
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
    use gazepick_core::io::log::{camera_info_from_cdr, compressed_image_from_cdr, gaze_from_cdr};
    use gazepick_core::io::ros2::Gaze;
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
    write_log(
        &mut buf,
        &s,
        5_000_000_000,
        &[GlassesLog { trial: &trial, frames: &frames, jpeg_quality: 90, pose_at_gaze: false }],
    )?;
    let bytes = buf.into_inner();
    // The robot side still reads.
    assert_eq!(read_robot_log(&bytes, &LogOptions::default())?.frames.len(), 1);
    let gaze: Vec<Gaze> =
        messages_on(&bytes, topics::GAZE)?.iter().map(|m| gaze_from_cdr(m)).collect::<Result<_, _>>()?;
    assert_eq!(gaze.len(), trial.samples.len());
    for (g, s) in gaze.iter().zip(&trial.samples) {
        assert_eq!(g.header.stamp.to_ns(), s.stamp_ns);
        assert_eq!((g.x_px.to_bits(), g.y_px.to_bits(), g.worn), (s.x_px.to_bits(), s.y_px.to_bits(), s.worn));
    }
    let images = messages_on(&bytes, topics::GLASSES_IMAGE)?;
    assert_eq!(images.len(), frames.len());
    for (m, (stamp, f)) in images.iter().zip(&frames) {
        let img = compressed_image_from_cdr(m)?;
        assert_eq!((img.format.as_str(), img.header.stamp.to_ns()), ("jpeg", *stamp));
        let mut dec = zune_jpeg::JpegDecoder::new(zune_core::bytestream::ZCursor::new(&img.data));
        let px = dec.decode()?;
        let info = dec.info().ok_or_else(|| anyhow::anyhow!("no jpeg info"))?;
        assert_eq!((u32::from(info.width), u32::from(info.height)), (f.width_px, f.height_px));
        let mae = px.iter().zip(&f.rgb).map(|(a, b)| f64::from(a.abs_diff(*b))).sum::<f64>() / px.len() as f64;
        assert!(mae < 4.0, "JPEG mean abs error {mae} levels");
    }
    let info = camera_info_from_cdr(&messages_on(&bytes, topics::GLASSES_INFO)?[0])?;
    assert_eq!(info.distortion_model, "rational_polynomial");
    assert_eq!(info.d, trial.camera.distortion_coefficients());
    assert_eq!((info.width, info.height), (1088, 1080));
    let trial_json: serde_json::Value = serde_json::from_slice(&messages_on(&bytes, topics::TRIAL)?[0])?;
    assert_eq!(trial_json["target"], 1);
    assert_eq!(trial_json["truth"].as_array().map(Vec::len), Some(trial.samples.len()));
    assert_eq!(messages_on(&bytes, topics::TF)?.len(), frames.len());
    // With the pose at the gaze rate: one transform per gaze sample, stamped as the sample.
    let mut buf = Cursor::new(Vec::new());
    write_log(
        &mut buf,
        &s,
        5_000_000_000,
        &[GlassesLog { trial: &trial, frames: &frames, jpeg_quality: 90, pose_at_gaze: true }],
    )?;
    let poses = messages_on(&buf.into_inner(), topics::TF)?;
    assert_eq!(poses.len(), trial.samples.len());
    for (m, s) in poses.iter().zip(&trial.samples) {
        let tf = gazepick_core::io::log::tf_message_from_cdr(m)?;
        assert_eq!(tf.transforms.iter().map(|t| t.header.stamp.to_ns()).collect::<Vec<_>>(), vec![s.stamp_ns]);
    }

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

/// ROS 1 serialization, as `mcap convert` stores a Tiago bag: little-endian, packed.
#[derive(Default)]
struct Ros1(Vec<u8>);

impl Ros1 {
    fn u32(&mut self, v: u32) -> &mut Self {
        self.0.extend(v.to_le_bytes());
        self
    }
    fn f64(&mut self, v: f64) -> &mut Self {
        self.0.extend(v.to_le_bytes());
        self
    }
    fn string(&mut self, s: &str) -> &mut Self {
        self.u32(s.len() as u32);
        self.0.extend(s.as_bytes());
        self
    }
    fn header(&mut self, seq: u32, stamp_ns: i64, frame: &str) -> &mut Self {
        self.u32(seq).u32((stamp_ns / 1_000_000_000) as u32).u32((stamp_ns % 1_000_000_000) as u32).string(frame)
    }
}

const SEP: &str = "================================================================================\n";
const ROS1_HEADER: &str = "MSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n";

fn ros1_image_schema() -> String {
    format!("# comment\nHeader header\nuint32 height\nuint32 width\nstring encoding\nuint8 is_bigendian\nuint32 step\nuint8[] data\n{SEP}{ROS1_HEADER}")
}

fn ros1_info_schema() -> String {
    format!("Header header\nuint32 height\nuint32 width\nstring distortion_model\nfloat64[] D\nfloat64[9] K\nfloat64[9] R\nfloat64[12] P\nuint32 binning_x\nuint32 binning_y\nRegionOfInterest roi\n{SEP}{ROS1_HEADER}{SEP}MSG: sensor_msgs/RegionOfInterest\nuint32 x_offset\nuint32 y_offset\nuint32 height\nuint32 width\nbool do_rectify\n")
}

fn ros1_tf_schema() -> String {
    format!("geometry_msgs/TransformStamped[] transforms\n{SEP}MSG: geometry_msgs/TransformStamped\nHeader header\nstring child_frame_id\nTransform transform\n{SEP}{ROS1_HEADER}{SEP}MSG: geometry_msgs/Transform\nVector3 translation\nQuaternion rotation\n{SEP}MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n{SEP}MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n")
}

/// A scene written as a ROS 1 log with Tiago's topic names, the head pose on `/tf` at two stamps
/// around the image (so the TF buffer interpolates), reads back to the same frame as the ROS 2 log.
#[test]
fn ros1_log_with_tiago_topics_decodes_like_the_ros2_one() -> anyhow::Result<()> {
    let s = scene()?;
    let ros2 = read_robot_log(&mcap_bytes(&s)?, &LogOptions::default())?;
    let stamp = 5_000_000_000i64;
    let (w, h) = (s.frame.width_px, s.frame.height_px);
    let c = &s.layout.camera;
    let mut buf = Cursor::new(Vec::new());
    {
        let mut m = mcap::WriteOptions::new().profile("ros1").create(&mut buf)?;
        let img = m.add_schema("sensor_msgs/Image", "ros1msg", ros1_image_schema().as_bytes())?;
        let info = m.add_schema("sensor_msgs/CameraInfo", "ros1msg", ros1_info_schema().as_bytes())?;
        let tf = m.add_schema("tf2_msgs/TFMessage", "ros1msg", ros1_tf_schema().as_bytes())?;
        let none = std::collections::BTreeMap::new();
        let depth_ch = m.add_channel(img, "/xtion/depth_registered/image_raw", "ros1", &none)?;
        let rgb_ch = m.add_channel(img, "/xtion/rgb/image_raw", "ros1", &none)?;
        let info_ch = m.add_channel(info, "/xtion/depth_registered/camera_info", "ros1", &none)?;
        let tf_ch = m.add_channel(tf, "/tf", "ros1", &none)?;
        let static_ch = m.add_channel(tf, "/tf_static", "ros1", &none)?;
        let mut write = |ch: u16, t: i64, data: &[u8]| -> anyhow::Result<()> {
            let h = mcap::records::MessageHeader {
                channel_id: ch,
                sequence: 0,
                log_time: t as u64,
                publish_time: t as u64,
            };
            m.write_to_known_channel(&h, data)?;
            Ok(())
        };
        let base_from_body = s.layout.base_from_camera * gazepick_sim::record::body_from_optical().inverse();
        let tf_msg = |t: i64, parent: &str, child: &str, a: &glam::DAffine3| {
            let q = glam::DQuat::from_mat3(&a.matrix3);
            let mut r = Ros1::default();
            r.u32(1).header(0, t, parent).string(child);
            for v in a.translation.to_array().into_iter().chain(q.to_array()) {
                r.f64(v);
            }
            r.0
        };
        // The head does not move: the same pose 0.1 s before and after the image.
        write(
            tf_ch,
            stamp - 100_000_000,
            &tf_msg(stamp - 100_000_000, "base_link", "xtion_rgb_frame", &base_from_body),
        )?;
        write(
            static_ch,
            stamp,
            &tf_msg(stamp, "xtion_rgb_frame", "xtion_rgb_optical_frame", &gazepick_sim::record::body_from_optical()),
        )?;
        let mut info_msg = Ros1::default();
        info_msg.header(1, stamp, "xtion_rgb_optical_frame").u32(h).u32(w).string("plumb_bob").u32(5);
        for v in [0.0; 5]
            .into_iter()
            .chain([c.fx, 0.0, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0])
            .chain([1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0])
            .chain([c.fx, 0.0, c.cx, 0.0, 0.0, c.fy, c.cy, 0.0, 0.0, 0.0, 1.0, 0.0])
        {
            info_msg.f64(v);
        }
        info_msg.u32(0).u32(0).u32(0).u32(0).u32(0).u32(0).0.push(0);
        write(info_ch, stamp, &info_msg.0)?;
        let image = |enc: &str, bpp: u32, data: &[u8]| {
            let mut r = Ros1::default();
            r.header(2, stamp, "xtion_rgb_optical_frame").u32(h).u32(w).string(enc).0.push(0);
            r.u32(bpp * w).u32(data.len() as u32).0.extend_from_slice(data);
            r.0
        };
        let depth: Vec<u8> = s.depth_mm.iter().flat_map(|d| d.to_le_bytes()).collect();
        write(depth_ch, stamp, &image("16UC1", 2, &depth))?;
        write(rgb_ch, stamp, &image("rgb8", 3, &s.rgb))?;
        write(
            tf_ch,
            stamp + 100_000_000,
            &tf_msg(stamp + 100_000_000, "base_link", "xtion_rgb_frame", &base_from_body),
        )?;
        m.finish()?;
    }
    let ros1 = read_robot_log(&buf.into_inner(), &LogOptions::default())?;
    let (a, b) = (&ros1.frames[0], &ros2.frames[0]);
    assert_eq!(a.topic, "/xtion/depth_registered/image_raw");
    assert_eq!(a.stamp_ns, b.stamp_ns);
    assert_eq!(a.depth.data, b.depth.data);
    assert_eq!(a.rgb.as_ref().map(|r| &r.data), b.rgb.as_ref().map(|r| &r.data));
    assert_eq!(a.camera, b.camera);
    let (ta, tb) = (
        a.base_from_camera.ok_or_else(|| anyhow::anyhow!("ros1: no TF"))?,
        b.base_from_camera.ok_or_else(|| anyhow::anyhow!("ros2: no TF"))?,
    );
    assert!(ta.translation.distance(tb.translation) < 1e-9);
    assert!((ta.matrix3 - tb.matrix3).to_cols_array().iter().all(|v| v.abs() < 1e-9));
    Ok(())
}

/// A log written by Python's mcap-ros2-support (scripts/write_mcap_ros2.py) decodes to the values
/// the script says it wrote; the head pose is interpolated between two /tf stamps.
#[test]
fn log_written_by_python_mcap_ros2_support_decodes() -> anyhow::Result<()> {
    let probe = std::process::Command::new("python3").args(["-c", "import mcap_ros2.writer"]).output();
    if !probe.as_ref().is_ok_and(|o| o.status.success()) {
        assert!(std::env::var_os("CI").is_none(), "python3 with mcap-ros2-support is required under CI");
        eprintln!("skipped: python3 -c 'import mcap_ros2.writer' failed (pip install mcap-ros2-support)");
        return Ok(());
    }
    let dir = tempfile::tempdir()?;
    let path = dir.path().join("python.mcap");
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/../scripts/write_mcap_ros2.py");
    let out = std::process::Command::new("python3").arg(script).arg(&path).output()?;
    assert!(out.status.success(), "python: {}", String::from_utf8_lossy(&out.stderr));
    let want: serde_json::Value = serde_json::from_slice(&out.stdout)?;
    let log = read_robot_log(&std::fs::read(&path)?, &LogOptions::default())?;
    let f = &log.frames[0];
    assert_eq!(f.stamp_ns, want["stamp_ns"].as_i64().unwrap_or(0));
    let depth: Vec<u16> =
        want["depth_mm"].as_array().into_iter().flatten().filter_map(|v| v.as_u64()).map(|v| v as u16).collect();
    assert_eq!(f.depth.data, DepthData::Millimetres(depth));
    let rgb: Vec<u8> =
        want["rgb"].as_array().into_iter().flatten().filter_map(|v| v.as_u64()).map(|v| v as u8).collect();
    assert_eq!(f.rgb.as_ref().map(|r| r.data.clone()), Some(rgb));
    assert_eq!((f.camera.fx, f.camera.fy, f.camera.cx, f.camera.cy), (525.0, 524.0, 3.5, 2.5));
    assert_eq!(f.camera.distortion, gazepick_core::base::camera::Distortion::PlumbBob([0.01, -0.02, 0.0, 0.0, 0.001]));
    // base_from_optical = base_from_body (interpolated: x 0.11) * body_from_optical.
    let t = f.base_from_camera.ok_or_else(|| anyhow::anyhow!("no TF"))?;
    let q = |v: &serde_json::Value| {
        let a: Vec<f64> = v.as_array().into_iter().flatten().filter_map(|x| x.as_f64()).collect();
        glam::DQuat::from_xyzw(a[0], a[1], a[2], a[3])
    };
    let body = glam::DAffine3::from_rotation_translation(
        q(&want["base_from_body"]["rotation_xyzw"]),
        glam::DVec3::new(0.11, 0.0, 1.2),
    );
    let expect = body * glam::DAffine3::from_quat(q(&want["body_from_optical"]));
    assert!(t.translation.distance(expect.translation) < 1e-9, "{t:?} vs {expect:?}");
    assert!((t.matrix3 - expect.matrix3).to_cols_array().iter().all(|v| v.abs() < 1e-9));
    // Damaged copies of this file (made by other code): errors or frames, never a panic or a
    // huge allocation (a flipped record length once asked mcap::MessageStream for 144 PB; the
    // core's reader caps records at 256 MiB); truncated ones are errors.
    let bytes = std::fs::read(&path)?;
    let mut rng = gazepick_core::base::rng::SplitMix64::new(9);
    for _ in 0..300 {
        let mut b = bytes.clone();
        let at = rng.below(b.len());
        b[at] ^= 1 << rng.below(8);
        let _ = read_robot_log(&b, &LogOptions::default());
    }
    for k in 1..20 {
        let cut = bytes.len() * k / 20;
        assert!(read_robot_log(&bytes[..cut], &LogOptions::default()).is_err(), "cut at {cut} was read");
    }
    Ok(())
}
