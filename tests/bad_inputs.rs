//! No file of the user's is lost (issue 22, part 5): an output never replaces an input, a folder
//! or a device; temporary files have unique names and go away on error; a used output folder is
//! not written over without `--overwrite`, and with it the folder matches its new index. Also the
//! usage errors of `generate`'s flags.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

mod common;
use common::{gazepick, rewrite, s};

/// Exit code and stderr of `gazepick ARGS`.
fn run(args: &[&str]) -> (i32, String) {
    let out = gazepick(args);
    (out.status.code().unwrap_or(-1), String::from_utf8_lossy(&out.stderr).into_owned())
}

/// One generated log with a short wearer trial (and the trial as a Pupil Cloud export beside
/// it, `scene_00000_pupil`), once per test run.
fn log() -> &'static PathBuf {
    static LOG: OnceLock<PathBuf> = OnceLock::new();
    LOG.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("bad_inputs_log");
        let _ = std::fs::remove_dir_all(&dir);
        let (code, err) =
            run(&["generate", "--count", "1", "--wearer", "--pupil", "--frame-step", "6", "--out", s(&dir)]);
        assert_eq!(code, 0, "generate: {err}");
        dir.join("scene_00000.mcap")
    })
}

/// The names in `dir`.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> =
        std::fs::read_dir(dir).expect("ls").map(|e| e.expect("entry").file_name().to_string_lossy().into()).collect();
    v.sort();
    v
}

#[test]
fn annotate_never_replaces_its_input_a_folder_or_a_device_and_leaves_no_temporary() {
    let dir = tempfile::tempdir().expect("tmp");
    let l = dir.path().join("L.mcap");
    std::fs::copy(log(), &l).expect("copy");
    let before = std::fs::read(&l).expect("read");
    // The input itself, and the same file under another name.
    let link = dir.path().join("same.mcap");
    std::fs::hard_link(&l, &link).expect("hard link");
    for out in [&l, &link] {
        let (code, err) = run(&["run", s(&l), "--annotate", s(out)]);
        assert_eq!(code, 1, "{err}");
        assert!(err.contains("never replaces an input") && err.contains("--annotate"), "{err}");
    }
    assert_eq!(std::fs::read(&l).expect("read"), before, "the input log changed");
    // A folder and a device are refused before any work; nothing is left beside them.
    let folder = dir.path().join("out");
    std::fs::create_dir(&folder).expect("mkdir");
    let (code, err) = run(&["run", s(&l), "--annotate", s(&folder)]);
    assert!(code == 1 && err.contains("a directory"), "{code} {err}");
    let (code, err) = run(&["run", s(&l), "--annotate", "/dev/full"]);
    assert!(code == 1 && err.contains("a device"), "{code} {err}");
    assert_eq!(names(dir.path()), ["L.mcap", "out", "same.mcap"]);
    // An unrelated `keep.partial` beside the output survives; the output is written whole.
    let keep = dir.path().join("keep.mcap");
    let mine = dir.path().join("keep.partial");
    std::fs::write(&mine, b"the user's").expect("write");
    let (code, err) = run(&["run", s(&l), "--annotate", s(&keep), "--json"]);
    assert!(matches!(code, 0 | 3), "{code} {err}");
    assert_eq!(std::fs::read(&mine).expect("read"), b"the user's");
    assert!(std::fs::metadata(&keep).expect("annotated").len() > before.len() as u64);
    assert_eq!(names(dir.path()), ["L.mcap", "keep.mcap", "keep.partial", "out", "same.mcap"]);
}

