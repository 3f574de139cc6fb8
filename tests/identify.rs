//! End to end: generated scenes -> MCAP logs (robot RGB-D + glasses video + gaze) -> `gazepick
//! run` -> the chosen object against the ground truth in the same log; both arrival orders; the
//! Foxglove annotations; and bad logs (topics missing, gaze never worn or outside the image, no
//! object on the table, truncated).

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use gazepick_core::io::mcapread::{for_each_message, MAX_RECORD_BYTES};
use serde_json::Value;

mod common;
use common::{gazepick, generate_logs, rewrite, run_json, s};

const SCENES: usize = 8;

/// Logs generated once per test run, each trial also as a Pupil Cloud export.
fn logs() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| generate_logs("identify_logs", SCENES, true))
}

fn log(i: usize) -> PathBuf {
    logs().join(format!("scene_{i:05}.mcap"))
}

/// The JSON payloads of a topic.
fn json_on(path: &Path, topic: &str) -> Vec<Value> {
    let bytes = std::fs::read(path).expect("read log");
    gazepick_core::io::log::messages_on(&bytes, topic)
        .expect("messages")
        .iter()
        .map(|m| serde_json::from_slice(m).expect("json"))
        .collect()
}

fn vec3(v: &Value) -> glam::DVec3 {
    let c: Vec<f64> = v.as_array().expect("xyz").iter().filter_map(Value::as_f64).collect();
    glam::DVec3::new(c[0], c[1], c[2])
}

/// The answer to the trigger during the trial's dwell, and whether its best candidate is the
/// ground-truth target (matched by superquadric centre within 5 cm).
fn on_target(path: &Path, report: &Value) -> Option<(bool, bool)> {
    let trial = &json_on(path, "/gazepick/trial")[0];
    let truth = &json_on(path, "/gazepick/ground_truth")[0];
    let dwell: Vec<i64> = trial["dwell_ns"].as_array()?.iter().filter_map(Value::as_i64).collect();
    let target = trial["target"].as_u64()? as usize;
    let target_c = vec3(&truth["objects"][target]["superquadric"]["center_m"]);
    let a = report["answers"].as_array()?.iter().find(|a| {
        let t = a["trigger"]["stamp_ns"].as_i64().unwrap_or(-1);
        t >= dwell[0] && t <= dwell[1]
    })?;
    let best = a["outcome"]["best"]["id"].as_u64()? as usize;
    let objects = report["estimates"][0]["objects"].as_array()?;
    let o = objects.iter().find(|o| o["id"].as_u64() == Some(best as u64))?;
    let right = vec3(&o["superquadric"]["center_m"]).distance(target_c) <= 0.05;
    let sure = a["outcome"]["unsure"].is_null();
    Some((right, sure))
}

#[test]
fn run_identifies_the_gazed_object_in_generated_logs() {
    let (mut answered, mut right, mut sure_right, mut sure) = (0, 0, 0, 0);
    for i in 0..SCENES {
        // A fixed estimate latency (100 ms; ~20 ms measured here): the order below must not
        // depend on how loaded the machine is (CI failed on the measured one under load).
        let report = run_json(&[s(&log(i)), "--robot-latency-ms", "100"]);
        assert_eq!(report["embedder"], "siamese-mobilenetv2", "the committed model is the default");
        assert_eq!(report["estimates"].as_array().map(Vec::len), Some(1));
        for a in report["answers"].as_array().expect("answers") {
            assert!(a["glasses_crops"].as_u64().expect("crops") >= 1);
            assert_eq!(a["waited_for_estimate"], false, "the robot frame comes first in these logs");
            let c = a["outcome"]["confidence"].as_f64().expect("confidence");
            assert!((0.0..=1.0).contains(&c));
        }
        if let Some((r, su)) = on_target(&log(i), &report) {
            answered += 1;
            right += usize::from(r);
            sure += usize::from(su);
            sure_right += usize::from(r && su);
        }
    }
    eprintln!("{answered} of {SCENES} trials answered during the dwell, {right} right ({sure} sure, {sure_right} of them right)");
    // Measured on these 8 logs: all 8 answered (head-motion compensated), see docs/BENCHMARKS.md.
    assert!(answered >= 7, "only {answered} of {SCENES} trials got a trigger during the dwell");
    // Four objects per table: chance is 2 of 8; the baseline's top-1 is ~0.55 over 800 trials.
    assert!(right >= 3, "only {right} of {answered} answers chose the gazed object");
}

