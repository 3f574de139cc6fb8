//! End-to-end tests of the `gazepick` binary on inputs built in code (PCD and depth PNG written by
//! the core's own writers from a ray-cast scene), and on bad input.

use std::path::Path;

use gazepick_core::base::cloud::{DepthData, DepthImage};
use gazepick_core::io::pcd::{write_pcd, PcdEncoding};
use gazepick_core::robot::synthetic::{demo_scene, render_cloud};
use serde_json::Value;

mod common;
use common::{fails_with, gazepick, shared_data, stdout_json};

/// `gazepick merge` and `gazepick eval merge` on shards that are not one whole run.
#[path = "cli/merge.rs"]
mod merge;

fn nearest(objects: &[Value], p: glam::DVec3) -> f64 {
    objects
        .iter()
        .map(|o| {
            let c: Vec<f64> = o["center_m"].as_array().expect("center").iter().filter_map(Value::as_f64).collect();
            glam::DVec3::new(c[0], c[1], c[2]).distance(p)
        })
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn demo_finds_every_object_of_the_built_in_scene() {
    let out = gazepick(&["demo"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    for name in ["cereal1", "milk1", "jam1", "tomato-sauce"] {
        let line = text.lines().find(|l| l.starts_with(name)).unwrap_or_else(|| panic!("no line for {name}:\n{text}"));
        let centre_mm: f64 = line.split_whitespace().nth(2).and_then(|s| s.parse().ok()).expect("centre column");
        assert!(centre_mm < 10.0, "{name}: centre off by {centre_mm} mm\n{text}");
    }
    let json = stdout_json(&gazepick(&["demo", "--json"]));
    assert_eq!(json["objects"].as_array().map(Vec::len), Some(4));
}

#[test]
fn estimate_reads_pcd_in_all_encodings_and_prints_the_documented_json() {
    let dir = tempfile::tempdir().expect("tmp");
    let scene = demo_scene();
    let cloud = render_cloud(&scene, 4).expect("render");
    for (enc, name) in
        [(PcdEncoding::Ascii, "a.pcd"), (PcdEncoding::Binary, "b.pcd"), (PcdEncoding::BinaryCompressed, "c.pcd")]
    {
        let path = dir.path().join(name);
        std::fs::write(&path, write_pcd(&cloud, enc)).expect("write");
        let json = stdout_json(&gazepick(&["estimate", path.to_str().expect("utf8"), "--json"]));
        let plane = &json["plane"];
        assert!(plane["normal"][2].as_f64().expect("normal") > 0.999, "{plane}");
        assert!((plane["offset_m"].as_f64().expect("offset") + 0.75).abs() < 0.005);
        assert!(plane["inliers"].as_u64().expect("inliers") > 10_000);
        let objects = json["objects"].as_array().expect("objects");
        assert_eq!(objects.len(), 4, "{name}");
        for o in objects {
            for key in ["id", "center_m", "yaw_rad", "size_m", "shape", "points", "height_m"] {
                assert!(!o[key].is_null(), "{name}: missing {key} in {o}");
            }
        }
        for gt in &scene.objects {
            assert!(nearest(objects, gt.center_m) < 0.01, "{name}: no estimate near {:?}", gt.center_m);
        }
        assert!(json["timing_ms"]["total"].as_f64().expect("timing") > 0.0);
    }
}

#[test]
fn estimate_reads_a_depth_png_with_camera_info_and_pose() {
    let dir = tempfile::tempdir().expect("tmp");
    let scene = demo_scene();
    let render = scene.render(2).expect("render");
    let mm: Vec<u16> = match &render.depth.data {
        DepthData::Metres(m) => m.iter().map(|d| (d * 1000.0).round() as u16).collect(),
        DepthData::Millimetres(v) => v.clone(),
    };
    let png = DepthImage::new(640, 480, DepthData::Millimetres(mm)).expect("img").to_png_mm().expect("png");
    let depth = dir.path().join("depth.png");
    std::fs::write(&depth, png).expect("write");
    let c = scene.camera;
    let info = dir.path().join("camera_info.json");
    std::fs::write(
        &info,
        format!(r#"{{"width":640,"height":480,"distortion_model":"plumb_bob","d":[0,0,0,0,0],"k":[{},0,{},0,{},{},0,0,1]}}"#, c.fx, c.cx, c.fy, c.cy),
    )
    .expect("write");
    let q = glam::DQuat::from_mat3(&scene.base_from_camera.matrix3);
    let t = scene.base_from_camera.translation;
    let pose = dir.path().join("pose.json");
    std::fs::write(
        &pose,
        format!(r#"{{"translation_m":[{},{},{}],"rotation_xyzw":[{},{},{},{}]}}"#, t.x, t.y, t.z, q.x, q.y, q.z, q.w),
    )
    .expect("write");
    let args = [
        "estimate",
        depth.to_str().expect("p"),
        "--camera-info",
        info.to_str().expect("p"),
        "--pose",
        pose.to_str().expect("p"),
        "--json",
    ];
    let json = stdout_json(&gazepick(&args));
    let objects = json["objects"].as_array().expect("objects");
    assert_eq!(objects.len(), 4);
    for gt in &scene.objects {
        // Millimetre quantisation adds to the noise; still well inside a centimetre.
        assert!(nearest(objects, gt.center_m) < 0.012, "no estimate near {:?}", gt.center_m);
    }
    // The same camera as a ROS calibration YAML, and as a CameraInfo message dump.
    let yaml = dir.path().join("xtion.yaml");
    std::fs::write(
        &yaml,
        format!(
            "image_width: 640\nimage_height: 480\ncamera_name: rgb_PS1080_PrimeSense\ncamera_matrix:\n  rows: 3\n  cols: 3\n  data: [{}, 0, {}, 0, {}, {}, 0, 0, 1]\ndistortion_model: plumb_bob\ndistortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0, 0, 0, 0, 0]\n",
            c.fx, c.cx, c.fy, c.cy
        ),
    )
    .expect("write");
    let msg = dir.path().join("msg.yaml");
    std::fs::write(
        &msg,
        format!(
            "height: 480\nwidth: 640\ndistortion_model: plumb_bob\nd:\n- 0.0\n- 0.0\n- 0.0\n- 0.0\n- 0.0\nk:\n- {}\n- 0.0\n- {}\n- 0.0\n- {}\n- {}\n- 0.0\n- 0.0\n- 1.0\n",
            c.fx, c.cx, c.fy, c.cy
        ),
    )
    .expect("write");
    for file in [&yaml, &msg] {
        let json = stdout_json(&gazepick(&[
            "estimate",
            depth.to_str().expect("p"),
            "--camera-info",
            file.to_str().expect("p"),
            "--pose",
            pose.to_str().expect("p"),
            "--json",
        ]));
        assert_eq!(json["objects"].as_array().map(Vec::len), Some(4), "{}", file.display());
    }
    std::fs::write(&yaml, "image_width: 640\nimage_height: 480\ncamera_matrix: {data: [1, 2, 3]}\n").expect("write");
    let out = gazepick(&["estimate", depth.to_str().expect("p"), "--camera-info", yaml.to_str().expect("p")]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("xtion.yaml") && err.contains("camera_matrix.data has 3 values"), "{err}");
    // Without the pose the output is in the camera frame: the table is not horizontal there.
    let json = stdout_json(&gazepick(&args[..4].iter().copied().chain(["--json"]).collect::<Vec<_>>()));
    assert!(json["plane"]["normal"][2].as_f64().expect("n").abs() < 0.9);
}

#[test]
fn bad_inputs_fail_with_clear_errors() {
    let dir = tempfile::tempdir().expect("tmp");
    let p = |name: &str| dir.path().join(name).to_str().expect("utf8").to_string();
    let cloud = render_cloud(&demo_scene(), 1).expect("render");
    let bytes = write_pcd(&cloud, PcdEncoding::BinaryCompressed);
    std::fs::write(p("trunc.pcd"), &bytes[..bytes.len() / 2]).expect("w");
    fails_with(&["estimate", &p("trunc.pcd")], &["trunc.pcd", "binary_compressed"]);
    let text =
        String::from_utf8(write_pcd(&cloud, PcdEncoding::Ascii)).expect("utf8").replace("TYPE F F F", "TYPE F X F");
    std::fs::write(p("type.pcd"), text).expect("w");
    fails_with(&["estimate", &p("type.pcd")], &["type.pcd", "TYPE", "\"X\""]);
    fails_with(&["estimate", &p("missing.pcd")], &["missing.pcd"]);
    std::fs::write(p("x.txt"), "hello").expect("w");
    fails_with(&["estimate", &p("x.txt")], &["x.txt", "unsupported"]);
    // A depth PNG without camera info, and with a camera of the wrong size.
    let png = DepthImage::new(4, 3, DepthData::Millimetres(vec![1000; 12])).expect("img").to_png_mm().expect("png");
    std::fs::write(p("d.png"), png).expect("w");
    fails_with(&["estimate", &p("d.png")], &["--camera-info"]);
    std::fs::write(p("ci.json"), r#"{"width":640,"height":480,"d":[],"k":[500,0,320,0,500,240,0,0,1]}"#).expect("w");
    fails_with(&["estimate", &p("d.png"), "--camera-info", &p("ci.json")], &["4x3", "640x480"]);
    // All-invalid depth, and no plane (a single point).
    let zero =
        DepthImage::new(640, 480, DepthData::Millimetres(vec![0; 640 * 480])).expect("img").to_png_mm().expect("png");
    std::fs::write(p("zero.png"), zero).expect("w");
    fails_with(&["estimate", &p("zero.png"), "--camera-info", &p("ci.json")], &["no valid point"]);
    let one = gazepick_core::base::cloud::PointCloud::unorganized(vec![glam::Vec3::ONE], glam::Vec3::ZERO);
    std::fs::write(p("one.pcd"), write_pcd(&one, PcdEncoding::Ascii)).expect("w");
    fails_with(&["estimate", &p("one.pcd")], &["at least 3 points"]);
    std::fs::write(p("pose.json"), r#"{"translation_m":[0,0,1],"rotation_xyzw":[0,0,0,2]}"#).expect("w");
    fails_with(&["estimate", &p("one.pcd"), "--pose", &p("pose.json")], &["pose.json", "unit quaternion"]);
    assert!(Path::new(&p("one.pcd")).exists(), "inputs are never touched");
}

#[test]
fn generate_writes_logs_previews_and_an_index_and_shards_split_the_work() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().to_str().expect("utf8");
    let run =
        gazepick(&["generate", "--spec", "scenes/occlusion200.toml", "--count", "3", "--out", out, "--shard", "1/2"]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let index: Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("index-1-of-2.json")).expect("index")).expect("json");
    let scenes = index["scenes"].as_array().expect("scenes");
    // Shard 1 of 2 of scenes 0..3 is scene 1 only.
    assert_eq!(scenes.len(), 1);
    assert_eq!(scenes[0]["index"], 1);
    assert_eq!(scenes[0]["objects"].as_array().map(Vec::len), Some(4));
    for key in ["mcap", "preview"] {
        let f = dir.path().join(scenes[0][key].as_str().expect("file name"));
        assert!(std::fs::metadata(&f).expect("written").len() > 10_000, "{}", f.display());
    }
    // The same scene from an unsharded run is bit-identical (same pose hash).
    let dir2 = tempfile::tempdir().expect("tmp");
    let run = gazepick(&[
        "generate",
        "--spec",
        "scenes/occlusion200.toml",
        "--count",
        "2",
        "--out",
        dir2.path().to_str().expect("utf8"),
        "--no-mcap",
    ]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let index2: Value =
        serde_json::from_slice(&std::fs::read(dir2.path().join("index.json")).expect("index")).expect("json");
    assert_eq!(index2["scenes"][1]["pose_hash"], scenes[0]["pose_hash"]);
    assert!(index2["scenes"][1]["mcap"].is_null());
}

#[test]
fn generate_and_eval_reject_bad_specs_with_clear_errors() {
    let dir = tempfile::tempdir().expect("tmp");
    let spec = dir.path().join("bad.toml");
    std::fs::write(&spec, "[objects]\npool = [\"cereal1\", \"toaster\", \"jam1\", \"milk1\"]\n").expect("write");
    let out =
        gazepick(&["generate", "--spec", spec.to_str().expect("utf8"), "--out", dir.path().to_str().expect("utf8")]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.toml") && err.contains("\"toaster\""), "{err}");
    std::fs::write(&spec, "[objects]\ncount = 40\n").expect("write");
    let out = gazepick(&["eval", "shape", "--spec", spec.to_str().expect("utf8")]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.code() == Some(1) && err.contains("objects.count") && err.contains("40"), "{err}");
    let out = gazepick(&["generate", "--spec", "no/such.toml", "--out", dir.path().to_str().expect("utf8")]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.code() == Some(1) && err.contains("no/such.toml"), "{err}");
    let out = gazepick(&["generate", "--out", dir.path().to_str().expect("utf8"), "--shard", "2/2"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.code() == Some(1) && err.contains("--shard"), "{err}");
}

#[test]
fn eval_shape_prints_the_documented_json() {
    let out = gazepick(&["eval", "shape", "--spec", "scenes/occlusion200.toml", "--count", "3", "--json"]);
    let json = stdout_json(&out);
    assert_eq!(json["scenes"], 3);
    let mean = json["mean_shape_error_m"].as_f64().expect("mean");
    assert!(mean > 0.0 && mean < 0.02, "{mean}");
    let cats = json["per_category"].as_object().expect("per_category");
    assert!(!cats.is_empty());
    for (name, c) in cats {
        assert!(c["shape_error_m"].is_f64(), "{name}: {c}");
    }
    // Another seed draws other scenes.
    let other = stdout_json(&gazepick(&[
        "eval",
        "shape",
        "--spec",
        "scenes/occlusion200.toml",
        "--count",
        "3",
        "--seed",
        "5",
        "--json",
    ]));
    assert_ne!(other["mean_shape_error_m"], json["mean_shape_error_m"]);
}

#[test]
fn demo_on_a_generated_scene_finds_every_object() {
    let out = gazepick(&["demo", "--sim", "--seed", "3"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    let rows: Vec<&str> = text.lines().skip_while(|l| !l.starts_with("object")).skip(1).collect();
    assert_eq!(rows.len(), 4, "{text}");
    for row in rows {
        let surface_mm: f64 = row.split_whitespace().last().and_then(|s| s.parse().ok()).unwrap_or(f64::MAX);
        assert!(surface_mm < 10.0, "{row}\n{text}");
    }
}

#[test]
fn dataset_index_matches_the_files_and_is_deterministic() {
    let dir = tempfile::tempdir().expect("tempdir");
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    for out in [&a, &b] {
        let run = gazepick(&["dataset", "--count", "4", "--seed", "5", "--out", out.to_str().unwrap_or_default()]);
        assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    }
    let index = std::fs::read_to_string(a.join("index.jsonl")).expect("index.jsonl");
    let records: Vec<Value> = index.lines().map(|l| serde_json::from_str(l).expect("a JSON line")).collect();
    let files: Vec<_> = std::fs::read_dir(a.join("crops")).expect("crops/").collect();
    assert_eq!(records.len(), files.len(), "one index line per crop file");
    for r in &records {
        let f = r["file"].as_str().expect("file");
        assert!(a.join(f).is_file(), "{f} listed but missing");
        assert!(["robot", "glasses"].contains(&r["camera"].as_str().unwrap_or_default()));
        assert!(r["object"].is_string() && r["scene_seed"].is_u64() && r["crop_box_px"].is_array());
        if r["camera"] == "glasses" {
            assert!(r["gaze_px"].is_array() && r["target_fraction"].is_number());
        }
    }
    let robot = records.iter().filter(|r| r["camera"] == "robot").count();
    let glasses = records.iter().filter(|r| r["camera"] == "glasses").count();
    // Six objects per scene (scenes/dataset.toml): a plain and a masked robot crop each, and two
    // wearer trials of one glasses crop each unless the gaze left the image.
    assert_eq!(robot, 4 * 6 * 2);
    assert!((40..=48).contains(&glasses), "{glasses} glasses crops");
    let summary: Value =
        serde_json::from_slice(&std::fs::read(a.join("dataset.json")).expect("dataset.json")).expect("json");
    let counted: u64 = summary["crops"].as_object().expect("crops").values().filter_map(Value::as_u64).sum();
    assert_eq!(counted as usize, records.len());
    // Held-out objects never appear in train or val scenes.
    let held: Vec<&str> = summary["held_out"].as_array().expect("held_out").iter().filter_map(Value::as_str).collect();
    assert!(records.iter().all(|r| r["split"] == "test" || !held.contains(&r["object"].as_str().unwrap_or_default())));
    // Same seed, same bytes.
    assert_eq!(index, std::fs::read_to_string(b.join("index.jsonl")).expect("index b"));
    for r in records.iter().step_by(7) {
        let f = r["file"].as_str().expect("file");
        assert_eq!(std::fs::read(a.join(f)).ok(), std::fs::read(b.join(f)).ok(), "{f} differs");
    }
}

#[test]
fn generate_with_a_wearer_writes_glasses_topics_and_a_pupil_export() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().to_str().unwrap_or_default();
    let run = gazepick(&[
        "generate",
        "--count",
        "1",
        "--seed",
        "3",
        "--out",
        out,
        "--wearer",
        "--pupil",
        "--frame-step",
        "15",
    ]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let p = dir.path();
    assert!(p.join("scene_00000_trial.png").is_file());
    for f in ["gaze.csv", "world_timestamps.csv", "fixations.csv", "blinks.csv", "scene_camera.json", "info.json"] {
        assert!(p.join("scene_00000_pupil").join(f).is_file(), "{f} missing");
    }
    let pngs = std::fs::read_dir(p.join("scene_00000_pupil/frames")).expect("frames/").count();
    assert!(pngs >= 2, "{pngs} frames");
    let index: Value = serde_json::from_slice(&std::fs::read(p.join("index.json")).expect("index")).expect("json");
    let trial = &index["scenes"][0]["trial"];
    assert!(trial["samples"].as_u64().unwrap_or(0) > 200, "{trial}");
    assert_eq!(trial["frames"].as_u64(), Some(pngs as u64));
    // The export reads back as a recording: our detector against the planned fixations.
    let export = p.join("scene_00000_pupil");
    let run = gazepick(&["eval", "fixations", export.to_str().unwrap_or_default(), "--json"]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let a = stdout_json(&run);
    assert!(a["reference"].as_u64().unwrap_or(0) >= 3, "{a}");
    assert!(a["detected"].as_u64().unwrap_or(0) >= 1 && a["f1"].is_number(), "{a}");
    // An out-of-range target is an error naming the value (in a fresh folder: this one is used).
    let fresh = dir.path().join("fresh");
    let fresh = fresh.to_str().unwrap_or_default();
    fails_with(
        &["generate", "--count", "1", "--out", fresh, "--wearer", "--target", "9", "--no-mcap"],
        &["--target 9", "4 objects"],
    );
}

#[test]
fn eval_fixations_on_the_real_neon_recording() {
    let Some(dir) = shared_data("neon-demo", "gaze ps1.raw") else { return };
    let run = gazepick(&["eval", "fixations", dir.to_str().unwrap_or_default(), "--json"]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let a = stdout_json(&run);
    assert_eq!(a["reference"], 23);
    assert!(a["f1"].as_f64().unwrap_or(0.0) >= 0.8, "{a}");
    assert!(a["onset_error_ms"].as_f64().unwrap_or(f64::NAN) < 50.0, "{a}");
    assert!(a["detected"].is_u64());
    fails_with(&["eval", "fixations", "/nonexistent/recording"], &["/nonexistent/recording", "No such file"]);
}

/// `gazepick eval wearer` on the real Neon recording: its own statistics as measured on
/// 2026-12-18, and a KS statistic per quantity against generated trials of the Neon profile.
#[test]
fn eval_wearer_holds_the_simulated_wearer_against_the_real_recording() {
    let Some(dir) = shared_data("neon-demo", "gaze ps1.raw") else { return };
    let run = gazepick(&["eval", "wearer", dir.to_str().unwrap_or_default(), "--count", "24", "--json"]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let v = stdout_json(&run);
    assert_eq!(v["profile"], "neon");
    let q = |name: &str| {
        v["quantities"].as_array().into_iter().flatten().find(|q| q["quantity"] == name).cloned().unwrap_or_default()
    };
    let fixations = q("fixation_ms");
    assert_eq!(fixations["real"]["n"], 23, "{v}");
    assert!((fixations["real"]["median"].as_f64().unwrap_or(0.0) - 245.1).abs() < 0.5, "{v}");
    let noise = q("fixation_noise_deg");
    assert!((noise["real"]["median"].as_f64().unwrap_or(0.0) - 0.46).abs() < 0.02, "{v}");
    assert!((v["blinks_per_min"]["real"].as_f64().unwrap_or(0.0) - 13.4).abs() < 0.1, "{v}");
    // The wearer model against the real recording (issue 28's target: KS <= 0.3 for fixation
    // durations, saccade amplitudes and in-fixation noise; 24 trials, ~130 fixations).
    for name in ["fixation_ms", "saccade_deg", "saccade_peak_deg_s", "fixation_noise_deg"] {
        let ks = q(name)["ks"].as_f64().unwrap_or(f64::NAN);
        assert!((0.0..=0.3).contains(&ks), "{name}: KS {ks}: {v}");
        assert!(q(name)["simulated"]["n"].as_u64().is_some_and(|n| n > 80), "{name}: {v}");
    }
    let blinks = v["blinks_per_min"]["simulated"].as_f64().unwrap_or(0.0);
    assert!((8.0..=20.0).contains(&blinks), "simulated blinks {blinks} a minute (real 13.4): {v}");
}

#[test]
fn estimate_and_inspect_read_an_mcap_log() {
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().to_str().unwrap_or_default();
    let run = gazepick(&["generate", "--count", "1", "--seed", "7", "--out", out]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let log = dir.path().join("scene_00000.mcap");
    let log = log.to_str().unwrap_or_default();
    let index: Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("index.json")).expect("index")).expect("json");
    let objects = index["scenes"][0]["objects"].as_array().expect("objects").len();
    // The estimate is in base_link (TF from the log): the table is horizontal, 0.72-0.78 m up.
    let est = stdout_json(&gazepick(&["estimate", log, "--json"]));
    assert_eq!(est["objects"].as_array().map(Vec::len), Some(objects), "{est}");
    let n = &est["plane"]["normal"];
    assert!(n[2].as_f64().unwrap_or(0.0) > 0.999, "{n}");
    let height = -est["plane"]["offset_m"].as_f64().unwrap_or(0.0);
    assert!((0.7..0.8).contains(&height), "table at {height} m");
    // --at picks the nearest frame; the only one here.
    let at = stdout_json(&gazepick(&["estimate", log, "--at", "0.5", "--json"]));
    assert_eq!(at["objects"].as_array().map(Vec::len), Some(objects));
    fails_with(&["estimate", log, "--depth-topic", "/nope"], &["/nope", "no depth images", "/xtion/depth/image_raw"]);
    // inspect: topics, types, counts, camera models, TF frames.
    let info = stdout_json(&gazepick(&["inspect", log, "--json"]));
    assert_eq!(info["kind"], "mcap");
    let topics = info["topics"].as_array().expect("topics");
    let depth = topics.iter().find(|t| t["topic"] == "/xtion/depth/image_raw").expect("depth topic");
    assert_eq!(depth["schema"], "sensor_msgs/msg/Image");
    assert_eq!(depth["detail"]["encoding"], "16UC1");
    let cam = topics.iter().find(|t| t["topic"] == "/xtion/rgb/camera_info").expect("camera info");
    assert_eq!(cam["detail"]["fx"], 543.0);
    assert!(info["transforms"].as_array().expect("tf").iter().any(|t| t == "base_link -> xtion_rgb_frame"));
    let text = gazepick(&["inspect", log]);
    assert!(String::from_utf8_lossy(&text.stdout).contains("/xtion/rgb/image_raw"));
    // A truncated log is an error naming the file.
    let bytes = std::fs::read(log).expect("log");
    let cut = dir.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).expect("write");
    fails_with(&["estimate", cut.to_str().unwrap_or_default()], &["cut.mcap"]);
    fails_with(&["inspect", cut.to_str().unwrap_or_default()], &["cut.mcap"]);
}

#[test]
fn demo_gaze_identifies_objects_of_a_generated_scene() {
    let v = stdout_json(&gazepick(&["demo", "--gaze", "--seed", "1", "--json"]));
    let trials = v["trials"].as_array().expect("trials");
    assert_eq!(v["objects"], 4);
    assert!(!trials.is_empty());
    for t in trials {
        assert!(t["target"].is_string() && t["confidence"].as_f64().is_some_and(|c| (0.0..=1.0).contains(&c)));
        assert!(t["superquadric"]["size_m"].is_array());
        assert!(t["probability"].as_f64().is_some_and(|p| p > 0.0 && p < 1.0), "the committed confidence model: {t}");
        assert!(t["action"] == "pick" || t["action"] == "ask");
    }
    let picked: Vec<&Value> = trials.iter().filter(|t| t["action"] == "pick").collect();
    assert_eq!(v["picked"], picked.len());
    assert!(picked.iter().all(|t| t["probability"].as_f64() >= Some(0.9)), "picks clear the threshold: {v}");
    // The counts agree with the rows; seed 1 is one of the easier scenes (3 of 4 measured with
    // the committed model, 4 of 4 with the first one).
    let right = trials.iter().filter(|t| t["right"] == true).count();
    assert_eq!(v["right"], right);
    assert!(right >= 2, "{v}");
}