#[test]
fn a_used_output_folder_needs_overwrite_which_leaves_it_matching_its_index() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("scenes");
    let gen =
        |count: &str, extra: &[&str]| run(&[&["generate", "--count", count, "--out", s(&out)][..], extra].concat());
    assert_eq!(gen("3", &[]).0, 0);
    std::fs::write(out.join("notes.txt"), b"the user's").expect("write");
    let before = std::fs::read(out.join("scene_00000.mcap")).expect("read");
    let (code, err) = gen("2", &[]);
    assert!(code == 1 && err.contains("--overwrite") && err.contains("earlier run"), "{code} {err}");
    assert_eq!(std::fs::read(out.join("scene_00000.mcap")).expect("read"), before, "refused, yet written");
    // Another shard's files are not this run's: shard 1 of 2 writes beside shard 0's files.
    let shards = dir.path().join("shards");
    let shard = |i: &str| run(&["generate", "--count", "4", "--shard", i, "--no-mcap", "--out", s(&shards)]);
    assert_eq!(shard("0/2").0, 0);
    assert_eq!(shard("1/2").0, 0, "the second shard was refused");
    assert_eq!(names(&shards).len(), 4 + 2, "{:?}", names(&shards));
    // With --overwrite: two scenes, and the third (an earlier run's) is gone; the user's file stays.
    let (code, err) = gen("2", &["--overwrite"]);
    assert_eq!(code, 0, "{err}");
    let listed = names(&out);
    assert_eq!(
        listed,
        ["index.json", "notes.txt", "scene_00000.mcap", "scene_00000.png", "scene_00001.mcap", "scene_00001.png"]
    );
    let index: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("index.json")).expect("index")).expect("json");
    assert_eq!(index["scenes"].as_array().map(Vec::len), Some(2));
    // A file where a folder should be.
    let file = dir.path().join("file");
    std::fs::write(&file, b"x").expect("write");
    let (code, err) = run(&["generate", "--count", "1", "--out", s(&file)]);
    assert!(code == 1 && err.contains("not a folder"), "{code} {err}");
}

#[test]
fn dataset_refuses_a_used_folder_and_overwrite_removes_stale_crops() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("data");
    let ds = |count: &str, extra: &[&str]| run(&[&["dataset", "--count", count, "--out", s(&out)][..], extra].concat());
    assert_eq!(ds("2", &[]).0, 0);
    let crops = |dir: &Path| names(&dir.join("crops"));
    let first = crops(&out);
    assert!(first.iter().any(|n| n.starts_with("000001_")), "{first:?}");
    let (code, err) = ds("1", &[]);
    assert!(code == 1 && err.contains("--overwrite"), "{code} {err}");
    assert_eq!(ds("1", &["--overwrite"]).0, 0);
    let now = crops(&out);
    assert!(!now.is_empty() && now.iter().all(|n| n.starts_with("000000_")), "stale crops left: {now:?}");
    let index = std::fs::read_to_string(out.join("index.jsonl")).expect("index");
    assert_eq!(index.lines().count(), now.len(), "the index and the crops differ");
}

#[test]
fn generate_flags_that_cannot_work_are_usage_errors_and_a_failed_trial_keeps_the_index() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("g");
    for (args, needle) in [(&["--wearer", "--frame-step", "0"][..], "--frame-step"), (&["--pupil"][..], "--wearer")] {
        let (code, err) = run(&[&["generate", "--count", "1", "--out", s(&out)][..], args].concat());
        assert!(code == 2 && err.contains(needle), "{args:?}: {code} {err}");
    }
    // A localisation lead that is no duration: a usage error naming the flag and the value.
    for lead in ["-5", "NaN", "1e9"] {
        let (code, err) = run(&["run", "no.mcap", "--localize", &format!("--frame-lead-ms={lead}")]);
        assert!(code == 2 && err.contains("--frame-lead-ms") && err.contains(lead), "{lead}: {code} {err}");
    }
    // A target index past the scene's objects: an error, and the index says what was written.
    let (code, err) = run(&["generate", "--count", "1", "--wearer", "--target", "99", "--out", s(&out)]);
    assert!(code == 1 && err.contains("99"), "{code} {err}");
    let index: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("index.json")).expect("index.json on failure")).expect("json");
    assert_eq!(index["scenes"].as_array().map(Vec::len), Some(0));
}