/// Gaze snapping on real logs: with `--snap-px` some crops are recentred off the measured gaze
/// (onto the object beside it), every trigger is still answered, and off (the default) every crop
/// is centred on the gaze unless the frame's edge shifted it.
#[test]
fn snapping_recentres_crops_and_answers_every_trigger() {
    let centred = |c: &Value| {
        let g: Vec<f64> = c["gaze_px"].as_array().expect("gaze").iter().filter_map(Value::as_f64).collect();
        let b: Vec<f64> = c["box_px"].as_array().expect("box").iter().filter_map(Value::as_f64).collect();
        let inner = b[0] > 0.0 && b[1] > 0.0 && b[2] < 1088.0 && b[3] < 1080.0;
        !inner || ((b[0] + b[2]) / 2.0 - g[0].round()).abs() <= 1.0 && ((b[1] + b[3]) / 2.0 - g[1].round()).abs() <= 1.0
    };
    let (mut moved, mut crops) = (0, 0);
    for i in 0..SCENES {
        let plain = run_json(&[s(&log(i))]);
        let snapped = run_json(&[s(&log(i)), "--snap-px", "40"]);
        let (a, b) = (plain["answers"].as_array().expect("answers"), snapped["answers"].as_array().expect("answers"));
        assert_eq!(a.len(), b.len(), "log {i}: snapping must not lose a trigger");
        for c in a.iter().flat_map(|x| x["crops"].as_array().expect("crops")) {
            assert!(centred(c), "log {i}: unsnapped crop {c} is not centred on its gaze");
        }
        for c in b.iter().flat_map(|x| x["crops"].as_array().expect("crops")) {
            crops += 1;
            moved += usize::from(!centred(c));
        }
    }
    eprintln!("snapping moved {moved} of {crops} crops");
    assert!(moved > 0 && moved < crops, "snapping moved {moved} of {crops} crops");
}

