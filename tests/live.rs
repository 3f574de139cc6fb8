//! On the robot (issue 24): `gazepick play` publishes a generated log over Zenoh on rmw_zenoh's
//! keys, `gazepick live` answers from what arrives, and a Python subscriber (`eclipse-zenoh` for
//! the transport, `rosbags` for the CDR: both independent of ours) checks what `live` publishes.
//! The answers must be `gazepick run`'s on the same log; the picked object's PoseStamped its
//! superquadric's centre within 1 mm.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use serde_json::Value;

mod common;
use common::{gazepick, rewrite, s, untimed};

/// One generated scene with a wearer trial, once per test run.
fn scene() -> &'static PathBuf {
    static LOG: OnceLock<PathBuf> = OnceLock::new();
    LOG.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("live");
        let _ = std::fs::remove_dir_all(&dir);
        let out =
            gazepick(&["generate", "--count", "1", "--seed", "3", "--wearer", "--frame-step", "3", "--out", s(&dir)]);
        assert!(out.status.success(), "generate: {}", String::from_utf8_lossy(&out.stderr));
        dir.join("scene_00000.mcap")
    })
}

/// A loopback TCP port nothing listens on now.
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").expect("bind").local_addr().expect("addr").port()
}

/// A child's stderr, read line by line as it comes (kept whole for failure messages).
struct Lines {
    rx: std::sync::mpsc::Receiver<String>,
    reader: std::thread::JoinHandle<Vec<String>>,
}

impl Lines {
    /// Wait (up to 60 s) for a line containing `needle`.
    fn until(&self, needle: &str) {
        let deadline = Instant::now() + Duration::from_secs(60);
        while let Some(left) = deadline.checked_duration_since(Instant::now()) {
            match self.rx.recv_timeout(left) {
                Ok(line) if line.contains(needle) => return,
                Ok(_) => {}
                Err(_) => break,
            }
        }
        panic!("no {needle:?} on stderr within 60 s");
    }

    /// Everything the child wrote, once it has exited.
    fn join(self) -> String {
        self.reader.join().expect("stderr").join("\n")
    }
}

/// Read a child's stderr and wait for a line containing `needle`.
fn wait_for(child: &mut Child, needle: &str) -> Lines {
    let stderr = child.stderr.take().expect("stderr");
    let (tx, rx) = std::sync::mpsc::channel();
    let reader = std::thread::spawn(move || {
        let mut lines = Vec::new();
        for raw in BufReader::new(stderr).split(b'\n').map_while(Result::ok) {
            let line = String::from_utf8_lossy(&raw).into_owned();
            let _ = tx.send(line.clone());
            lines.push(line);
        }
        lines
    });
    let lines = Lines { rx, reader };
    lines.until(needle);
    lines
}

/// The pipeline's flags shared by `run` and `live`: a fixed robot latency and every sure answer
/// a pick, so answers do not depend on timing and a pose is published.
const FLAGS: [&str; 4] = ["--robot-latency-ms", "50", "--pick-threshold", "0"];

fn python_has(modules: &str) -> bool {
    let ok =
        Command::new("python3").args(["-c", &format!("import {modules}")]).output().is_ok_and(|o| o.status.success());
    if !ok {
        assert!(std::env::var_os("CI").is_none(), "python3 with {modules} is required under CI");
        eprintln!("skipped: python3 -c 'import {modules}' failed (pip install eclipse-zenoh rosbags)");
    }
    ok
}

/// `gazepick live --json` listening on a free loopback port, stopping `idle_s` after the last
/// message; its endpoint, the child, and its stderr's reader (once it has said it is up).
fn start_live(idle_s: &str) -> (String, Child, Lines) {
    start_live_with(idle_s, &[])
}

/// [`start_live`] with more flags.
fn start_live_with(idle_s: &str, extra: &[&str]) -> (String, Child, Lines) {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let head = ["live", "--listen", &endpoint, "--json", "--idle-exit-s", idle_s, "--stats-every-s", "0.2"];
    let mut live = Command::new(env!("CARGO_BIN_EXE_gazepick"))
        .args([&head[..], &FLAGS[..], extra].concat())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("live");
    let err = wait_for(&mut live, "gazepick live: node");
    (endpoint, live, err)
}