/// Limits that fit the memory, checked before allocating (issue 22, part 2): an endless device
/// named as a log, a camera info or a spec, and scene counts past the cap, are clear errors.
#[test]
fn inputs_past_their_caps_are_refused_before_they_are_read_whole() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("g");
    let png = dir.path().join("depth.png");
    std::fs::write(&png, b"whatever").expect("write");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["run", "/dev/zero"], "/dev/zero: not a log"),
        (vec!["inspect", "/dev/zero"], "unsupported input type"),
        (vec!["estimate", s(&png), "--camera-info", "/dev/zero"], "exceeds the limit"),
        (vec!["generate", "--spec", "/dev/zero", "--out", s(&out)], "exceeds the limit"),
        (vec!["generate", "--count", "1000000000", "--out", s(&out)], "at most 1000000 scenes"),
        (vec!["dataset", "--count", "1000000000", "--out", s(&out)], "at most 1000000 scenes"),
        (vec!["run", s(dir.path())], "a folder, but no rosbag2 bag"),
    ];
    for (args, needle) in cases {
        let (code, err) = run(&args);
        assert!(code == 1 && err.contains(needle), "{args:?}: {code} {err}");
    }
    let spec = dir.path().join("big.toml");
    std::fs::write(&spec, "name = \"big\"\ncount = 1000000000\n").expect("write");
    let (code, err) = run(&["generate", "--spec", s(&spec), "--out", s(&out)]);
    assert!(code == 1 && err.contains("big.toml:2") && err.contains("count"), "{code} {err}");
    assert!(!out.exists(), "a refused run created its output folder");
}

/// No exit 0 with a wrong answer (issue 22, part 3): a recording on another clock, fixations no
/// recording has, a scene camera whose info disagrees with its frames.
#[test]
fn inputs_that_would_give_a_wrong_answer_are_errors() {
    let l = log();
    let export = l.with_file_name("scene_00000_pupil");
    // The same recording, an hour late: its gaze never meets the robot's frames.
    let (code, err) = run(&["run", s(l), "--glasses", s(&export), "--glasses-offset-ms", "3600000"]);
    assert!(code == 1 && err.contains("do not overlap") && err.contains("--glasses-offset-ms"), "{code} {err}");
    let (code, err) = run(&["run", s(l), "--glasses", s(&export)]);
    assert!(matches!(code, 0 | 3), "the aligned recording: {code} {err}");
    // A fixation from -2^62 to 2^62 ns.
    let dir = tempfile::tempdir().expect("tmp");
    let bad = dir.path().join("export");
    std::fs::create_dir(&bad).expect("mkdir");
    for f in std::fs::read_dir(&export).expect("ls") {
        let f = f.expect("entry").path();
        if f.is_file() {
            std::fs::copy(&f, bad.join(f.file_name().expect("name"))).expect("copy");
        }
    }
    let csv = std::fs::read_to_string(bad.join("fixations.csv")).expect("fixations.csv");
    let mut lines: Vec<String> = csv.lines().map(String::from).collect();
    let mut cols: Vec<String> = lines[1].split(',').map(String::from).collect();
    (cols[3], cols[4]) = ((-(1i64 << 62)).to_string(), (1i64 << 62).to_string());
    lines[1] = cols.join(",");
    std::fs::write(bad.join("fixations.csv"), lines.join("\n") + "\n").expect("write");
    let (code, err) = run(&["eval", "fixations", s(&bad)]);
    assert!(code == 1 && err.contains("fixations.csv") && err.contains("stamps no recording has"), "{code} {err}");
    // The glasses' camera info two pixels wider than the frames.
    let wide = dir.path().join("wide.mcap");
    rewrite(
        l,
        &wide,
        |topic, data| {
            if topic != "/glasses/scene/camera_info" {
                return Some(data.to_vec());
            }
            let mut info = gazepick_core::io::log::camera_info_from_cdr(data).expect("info");
            info.width += 2;
            Some(info.encode())
        },
        None,
    );
    let (code, err) = run(&["run", s(&wide)]);
    assert!(code == 1 && err.contains("scene camera's info says"), "{code} {err}");
}