/// Localising the glasses on real logs (`--localize`): every trigger is still answered and says
/// what the step found; for the triggers during the wearer's dwell, the poses found are where
/// the log's /tf puts the glasses (the simulator writes the true head pose there; the step uses
/// only its rotation, for gravity). Triggers on room points while walking see no table.
#[test]
fn localizing_the_glasses_answers_every_trigger_and_finds_where_they_are() {
    use gazepick_core::io::log::{read_glasses_log, read_robot_log, GlassesOptions, LogOptions};
    let (mut dwell, mut posed, mut errors) = (0, 0, Vec::new());
    for i in 0..SCENES {
        let plain = run_json(&[s(&log(i))]);
        let located = run_json(&[s(&log(i)), "--localize"]);
        let (a, b) = (plain["answers"].as_array().expect("answers"), located["answers"].as_array().expect("answers"));
        assert_eq!(a.len(), b.len(), "log {i}: localising must not lose a trigger");
        let objects = located["estimates"][0]["crops"].as_u64().expect("crops") as usize;
        for x in b {
            let l = &x["localized"];
            assert!(l.is_object(), "log {i}: an answer without the localisation step: {x}");
            let gaze = l["gaze"].as_array().expect("gaze");
            assert_eq!(gaze.len(), objects);
            // With a pose, every object in view says how far the gaze is from its visible part.
            for g in gaze.iter().filter(|g| !g.is_null()) {
                assert!(l["pose"].is_object(), "log {i}: gaze geometry without a pose: {l}");
                assert!(g["distance_px"].as_f64().is_some_and(|d| d >= 0.0), "log {i}: {g}");
                assert!(
                    g["centre_distance_px"]
                        .as_f64()
                        .is_some_and(|d| d >= g["distance_px"].as_f64().unwrap_or(0.0) - 1.0),
                    "log {i}: {g}"
                );
            }
        }
        let trial = &json_on(&log(i), "/gazepick/trial")[0];
        let span: Vec<i64> = trial["dwell_ns"].as_array().expect("dwell").iter().filter_map(Value::as_i64).collect();
        let Some(x) = b.iter().find(|x| (span[0]..=span[1]).contains(&x["trigger"]["stamp_ns"].as_i64().unwrap_or(-1)))
        else {
            continue;
        };
        dwell += 1;
        let Some(p) = x["localized"]["pose"]["position_m"].as_array() else { continue };
        posed += 1;
        let c: Vec<f64> = p.iter().filter_map(Value::as_f64).collect();
        let bytes = std::fs::read(log(i)).expect("read log");
        let tf = read_robot_log(&bytes, &LogOptions::default()).expect("robot log").tf;
        let glasses = read_glasses_log(&bytes, &GlassesOptions::default()).expect("glasses log");
        // The trigger frame: the last crop's frame at or before the trigger.
        let stamp =
            x["crops"].as_array().expect("crops").iter().filter_map(|c| c["stamp_ns"].as_i64()).max().expect("stamp");
        let truth = tf.lookup("base_link", &glasses.frame_id, stamp).expect("glasses on /tf").translation;
        errors.push(glam::DVec3::new(c[0], c[1], c[2]).distance(truth));
    }
    errors.sort_by(f64::total_cmp);
    eprintln!("{posed} of {dwell} dwell answers localised the glasses; position errors (m): {errors:.3?}");
    // `--alternatives 3` writes the three hypotheses the pose was chosen among, with their fits.
    let (mut chosen, mut listed) = (0, 0);
    for i in 0..SCENES {
        let v = run_json(&[s(&log(i)), "--localize", "--alternatives", "3"]);
        for x in v["answers"].as_array().expect("answers") {
            let l = &x["localized"];
            let alts = l["alternatives"].as_array().map_or(&[][..], |a| a.as_slice());
            assert!(alts.len() <= 3, "log {i}: {} alternatives", alts.len());
            for a in alts {
                let f = &a["fit"];
                for k in ["precision", "recall", "f1"] {
                    assert!(f[k].as_f64().is_some_and(|x| (0.0..=1.0).contains(&x)), "log {i}: {f}");
                }
                assert!(a["gaze"].is_array() && a["pose"]["position_m"].is_array(), "log {i}: {a}");
            }
            listed += alts.len();
            if l["pose"].is_object() {
                assert!(alts.iter().any(|a| a["pose"] == l["pose"]), "log {i}: the pose is not among {alts:?}");
                chosen += 1;
            }
        }
        if chosen > 0 && listed > chosen {
            break;
        }
    }
    assert!(chosen > 0 && listed > chosen, "{chosen} poses among {listed} alternatives");
    // Measured on these logs: 5 of 8 localised (4 before the pose was chosen by its
    // silhouettes), three of them within 15 cm (docs/BENCHMARKS.md, "Localising the glasses"). A pose from a broken solver lands within 15 cm of the truth by
    // chance about never.
    let close = errors.iter().filter(|&&e| e < 0.15).count();
    assert!(close >= 2, "{close} of {posed} poses ({dwell} dwell answers) within 15 cm: {errors:.3?}");
}

#[test]
fn a_trigger_before_the_estimate_waits_and_gets_the_same_answer() {
    let l = log(1);
    let now = run_json(&[s(&l)]);
    let late = run_json(&[s(&l), "--robot-delay-ms", "60000"]);
    let a = now["answers"].as_array().expect("answers");
    let b = late["answers"].as_array().expect("answers");
    assert!(!a.is_empty());
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(b) {
        assert_eq!(y["waited_for_estimate"], true);
        assert!(y["waited_ms"].as_f64().expect("waited") > 1000.0);
        assert_eq!(x["trigger"], y["trigger"]);
        assert_eq!(x["outcome"], y["outcome"], "the order must not change the answer");
    }
}