#[test]
fn play_to_live_answers_as_run_does_and_python_reads_what_live_publishes() {
    let log = scene();
    let run = gazepick(&[&["run", s(log), "--json"], &FLAGS[..]].concat());
    assert!(run.status.success(), "run: {}", String::from_utf8_lossy(&run.stderr));
    let want: Value = serde_json::from_slice(&run.stdout).expect("run json");
    let want_answers = want["answers"].as_array().cloned().unwrap_or_default();
    assert!(!want_answers.is_empty(), "the scene gives no answer: {want}");
    let python = python_has("zenoh, rosbags");

    let (endpoint, live, live_err) = start_live("3");
    let echo = python.then(|| {
        let script = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/zenoh_echo.py");
        let mut child = Command::new("python3")
            .args([script, "--connect", &endpoint, "--idle-s", "4"])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("python3");
        let err = wait_for(&mut child, "listening");
        (child, err)
    });
    let start = Instant::now();
    let play = gazepick(&["play", s(log), "--connect", &endpoint, "--wait-s", "1"]);
    assert!(play.status.success(), "play: {}", String::from_utf8_lossy(&play.stderr));
    let out = live.wait_with_output().expect("live output");
    let err = live_err.join();
    assert_eq!(out.status.code(), Some(0), "live: {err}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let lines: Vec<Value> = stdout.lines().map(|l| serde_json::from_str(l).expect("a JSON line")).collect();
    let report = lines.last().expect("the report");
    let got = report["answers"].as_array().cloned().unwrap_or_default();
    // The same triggers, crops, rankings, probabilities and actions as `run` on the log.
    assert_eq!(got.len(), want_answers.len(), "{err}");
    for (g, w) in got.iter().zip(&want_answers) {
        assert_eq!(untimed(g), untimed(w));
    }
    // Each answer also went out as it came, one line each.
    assert_eq!(lines.len(), got.len() + 1);
    let stats = &report["live"];
    let gaze = want["gaze"]["samples"].as_u64().expect("gaze samples");
    assert_eq!(stats["received"]["/glasses/gaze"].as_u64(), Some(gaze), "every gaze sample: {stats}");
    assert_eq!(stats["dropped"], serde_json::json!({}), "{stats}");
    assert_eq!(stats["no_attachment"], serde_json::json!({}), "play attaches rmw_zenoh's attachment: {stats}");
    assert_eq!(stats["latency_ms"]["count"].as_u64(), Some(got.len() as u64), "{stats}");
    eprintln!("live: {stats} ({:.1} s in all)", start.elapsed().as_secs_f64());

    if let Some((child, err)) = echo {
        let out = child.wait_with_output().expect("python");
        let err = err.join();
        assert!(out.status.success(), "zenoh_echo: {err}");
        let v: Value = serde_json::from_slice(&out.stdout).expect("echo json");
        assert_eq!(v["errors"], serde_json::json!([]), "{v}");
        assert_eq!(v["answers"].as_array().map(Vec::len), Some(got.len()), "{v}");
        // One pose per pick: the picked object's superquadric in the estimate.
        let picks: Vec<&Value> = got.iter().filter(|a| a["action"]["kind"] == "pick").collect();
        let poses = v["poses"].as_array().cloned().unwrap_or_default();
        assert!(!picks.is_empty() && poses.len() == picks.len(), "{} picks, {v}", picks.len());
        let objects = want["estimates"][0]["objects"].as_array().cloned().unwrap_or_default();
        for (p, a) in poses.iter().zip(&picks) {
            let id = &a["action"]["id"];
            let sq = &objects.iter().find(|o| &o["id"] == id).expect("the picked object")["superquadric"];
            for k in 0..3 {
                let (got, want) = (p["position"][k].as_f64().expect("x"), sq["center_m"][k].as_f64().expect("c"));
                assert!((got - want).abs() < 1e-3, "pose {p} vs {sq}");
            }
            assert_eq!(p["stamp_ns"], a["trigger"]["stamp_ns"]);
        }
        assert!(v["markers"].as_array().is_some_and(|m| !m.is_empty()), "{v}");
        // The keys carry Jazzy's hashes, as rosbags computes them.
        let hashes = &v["hashes"];
        let check = Command::new("python3")
            .args(["-c", "from rosbags.typesys import Stores, get_typestore as g; s=g(Stores.ROS2_JAZZY); print(s.hash_rihs01('std_msgs/msg/String'))"])
            .output()
            .expect("python3");
        let rihs = String::from_utf8_lossy(&check.stdout).trim().to_string();
        assert_eq!(hashes["/gazepick/answer"].as_str(), Some(rihs.as_str()), "{v}");
        // The node and its publishers are in the ROS graph.
        let lv: Vec<&str> = v["liveliness"].as_array().into_iter().flatten().filter_map(Value::as_str).collect();
        assert!(lv.iter().any(|k| k.contains("/NN/%/%/gazepick_live")), "{lv:?}");
        assert!(lv.iter().any(|k| k.contains("/MP/%/%/gazepick_live/%gazepick%selected_object/")), "{lv:?}");
    }
}

/// A lab's ROS 1 recording tried without a robot: `play` decodes the bag's messages (written by
/// Python's `rosbags`, lz4 chunks) and publishes their ROS 2 twins; `live` answers as `run` does
/// on the MCAP the bag was made from.
#[test]
fn play_publishes_a_ros1_bag_as_ros2_and_live_answers_as_run_on_its_mcap() {
    if !python_has("rosbags, mcap") {
        return;
    }
    let log = scene();
    let dir = tempfile::tempdir().expect("tmp");
    let bag = dir.path().join("scene.bag");
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/mcap_to_rosbag.py");
    let made = Command::new("python3").arg(script).arg(log).arg(&bag).args(["--bag", "lz4"]).output().expect("python3");
    assert!(made.status.success(), "mcap_to_rosbag: {}", String::from_utf8_lossy(&made.stderr));
    let run = gazepick(&[&["run", s(log), "--json"], &FLAGS[..]].concat());
    let want: Value = serde_json::from_slice(&run.stdout).expect("run json");
    let (endpoint, live, live_err) = start_live("3");
    let play = gazepick(&["play", s(&bag), "--connect", &endpoint, "--wait-s", "1"]);
    let said = String::from_utf8_lossy(&play.stderr);
    assert!(play.status.success(), "play: {said}");
    for topic in ["/glasses/gaze", "/xtion/depth/image_raw", "/tf"] {
        assert!(said.contains(&format!("converted {topic} (")), "{topic}: {said}");
    }
    let out = live.wait_with_output().expect("live output");
    let err = live_err.join();
    assert_eq!(out.status.code(), Some(0), "live: {err}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let report: Value = serde_json::from_str(stdout.lines().last().expect("report")).expect("json");
    let (got, want) = (&report["answers"], &want["answers"]);
    assert!(want.as_array().is_some_and(|a| !a.is_empty()));
    assert_eq!(untimed(got), untimed(want), "{err}");
    assert_eq!(report["live"]["malformed"], serde_json::json!({}), "{}", report["live"]);
}

/// A robot that turns round the table: `live --views 3` fuses the frames on its estimator thread
/// and answers as `run --views 3` does on the log.
#[test]
fn live_fuses_a_moving_robots_views_as_run_does() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("live_views");
    let _ = std::fs::remove_dir_all(&dir);
    let args = ["generate", "--count", "1", "--seed", "3", "--wearer", "--frame-step", "6", "--views", "3"];
    let out = gazepick(&[&args[..], &["--head-sweep", "20", "--out", s(&dir)]].concat());
    assert!(out.status.success(), "generate: {}", String::from_utf8_lossy(&out.stderr));
    let log = dir.join("scene_00000.mcap");
    let views = ["--views", "3", "--robot-period-s", "0.5"];
    let run = gazepick(&[&["run", s(&log), "--json"], &FLAGS[..], &views[..]].concat());
    assert!(run.status.success(), "run: {}", String::from_utf8_lossy(&run.stderr));
    let want: Value = serde_json::from_slice(&run.stdout).expect("run json");
    let fused = |r: &Value| -> Vec<u64> {
        r["estimates"].as_array().map_or(Vec::new(), |e| e.iter().filter_map(|e| e["views"].as_u64()).collect())
    };
    assert_eq!(fused(&want), [1, 2, 3], "run's estimates");

    let (endpoint, live, live_err) = start_live_with("3", &views);
    let play = gazepick(&["play", s(&log), "--connect", &endpoint, "--wait-s", "1"]);
    assert!(play.status.success(), "play: {}", String::from_utf8_lossy(&play.stderr));
    let out = live.wait_with_output().expect("live output");
    let err = live_err.join();
    assert_eq!(out.status.code(), Some(0), "live: {err}");
    let stdout = String::from_utf8_lossy(&out.stdout);
    let report: Value = serde_json::from_str(stdout.lines().last().expect("the report")).expect("json");
    assert_eq!(fused(&report), [1, 2, 3], "live's estimates: {err}");
    let (got, want) = (report["answers"].as_array().expect("answers"), want["answers"].as_array().expect("answers"));
    assert!(!want.is_empty(), "the scene gives no answer");
    assert_eq!(got.len(), want.len(), "{err}");
    for (g, w) in got.iter().zip(want) {
        assert_eq!(untimed(g), untimed(w));
    }
}

#[test]
fn live_says_when_it_cannot_reach_the_router_and_play_when_the_log_is_wrong() {
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let t0 = Instant::now();
    let out = gazepick(&["live", "--client", "--connect", &endpoint, "--connect-timeout-s", "2"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert!(err.contains(&endpoint) && err.contains("router"), "{err}");
    assert!(t0.elapsed() < Duration::from_secs(30), "gave up after {:?}", t0.elapsed());
    let out = gazepick(&["play", "/nonexistent.mcap", "--connect", &endpoint]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("/nonexistent.mcap"), "{err}");
    let out = gazepick(&["play", s(scene()), "--rate", "0"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("--rate"));
}

#[test]
fn live_survives_a_publisher_restart_and_malformed_payloads() {
    use zenoh::Wait;
    let log = scene();
    let run = gazepick(&[&["run", s(log), "--json"], &FLAGS[..]].concat());
    let want: Value = serde_json::from_slice(&run.stdout).expect("run json");
    let last = want["answers"].as_array().and_then(|a| a.last()).cloned().expect("an answer");
    let (endpoint, live, live_err) = start_live("4");
    // Garbage on the gaze topic, from another session: counted and skipped, one warning.
    let mut config = zenoh::Config::default();
    config.insert_json5("mode", "\"peer\"").expect("mode");
    config.insert_json5("connect/endpoints", &format!("[\"{endpoint}\"]")).expect("connect");
    config.insert_json5("scouting/multicast/enabled", "false").expect("scouting");
    let session = zenoh::open(config).wait().expect("session");
    let key = "0/glasses/gaze/gazepick_msgs::msg::dds_::Gaze_/TypeHashNotSupported";
    std::thread::sleep(Duration::from_millis(500));
    for junk in [&b"\x00\x01\x00\x00\x01"[..], b"not cdr at all"] {
        session.put(key, junk.to_vec()).wait().expect("put");
    }
    // The log's start at a quarter speed, the publisher killed once the robot frame is in
    // (before the first trigger, 0.66 s of log in, on a machine that is not overloaded), then
    // started again further on: the node keeps running and answers the last dwell.
    let mut first = Command::new(env!("CARGO_BIN_EXE_gazepick"))
        .args(["play", s(log), "--connect", &endpoint, "--wait-s", "0.5", "--rate", "0.25"])
        .stderr(Stdio::null())
        .spawn()
        .expect("play");
    live_err.until("robot frames 1 estimated");
    first.kill().expect("kill play");
    let _ = first.wait();
    let start_s =
        (last["trigger"]["fixation_start_ns"].as_i64().expect("start") - 1_000_000_000 - 150_000_000) as f64 * 1e-9;
    let again =
        gazepick(&["play", s(log), "--connect", &endpoint, "--wait-s", "0.5", "--start", &format!("{start_s:.3}")]);
    assert!(again.status.success(), "{}", String::from_utf8_lossy(&again.stderr));
    drop(session);
    let out = live.wait_with_output().expect("live");
    let err = live_err.join();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let report: Value = serde_json::from_str(stdout.lines().last().expect("report")).expect("json");
    let got = report["answers"].as_array().cloned().unwrap_or_default();
    // The same dwell (its id counts this node's triggers, not the log's).
    let dwell = |a: &Value| {
        let t = &a["trigger"];
        (t["stamp_ns"].clone(), t["fixation_start_ns"].clone(), t["x_px"].clone(), t["y_px"].clone())
    };
    let first_dwell = want["answers"].get(0).map(dwell);
    let dwells: Vec<_> = got.iter().map(dwell).collect();
    let (before, after) = dwells.split_at(dwells.len().saturating_sub(1));
    assert_eq!(after, [dwell(&last)], "{err}");
    // Only if the first publisher got that far (a loaded machine), the first dwell before it.
    assert!(before.is_empty() || before == [first_dwell.clone().unwrap_or_default()], "{dwells:?}: {err}");
    assert_eq!(untimed(&got[got.len() - 1]["outcome"]), untimed(&last["outcome"]));
    assert_eq!(report["live"]["malformed"]["/glasses/gaze"].as_u64(), Some(2), "{}", report["live"]);
    assert_eq!(err.matches("warning: /glasses/gaze").count(), 1, "{err}");
}

#[test]
fn without_tf_live_says_which_frames_and_answers_in_the_camera_frame() {
    let dir = tempfile::tempdir().expect("tmp");
    let no_tf = dir.path().join("no_tf.mcap");
    rewrite(scene(), &no_tf, |topic, d| (!topic.starts_with("/tf")).then(|| d.to_vec()), None);
    let (endpoint, live, live_err) = start_live("3");
    let play = gazepick(&["play", s(&no_tf), "--connect", &endpoint, "--wait-s", "0.5"]);
    assert!(play.status.success(), "{}", String::from_utf8_lossy(&play.stderr));
    let out = live.wait_with_output().expect("live");
    let err = live_err.join();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let report: Value = serde_json::from_str(stdout.lines().last().expect("report")).expect("json");
    assert!(err.contains("warning: no TF from \"xtion_rgb_optical_frame\" to \"base_link\""), "{err}");
    assert_eq!(err.matches("warning: no TF from").count(), 1, "said once: {err}");
    let frames: Vec<&Value> = report["estimates"].as_array().into_iter().flatten().map(|e| &e["frame"]).collect();
    assert!(!frames.is_empty() && frames.iter().all(|f| *f == "xtion_rgb_optical_frame"), "{frames:?}");
}