/// `estimate LOG --json` names the frame of its output, and finds the base frame a user expects:
/// `base_link`, else `base_footprint`, else the TF tree's single root; the superquadrics do not
/// move with the name.
#[test]
fn estimate_names_its_frame_and_finds_the_robot_base() {
    let dir = tempfile::tempdir().expect("tmp");
    let estimate = |log: &Path| -> serde_json::Value {
        let out = gazepick(&["estimate", s(log), "--json"]);
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        serde_json::from_slice(&out.stdout).expect("json")
    };
    let original = estimate(log());
    assert_eq!(original["frame"], "base_link");
    for root in ["base_footprint", "odom"] {
        let renamed = dir.path().join(format!("{root}.mcap"));
        rewrite(
            log(),
            &renamed,
            |topic, data| {
                if !topic.starts_with("/tf") {
                    return Some(data.to_vec());
                }
                let mut tf = gazepick_core::io::log::tf_message_from_cdr(data).expect("tf");
                for t in &mut tf.transforms {
                    if t.header.frame_id == "base_link" {
                        t.header.frame_id = root.into();
                    }
                }
                Some(tf.encode())
            },
            None,
        );
        let v = estimate(&renamed);
        assert_eq!(v["frame"], root, "{v}");
        assert_eq!(v["objects"], original["objects"], "{root}: the objects moved");
    }
}