#[test]
fn the_glasses_side_can_come_from_a_pupil_cloud_export() {
    let l = log(3);
    let export = logs().join("scene_00003_pupil");
    let from_log = run_json(&[s(&l)]);
    let from_export = run_json(&[s(&l), "--glasses", s(&export)]);
    assert!(from_export["gaze_topic"].as_str().is_some_and(|t| t.contains("Pupil Cloud export")));
    assert_eq!(from_export["glasses_frames"], from_log["glasses_frames"]);
    assert_eq!(from_export["gaze"]["samples"], from_log["gaze"]["samples"]);
    assert!(!from_export["answers"].as_array().expect("answers").is_empty());
    // A shifted clock moves every trigger by the offset.
    let shifted = run_json(&[s(&l), "--glasses", s(&export), "--glasses-offset-ms", "-250"]);
    let t = |v: &Value| v["answers"][0]["trigger"]["stamp_ns"].as_i64().expect("stamp");
    assert_eq!(t(&from_export) - t(&shifted), 250_000_000);
    // A frames folder that does not match the timestamps is refused, naming both counts.
    let dir = tempfile::tempdir().expect("tmp");
    let copy = dir.path().join("export");
    std::fs::create_dir_all(copy.join("frames")).expect("mkdir");
    for e in std::fs::read_dir(&export).expect("ls").flatten() {
        if e.path().is_file() {
            std::fs::copy(e.path(), copy.join(e.file_name())).expect("cp");
        }
    }
    let frames: Vec<_> = std::fs::read_dir(export.join("frames")).expect("ls").flatten().collect();
    for e in frames.iter().skip(1) {
        std::fs::copy(e.path(), copy.join("frames").join(e.file_name())).expect("cp");
    }
    fails(&["run", s(&l), "--glasses", s(&copy)], 1, &["scene frames in frames/", "world timestamps"]);
}

#[test]
fn colour_at_another_resolution_than_depth_is_mapped_through_its_own_camera_info() {
    use gazepick_core::io::ros2::Image;
    // The log's colour image halved (2x2 mean) with its camera info to match: depth is no longer
    // registered to colour, and masks must land on the colour pixels through its own intrinsics.
    let dir = tempfile::tempdir().expect("tmp");
    let (l, half) = (log(4), dir.path().join("half.mcap"));
    rewrite(
        &l,
        &half,
        |topic, data| match topic {
            "/xtion/rgb/image_raw" => {
                let img = gazepick_core::io::log::image_from_cdr(data).expect("image");
                let (w, h) = (img.width / 2, img.height / 2);
                let px = |x: u32, y: u32, c: u32| u32::from(img.data[((y * img.width + x) * 3 + c) as usize]);
                let mut out = Vec::with_capacity((w * h * 3) as usize);
                for y in 0..h {
                    for x in 0..w {
                        for c in 0..3 {
                            let sum = px(2 * x, 2 * y, c)
                                + px(2 * x + 1, 2 * y, c)
                                + px(2 * x, 2 * y + 1, c)
                                + px(2 * x + 1, 2 * y + 1, c);
                            out.push((sum / 4) as u8);
                        }
                    }
                }
                Some(Image { width: w, height: h, step: 3 * w, data: out, ..img }.encode())
            }
            "/xtion/rgb/camera_info" => {
                let mut c = gazepick_core::io::log::camera_info_from_cdr(data).expect("info");
                let [fx, _, cx, _, fy, cy, ..] = c.k;
                let (cx, cy) = ((cx + 0.5) / 2.0 - 0.5, (cy + 0.5) / 2.0 - 0.5);
                c.k = [fx / 2.0, 0.0, cx, 0.0, fy / 2.0, cy, 0.0, 0.0, 1.0];
                c.p = [fx / 2.0, 0.0, cx, 0.0, 0.0, fy / 2.0, cy, 0.0, 0.0, 0.0, 1.0, 0.0];
                (c.width, c.height) = (c.width / 2, c.height / 2);
                Some(c.encode())
            }
            _ => Some(data.to_vec()),
        },
        None,
    );
    let full = run_json(&[s(&l)]);
    let halved = run_json(&[s(&half)]);
    // The robot's geometry comes from depth alone: unchanged.
    assert_eq!(full["estimates"][0]["objects"], halved["estimates"][0]["objects"]);
    let boxes = |v: &Value| -> Vec<[f64; 4]> {
        v["estimates"][0]["masks"]
            .as_array()
            .expect("masks")
            .iter()
            .map(|m| ["u0", "v0", "u1", "v1"].map(|k| m["box_px"][k].as_f64().expect("box")))
            .collect()
    };
    for (a, b) in boxes(&full).iter().zip(boxes(&halved)) {
        for k in 0..4 {
            assert!((a[k] / 2.0 - b[k]).abs() <= 1.5, "box {a:?} halved is not {b:?}");
        }
    }
    assert!(!halved["answers"].as_array().expect("answers").is_empty());
}

#[test]
fn annotate_writes_the_log_and_foxglove_results() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("annotated.mcap");
    let l = log(2);
    let text = gazepick(&["run", s(&l), "--annotate", s(&out)]);
    assert!(text.status.success(), "{}", String::from_utf8_lossy(&text.stderr));
    let stdout = String::from_utf8_lossy(&text.stdout);
    assert!(stdout.contains("robot frame at") && stdout.contains("trigger 1 at"), "{stdout}");
    let count = |p: &Path| {
        let bytes = std::fs::read(p).expect("read");
        let mut topics = std::collections::BTreeMap::<String, (String, usize)>::new();
        for_each_message(&bytes, MAX_RECORD_BYTES, |m| {
            let e = topics.entry(m.channel.topic.clone()).or_insert((m.channel.schema_name.clone(), 0));
            e.1 += 1;
            if m.channel.message_encoding == "json" {
                serde_json::from_slice::<Value>(m.data).map_err(|e| gazepick_core::Error::Log {
                    topic: m.channel.topic.clone(),
                    message: e.to_string(),
                })?;
            }
            Ok(())
        })
        .expect("readable");
        topics
    };
    let (input, annotated) = (count(&l), count(&out));
    for (topic, n) in &input {
        assert_eq!(annotated.get(topic), Some(n), "{topic} copied");
    }
    let answers = json_on(&out, "/gazepick/answers");
    assert!(!answers.is_empty());
    for (topic, schema) in [
        ("/gazepick/robot/annotations", "foxglove.ImageAnnotations"),
        ("/gazepick/scene", "foxglove.SceneUpdate"),
        ("/glasses/scene/annotations", "foxglove.ImageAnnotations"),
        ("/gazepick/robot/masks", "sensor_msgs/msg/Image"),
    ] {
        assert_eq!(annotated.get(topic).map(|t| t.0.as_str()), Some(schema), "{topic}");
    }
    // One robot annotation per robot frame plus one per answer; the scene shows every object.
    assert_eq!(annotated["/gazepick/robot/annotations"].1, 1 + answers.len());
    let scene = &json_on(&out, "/gazepick/scene")[0];
    let report = run_json(&[s(&l)]);
    assert_eq!(scene["entities"].as_array().map(Vec::len), report["estimates"][0]["objects"].as_array().map(Vec::len));
    assert!(!Path::new(&out.with_extension("partial")).exists());
}

fn gaze_map(f: impl Fn(&mut gazepick_core::io::ros2::Gaze)) -> impl FnMut(&str, &[u8]) -> Option<Vec<u8>> {
    move |topic, data| {
        if topic != "/glasses/gaze" {
            return Some(data.to_vec());
        }
        let mut g = gazepick_core::io::log::gaze_from_cdr(data).expect("gaze");
        f(&mut g);
        Some(g.encode())
    }
}