/// A glasses frame that does not decode whole (a truncated JPEG) is skipped with a counted
/// warning, not decoded half grey: the other frames still answer.
#[test]
fn truncated_glasses_frames_are_skipped_with_a_warning() {
    let dir = tempfile::tempdir().expect("tmp");
    let cut = dir.path().join("cut.mcap");
    let mut k = 0;
    rewrite(
        log(),
        &cut,
        |topic, data| {
            if topic != "/glasses/scene/image" {
                return Some(data.to_vec());
            }
            k += 1;
            let mut img = gazepick_core::io::log::compressed_image_from_cdr(data).expect("image");
            if k % 2 == 0 {
                img.data.truncate(img.data.len() / 2);
            }
            Some(img.encode())
        },
        None,
    );
    let out = gazepick(&["run", s(&cut), "--json"]);
    assert!(matches!(out.status.code(), Some(0 | 3)), "{}", String::from_utf8_lossy(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
    let warnings = report["warnings"].as_array().expect("warnings");
    assert!(
        warnings.iter().any(|w| w.as_str().is_some_and(|w| w.contains("did not decode") && w.contains("truncated"))),
        "{warnings:?}"
    );
    // Every trigger is answered from its whole frames, or skipped when it had none.
    let count = |r: &serde_json::Value, k: &str| r[k].as_array().map_or(0, Vec::len);
    let whole = gazepick(&["run", s(log()), "--json"]);
    let whole: serde_json::Value = serde_json::from_slice(&whole.stdout).expect("json");
    assert!(count(&report, "answers") >= 1, "{report}");
    assert_eq!(
        count(&report, "answers") + count(&report, "skipped"),
        count(&whole, "answers") + count(&whole, "skipped"),
        "triggers lost"
    );
}

/// A transform that is not rigid (a zero quaternion, a translation of 1e300 m) is left out of TF
/// with a warning naming it, and `--pose` follows the same rule.
#[test]
fn transforms_that_are_not_rigid_are_named() {
    let dir = tempfile::tempdir().expect("tmp");
    let broken = dir.path().join("broken.mcap");
    rewrite(
        log(),
        &broken,
        |topic, data| {
            if topic != "/tf_static" {
                return Some(data.to_vec());
            }
            let mut tf = gazepick_core::io::log::tf_message_from_cdr(data).expect("tf");
            for t in &mut tf.transforms {
                t.rotation = [0.0; 4];
            }
            Some(tf.encode())
        },
        None,
    );
    let out = gazepick(&["estimate", s(&broken), "--json"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(err.contains("was left out") && err.contains("not a unit quaternion"), "{err}");
    let pose = dir.path().join("pose.json");
    std::fs::write(&pose, r#"{"translation_m": [1e300, 0, 0], "rotation_xyzw": [0, 0, 0, 1]}"#).expect("write");
    let (code, err) = run(&["estimate", s(log()), "--pose", s(&pose)]);
    assert!(code == 1 && err.contains("pose.json") && err.contains("beyond"), "{code} {err}");
}

/// Consistency (issue 22, part 6): a gaze stamp that repeats is refused as one that goes back;
/// a garbage `info.json` is an error in an export as in a native folder; `manifest.json.crc`
/// guards the manifest.
#[test]
fn recordings_are_checked_alike_in_both_layouts() {
    let dir = tempfile::tempdir().expect("tmp");
    let copy = |from: &Path, to: &Path| {
        std::fs::create_dir_all(to).expect("mkdir");
        for f in std::fs::read_dir(from).expect("ls") {
            let f = f.expect("entry").path();
            if f.is_file() {
                std::fs::copy(&f, to.join(f.file_name().expect("name"))).expect("copy");
            }
        }
    };
    let export = log().with_file_name("scene_00000_pupil");
    let repeat = dir.path().join("repeat");
    copy(&export, &repeat);
    let gaze = std::fs::read_to_string(repeat.join("gaze.csv")).expect("gaze.csv");
    let mut lines: Vec<&str> = gaze.lines().collect();
    lines.insert(3, lines[2]);
    std::fs::write(repeat.join("gaze.csv"), lines.join("\n") + "\n").expect("write");
    let (code, err) = run(&["eval", "fixations", s(&repeat)]);
    assert!(code == 1 && err.contains("gaze.csv") && err.contains("does not advance"), "{code} {err}");
    let info = dir.path().join("info");
    copy(&export, &info);
    std::fs::write(info.join("info.json"), "garbage{").expect("write");
    let (code, err) = run(&["eval", "fixations", s(&info)]);
    assert!(code == 1 && err.contains("info.json"), "{code} {err}");
    assert_eq!(err.matches("expected value").count(), 1, "the parser's message twice: {err}");
    let neon = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/neon-demo");
    let crc = dir.path().join("neon");
    copy(&neon, &crc);
    std::fs::write(crc.join("manifest.json.crc"), "00000000").expect("write");
    let (code, err) = run(&["eval", "fixations", s(&crc)]);
    assert!(code == 1 && err.contains("manifest.json") && err.contains("CRC"), "{code} {err}");
    let (code, err) = run(&["eval", "fixations", s(&neon)]);
    assert_eq!(code, 0, "the real recording: {err}");
    // A stored gaze offset that is malformed, absurd or missing: a warning, and the run goes on.
    let info_json = std::fs::read_to_string(export.join("info.json")).expect("info.json");
    assert!(info_json.contains("\"gaze_offset\""), "the simulated export says no offset was applied");
    let mut v: serde_json::Value = serde_json::from_str(&info_json).expect("json");
    for (value, says) in [
        (Some(serde_json::json!("NaN")), "not two finite numbers"),
        (Some(serde_json::json!([5000.0, 0.0])), "more than any calibration error"),
        (None, "no gaze_offset"),
    ] {
        let bad = dir.path().join("offset");
        let _ = std::fs::remove_dir_all(&bad);
        copy(&export, &bad);
        copy(&export.join("frames"), &bad.join("frames"));
        match value {
            Some(x) => v["gaze_offset"] = x,
            None => drop(v.as_object_mut().expect("object").remove("gaze_offset")),
        }
        std::fs::write(bad.join("info.json"), v.to_string()).expect("write");
        let out = gazepick(&["run", s(log()), "--glasses", s(&bad), "--json"]);
        assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
        let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("json");
        let warnings = report["warnings"].to_string();
        assert!(warnings.contains("info.json") && warnings.contains(says), "{says}: {warnings}");
    }
}

/// A reader that goes away (`gazepick run LOG --json | head`) ends the run as a shell tool ends
/// on SIGPIPE: exit 141, no panic message.
#[test]
fn a_closed_stdout_ends_the_run_quietly() {
    use std::io::Read;
    let mut child = std::process::Command::new(env!("CARGO_BIN_EXE_gazepick"))
        .args(["run", s(log()), "--json"])
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("spawn");
    drop(child.stdout.take());
    let mut err = String::new();
    child.stderr.take().expect("stderr").read_to_string(&mut err).expect("read");
    let code = child.wait().expect("wait").code();
    assert_eq!(code, Some(141), "{err}");
    assert!(!err.contains("panicked"), "{err}");
}