fn fails(args: &[&str], code: i32, needles: &[&str]) {
    let out = gazepick(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(code), "{args:?}: {err}");
    for n in needles {
        assert!(err.contains(n), "expected {n:?} in {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

#[test]
fn bad_logs_get_clear_messages_and_documented_exit_codes() {
    let dir = tempfile::tempdir().expect("tmp");
    let p = |n: &str| dir.path().join(n);
    let l = log(0);
    // No robot topics.
    rewrite(&l, &p("glasses_only.mcap"), |t, d| (!t.starts_with("/xtion")).then(|| d.to_vec()), None);
    fails(
        &["run", s(&p("glasses_only.mcap"))],
        1,
        &["glasses_only.mcap", "robot side", "no depth images", "/glasses/gaze"],
    );
    // No gaze, no glasses video.
    rewrite(&l, &p("no_gaze.mcap"), |t, d| (t != "/glasses/gaze").then(|| d.to_vec()), None);
    fails(&["run", s(&p("no_gaze.mcap"))], 1, &["no_gaze.mcap", "glasses side", "no gaze"]);
    // A latency that is not a duration.
    fails(&["run", s(&l), "--robot-latency-ms=-5"], 1, &["robot latency (ms)", "-5", ">= 0"]);
    rewrite(&l, &p("no_video.mcap"), |t, d| (t != "/glasses/scene/image").then(|| d.to_vec()), None);
    fails(&["run", s(&p("no_video.mcap"))], 1, &["no glasses scene images"]);
    // Never worn, and gaze outside the scene image: read fine, no trigger (exit 3).
    rewrite(&l, &p("not_worn.mcap"), gaze_map(|g| g.worn = false), None);
    fails(&["run", s(&p("not_worn.mcap"))], 3, &["no trigger answered", "0 worn"]);
    rewrite(&l, &p("outside.mcap"), gaze_map(|g| g.x_px += 5000.0), None);
    fails(&["run", s(&p("outside.mcap"))], 3, &["no trigger answered", "0 inside the 1088x1080 scene image"]);
    // Zero objects on the table: robot topics from an empty table, glasses from the trial.
    let empty = dir.path().join("empty");
    let spec = dir.path().join("empty.toml");
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/occlusion200.toml")).expect("spec");
    let text = text.replace("count = 4", "count = 0").replace("min_occluded = 2", "min_occluded = 0");
    std::fs::write(&spec, text).expect("w");
    let g = gazepick(&["generate", "--spec", s(&spec), "--count", "1", "--out", s(&empty)]);
    assert!(g.status.success(), "{}", String::from_utf8_lossy(&g.stderr));
    let take: &dyn Fn(&str) -> bool = &|t: &str| t.starts_with("/xtion") || t == "/tf_static";
    rewrite(
        &l,
        &p("no_objects.mcap"),
        |t, d| (!(t.starts_with("/xtion") || t == "/tf_static")).then(|| d.to_vec()),
        Some((&empty.join("scene_00000.mcap"), take)),
    );
    fails(&["run", s(&p("no_objects.mcap"))], 4, &["no object on the table"]);
    let out = gazepick(&["run", s(&p("no_objects.mcap")), "--json"]);
    let v: Value = serde_json::from_slice(&out.stdout).expect("json even then");
    assert!(v["answers"].as_array().is_some_and(|a| a.iter().all(|a| a["outcome"]["kind"] == "no_objects")));
    // Truncated and corrupt logs.
    let bytes = std::fs::read(&l).expect("read");
    std::fs::write(p("trunc.mcap"), &bytes[..bytes.len() / 3]).expect("w");
    fails(&["run", s(&p("trunc.mcap"))], 1, &["trunc.mcap"]);
    fails(&["run", s(&p("missing.mcap"))], 1, &["missing.mcap"]);
    fails(&["run", s(&l), "--embedder", "resnet"], 1, &["--embedder", "resnet", "colour-texture"]);
    // Model files: missing, garbage, or disagreeing with their card.
    fails(&["run", s(&l), "--model", s(&p("none.onnx"))], 1, &["--model", "none.json"]);
    std::fs::write(p("junk.onnx"), b"not a model").expect("w");
    let card = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/siamese-mobilenetv2.json");
    let card_text = std::fs::read_to_string(&card).expect("card");
    std::fs::write(p("junk.json"), &card_text).expect("w");
    fails(&["run", s(&l), "--model", s(&p("junk.onnx"))], 1, &["junk.onnx: graph:"]);
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("models/siamese-mobilenetv2.onnx");
    std::fs::copy(&model, p("wrong.onnx")).expect("copy");
    let v: Value = serde_json::from_str(&card_text).expect("card json");
    let wrong = card_text.replacen(&format!("\"dim\": {}", v["dim"]), "\"dim\": 7", 1);
    assert_ne!(wrong, card_text);
    std::fs::write(p("wrong.json"), wrong).expect("w");
    fails(&["run", s(&l), "--model", s(&p("wrong.onnx"))], 1, &["wrong.onnx: output 0:", "[N, 7]"]);
    fails(&["run", s(&l), "--embedder", "colour-texture", "--model", s(&model)], 1, &["only with --embedder onnx"]);
    fails(&["run", s(&l), "--dwell-ms=-5"], 1, &["dwell_ms", "-5"]);
}

/// The committed model on scenes it never saw (occlusion200's spec, seeds not used by the
/// training set or by the benchmark figures): the task metric with estimated superquadrics.
/// Measured on these 96 trials: 0.781 with the third (dilated) model, 0.740 with the second;
/// over occlusion200's 800 trials 0.795 (second: 0.783). The floor leaves 3 trials of margin;
/// the target of 0.90 is not reached yet (docs/BENCHMARKS.md).
#[test]
fn the_committed_model_identifies_gazed_objects_on_fresh_scenes() {
    let args = ["eval", "identify", "--seed", "31337", "--count", "24", "--unseen-count", "4", "--localize", "--json"];
    let out = gazepick(&args);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).expect("JSON on stdout");
    assert_eq!(v["embedder"], "siamese-mobilenetv2");
    let trials = v["trials"].as_u64().expect("trials");
    let top1 = v["top1"].as_f64().expect("top1");
    let localized = v["top1_localized"].as_f64().expect("top1_localized");
    eprintln!(
        "fresh scenes: top-1 {top1:.3} (with the glasses localised {localized:.3}, {} of trials) over {trials} trials, unseen {}, latency {} ms",
        v["localized_share"], v["top1_unseen"], v["trigger_latency_ms"]
    );
    assert!(trials >= 88, "only {trials} of 96 trials scored");
    // Measured on these 96 trials (docs/BENCHMARKS.md): 0.802 by appearance, 0.854 localised,
    // 0.948 of the trials localised, with the 160 px glasses crop (192 px: 0.781, 0.8125, 0.927;
    // 0.719 localised before the pose was chosen by its silhouettes).
    assert!(top1 >= 0.75, "top-1 {top1} < 0.75 with the committed model");
    assert!(localized >= 0.78, "top-1 with the glasses localised {localized} < 0.78");
    assert!(v["localized_share"].as_f64().is_some_and(|s| s > 0.8), "{}", v["localized_share"]);
    assert!(v["top1_unseen"].as_f64().is_some_and(|t| (0.0..=1.0).contains(&t)), "{}", v["top1_unseen"]);
    assert!(v["trigger_latency_ms"].as_f64().is_some_and(|t| t > 0.0));
    // The gaze ceiling diagnostic: a share, and at least one outcome names what the gaze is nearest.
    assert!(
        v["gaze_nearest_target"].as_f64().is_some_and(|t| (0.5..=1.0).contains(&t)),
        "{}",
        v["gaze_nearest_target"]
    );
    let outcomes = v["outcomes"].as_array().expect("outcomes");
    assert!(outcomes.iter().any(|o| o["gaze_nearest"] == o["target"]));
}

/// `--mirror` embeds every crop and its mirror image: the embedder says so, and the run still
/// identifies (2 scenes, a smoke test; docs/BENCHMARKS.md has its figures).
#[test]
fn eval_identify_with_mirrored_crops() {
    let out =
        gazepick(&["eval", "identify", "--seed", "4242", "--count", "2", "--unseen-count", "0", "--mirror", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).expect("JSON on stdout");
    assert_eq!(v["embedder"], "siamese-mobilenetv2+mirror");
    let trials = v["trials"].as_u64().expect("trials");
    assert!(trials >= 4, "{trials} trials");
    // Measured: 7 of 8 right.
    assert!(v["top1"].as_f64().is_some_and(|t| t >= 0.6), "{}", v["top1"]);
}

/// Table 3's protocol on a dataset export of fresh scenes (not the training seed).
#[test]
fn eval_pairs_scores_a_dataset_export() {
    let dir = tempfile::tempdir().expect("tmp");
    let data = dir.path().join("ds");
    let g = gazepick(&["dataset", "--seed", "999", "--count", "10", "--out", s(&data)]);
    assert!(g.status.success(), "{}", String::from_utf8_lossy(&g.stderr));
    let out = gazepick(&["eval", "pairs", s(&data), "--split", "train", "--min-visible", "0.5", "--json"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).expect("JSON");
    assert_eq!(v["embedder"], "siamese-mobilenetv2");
    for variant in ["masked", "plain"] {
        let r = &v["results"][variant];
        let top1 = r["top1_trained"].as_f64().expect("top1");
        let f1 = r["best"]["f1"].as_f64().expect("f1");
        eprintln!("{variant}: top-1 {top1:.3}, best F1 {f1:.3} over {} pairs", r["pairs"]);
        // Six objects a scene: chance is 1/6.
        assert!(top1 >= 0.5, "{variant}: top-1 {top1}");
        assert!((0.0..=1.0).contains(&f1) && r["pairs"].as_u64().is_some_and(|n| n > 20));
    }
    fails(&["eval", "pairs", s(&dir.path().join("nothing"))], 1, &["nothing/index.jsonl"]);
    fails(&["eval", "pairs", s(&data), "--split", "nope"], 1, &["no glasses crop in split \"nope\""]);
}

/// One pipeline: the evaluation's trials, run in memory by `gazepick eval identify`, and the same
/// trials written by `gazepick generate --wearer --target k` as logs and answered by `gazepick
/// run`, choose the same object trial by trial (the ranking's best, localised). Both see the same
/// pixels: the evaluation keeps every third frame and passes each through the logs' JPEG codec at
/// the logs' quality (`--frame-step 3 --jpeg-quality 90`), and takes gravity without the IMU's
/// noise, as the logs' `/tf` carries the true pose (`--gravity-noise-deg 0`).
#[test]
fn the_evaluation_and_run_on_logs_choose_the_same_object_per_trial() {
    const SEED: &str = "4711";
    const COUNT: usize = 2;
    let flags = ["--frame-step", "3"];
    let eval = gazepick(
        &[
            &["eval", "identify", "--seed", SEED, "--count", "2", "--unseen-count", "0", "--json", "--localize"][..],
            &flags,
            &["--jpeg-quality", "90", "--gravity-noise-deg", "0"],
        ]
        .concat(),
    );
    assert!(eval.status.success(), "eval failed: {}", String::from_utf8_lossy(&eval.stderr));
    let eval: Value = serde_json::from_slice(&eval.stdout).expect("eval JSON");
    let outcomes = eval["outcomes"].as_array().expect("outcomes");
    let root = Path::new(env!("CARGO_TARGET_TMPDIR")).join("both_ways");
    let _ = std::fs::remove_dir_all(&root);
    let (mut compared, mut same) = (0, 0);
    let mut differ = Vec::new();
    for k in 0..4usize {
        let dir = root.join(format!("target_{k}"));
        let target = k.to_string();
        let spec = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/occlusion200.toml");
        let args = [
            &["generate", "--spec", s(&spec), "--seed", SEED, "--count", "2", "--wearer", "--target", &target][..],
            &flags,
        ];
        let out = gazepick(&[&args.concat()[..], &["--out", s(&dir)]].concat());
        if !out.status.success() {
            // The target seen from no standing point: the evaluation has no trial for it either.
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(err.contains("not visible"), "generate --target {k}: {err}");
            continue;
        }
        for i in 0..COUNT {
            let path = dir.join(format!("scene_{i:05}.mcap"));
            let trial = &json_on(&path, "/gazepick/trial")[0];
            let name = trial["target_name"].as_str().expect("target name");
            let Some(o) = outcomes.iter().find(|o| o["scene_index"] == i && o["target"] == name) else {
                differ.push(format!("scene {i} target {name}: the evaluation scored no trial"));
                continue;
            };
            assert_eq!(o["trial_seed"], trial["seed"], "scene {i} target {name}: another trial");
            // The evaluation answers the dwell's trigger only, each trial a new wearer; the run
            // answers every trigger of the log and would learn a gaze offset from the picks
            // before the dwell. Off here, so both answer the dwell from the same crops.
            let report = run_json(&[s(&path), "--localize", "--no-offset-learning"]);
            let dwell: Vec<i64> =
                trial["dwell_ns"].as_array().expect("dwell").iter().filter_map(Value::as_i64).collect();
            let answer = report["answers"].as_array().expect("answers").iter().find(|a| {
                let t = a["trigger"]["stamp_ns"].as_i64().unwrap_or(-1);
                t >= dwell[0] && t <= dwell[1]
            });
            let by_run = answer.and_then(|a| a["outcome"]["best"]["id"].as_u64());
            let by_eval = o["localized"]["best"].as_u64();
            compared += 1;
            if by_run == by_eval && by_run.is_some() {
                same += 1;
            } else {
                differ.push(format!("scene {i} target {name}: run {by_run:?}, eval {by_eval:?}"));
            }
        }
    }
    eprintln!("{same} of {compared} trials chose the same object both ways; {differ:?}");
    assert!(compared >= 6, "only {compared} trials compared");
    assert!(differ.is_empty(), "the two paths differ: {differ:?}");
}
