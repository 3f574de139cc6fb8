//! Long logs in bounded memory (issue 22, part 1): `run`, `run --annotate`, `estimate --at` and
//! `inspect` read a log once, as a stream, so their peak memory does not grow with the log's
//! length, and a long log gives the answers of its short parts. The logs are a generated scene
//! and trial stretched by `gazepick stretch` (30 Hz robot frames, the trial repeated).
//!
//! And the recordings labs have (issue 24, part 3): the same scene written as ROS 1 bags (none,
//! bz2, lz4 chunks) and rosbag2 sqlite3 bags (Iron's layout and Humble's) by Python's `rosbags`,
//! an independent implementation, reads as its MCAP does.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::OnceLock;

use serde_json::Value;

mod common;
use common::{gazepick, s, untimed};

/// A generated scene with a wearer trial, stretched to 6 s and to 36 s, once per test run.
fn logs() -> &'static (PathBuf, PathBuf) {
    static LOGS: OnceLock<(PathBuf, PathBuf)> = OnceLock::new();
    LOGS.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("streaming");
        let _ = std::fs::remove_dir_all(&dir);
        let out = gazepick(&["generate", "--count", "1", "--wearer", "--frame-step", "3", "--out", s(&dir)]);
        assert!(out.status.success(), "generate: {}", String::from_utf8_lossy(&out.stderr));
        let stretch = |seconds: &str| {
            let path = dir.join(format!("long_{seconds}s.mcap"));
            let scene = dir.join("scene_00000.mcap");
            let out = gazepick(&["stretch", s(&scene), s(&path), "--seconds", seconds]);
            assert!(out.status.success(), "stretch: {}", String::from_utf8_lossy(&out.stderr));
            path
        };
        (stretch("6"), stretch("36"))
    })
}

/// `gazepick ARGS`: exit code, stdout, and the peak resident memory (MB) read from
/// `/proc/PID/status` (`VmHWM`, which only grows) while it runs.
fn peak(args: &[&str]) -> (i32, String, f64) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_gazepick"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn");
    let mut stdout = child.stdout.take().expect("stdout");
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        stdout.read_to_string(&mut s).expect("read stdout");
        s
    });
    let status_path = format!("/proc/{}/status", child.id());
    let mut hwm_kb = 0.0f64;
    let code = loop {
        if let Ok(status) = std::fs::read_to_string(&status_path) {
            if let Some(kb) = status.lines().find_map(|l| l.strip_prefix("VmHWM:")) {
                let kb: f64 = kb.trim().trim_end_matches("kB").trim().parse().unwrap_or(0.0);
                hwm_kb = hwm_kb.max(kb);
            }
        }
        if let Some(status) = child.try_wait().expect("wait") {
            break status.code().unwrap_or(-1);
        }
        std::thread::sleep(std::time::Duration::from_millis(5));
    };
    (code, reader.join().expect("reader"), hwm_kb / 1024.0)
}

fn json(stdout: &str) -> Value {
    serde_json::from_str(stdout).expect("JSON on stdout")
}

#[test]
#[cfg(target_os = "linux")]
fn memory_does_not_grow_with_the_log_and_a_long_log_answers_as_its_parts() {
    let (short, long) = logs();
    let (code, out, short_mb) = peak(&["run", s(short), "--json"]);
    assert_eq!(code, 0, "run on the short log");
    let short_report = json(&out);
    let (code, out, long_mb) = peak(&["run", s(long), "--json"]);
    assert_eq!(code, 0, "run on the long log");
    let long_report = json(&out);
    // Six times the log, the same memory: the whole-log reader held every depth frame (2 MB of
    // decoded depth and colour each, 30 a second: +1.9 GB here).
    assert!(long_mb < short_mb + 60.0, "peak {short_mb:.0} MB on 6 s, {long_mb:.0} MB on 36 s");
    // One robot estimate per 2 s period, one answer per copy of the trial, all the same pick.
    let n = |r: &Value, k: &str| r[k].as_array().map_or(0, Vec::len);
    assert_eq!(n(&short_report, "estimates"), 3);
    assert_eq!(n(&long_report, "estimates"), 18);
    let picks = |r: &Value| -> Vec<u64> {
        r["answers"].as_array().into_iter().flatten().filter_map(|a| a["object"]["id"].as_u64()).collect()
    };
    let (short_picks, long_picks) = (picks(&short_report), picks(&long_report));
    assert!(!short_picks.is_empty(), "{short_report}");
    assert!(
        long_picks.len() >= 4 * short_picks.len(),
        "{} answers on 36 s, {} on 6 s",
        long_picks.len(),
        short_picks.len()
    );
    assert!(long_picks.iter().all(|p| *p == short_picks[0]), "{long_picks:?} vs {short_picks:?}");
    // Every scene frame is counted, though only a window of them is held.
    let frames = |r: &Value| r["glasses_frames"].as_u64().unwrap_or(0);
    assert!(frames(&long_report) >= 4 * frames(&short_report), "{} vs {}", frames(&long_report), frames(&short_report));

    // The annotated copy is written while reading: flat too, and it holds the whole log.
    let dir = tempfile::tempdir().expect("tmp");
    let (mut mbs, mut messages) = (Vec::new(), Vec::new());
    for log in [short, long] {
        let out =
            dir.path().join(format!("{}.annotated.mcap", log.file_stem().and_then(|f| f.to_str()).unwrap_or("x")));
        let (code, _, mb) = peak(&["run", s(log), "--annotate", s(&out)]);
        assert_eq!(code, 0, "run --annotate");
        mbs.push(mb);
        let (code, info, _) = peak(&["inspect", s(&out), "--json"]);
        assert_eq!(code, 0);
        let (code, input, _) = peak(&["inspect", s(log), "--json"]);
        assert_eq!(code, 0);
        let count = |v: &Value, topic: &str| {
            v["topics"]
                .as_array()
                .into_iter()
                .flatten()
                .find(|t| t["topic"] == topic)
                .and_then(|t| t["messages"].as_u64())
        };
        let (info, input) = (json(&info), json(&input));
        assert_eq!(count(&info, "/xtion/depth/image_raw"), count(&input, "/xtion/depth/image_raw"));
        assert_eq!(count(&info, "/glasses/gaze"), count(&input, "/glasses/gaze"));
        messages.push(count(&info, "/gazepick/answers").unwrap_or(0));
    }
    assert!(mbs[1] < mbs[0] + 60.0, "run --annotate peak {:.0} MB on 6 s, {:.0} MB on 36 s", mbs[0], mbs[1]);
    assert_eq!(messages, [n(&short_report, "answers") as u64, n(&long_report, "answers") as u64]);

    // `estimate --at` decodes the frame it needs and stops.
    let (code, out, at_mb) = peak(&["estimate", s(long), "--at", "30", "--json"]);
    assert_eq!(code, 0);
    assert!(json(&out)["objects"].as_array().is_some_and(|o| !o.is_empty()));
    assert!(at_mb < short_mb, "estimate --at: {at_mb:.0} MB");
}

#[test]
fn the_stretched_log_is_what_stretch_says() {
    let (short, _) = logs();
    let (code, out, _) = peak(&["inspect", s(short), "--json"]);
    assert_eq!(code, 0);
    let v = json(&out);
    let count = |topic: &str| {
        v["topics"].as_array().into_iter().flatten().find(|t| t["topic"] == topic).and_then(|t| t["messages"].as_u64())
    };
    // 30 Hz robot frames for 6 s, the truth topics left out, the trial repeated.
    assert!(count("/xtion/depth/image_raw").is_some_and(|n| (180..=181).contains(&n)), "{v}");
    assert_eq!(count("/xtion/rgb/image_raw"), count("/xtion/depth/image_raw"));
    assert_eq!(count("/gazepick/trial"), None);
    assert!(count("/glasses/gaze").is_some_and(|n| n > 200 * 4), "{v}");
    // Refused without --overwrite; the input is never the output.
    let out = gazepick(&["stretch", s(short), s(short), "--seconds", "2"]);
    assert!(!out.status.success());
    let dir = tempfile::tempdir().expect("tmp");
    let target = dir.path().join("x.mcap");
    std::fs::write(&target, b"keep").expect("write");
    let out = gazepick(&["stretch", s(short), s(&target), "--seconds", "2"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("--overwrite"), "{err}");
    assert_eq!(std::fs::read(&target).expect("read"), b"keep");
}

/// `python3 scripts/mcap_to_rosbag.py MCAP OUT ARGS`; `false` (with the reason printed) when
/// `rosbags` is not installed outside CI.
fn to_rosbag(mcap: &Path, out: &Path, args: &[&str]) -> bool {
    let probe = Command::new("python3").args(["-c", "import rosbags, mcap"]).output();
    if !probe.as_ref().is_ok_and(|o| o.status.success()) {
        assert!(std::env::var_os("CI").is_none(), "python3 with rosbags and mcap is required under CI");
        eprintln!("skipped: python3 -c 'import rosbags, mcap' failed (pip install rosbags mcap)");
        return false;
    }
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/mcap_to_rosbag.py");
    let out = Command::new("python3").arg(script).arg(mcap).arg(out).args(args).output().expect("python3");
    assert!(out.status.success(), "mcap_to_rosbag {args:?}: {}", String::from_utf8_lossy(&out.stderr));
    true
}

#[test]
fn ros1_bags_and_rosbag2_bags_answer_as_their_mcap() {
    let (short, _) = logs();
    let scene = short.with_file_name("scene_00000.mcap");
    let dir = tempfile::tempdir().expect("tmp");
    let mut bags: Vec<(String, PathBuf)> = Vec::new();
    for c in ["none", "bz2", "lz4"] {
        let bag = dir.path().join(format!("scene_{c}.bag"));
        if !to_rosbag(&scene, &bag, &["--bag", c]) {
            return;
        }
        bags.push((format!("bag {c}"), bag));
    }
    for layout in ["iron", "humble"] {
        let bag = dir.path().join(format!("scene_{layout}"));
        assert!(to_rosbag(&scene, &bag, &["--db3", layout]));
        let db3 = bag.join(format!("scene_{layout}.db3"));
        bags.push((format!("rosbag2 {layout} folder"), bag));
        bags.push((format!("rosbag2 {layout} .db3"), db3));
    }
    // A fixed robot latency: estimates are ready at the same stamp whatever the reading took.
    let run = |log: &Path| {
        let (code, out, mb) = peak(&["run", s(log), "--robot-latency-ms", "50", "--json"]);
        assert_eq!(code, 0, "run {}", log.display());
        (untimed(&json(&out)), mb)
    };
    let (want, _) = run(&scene);
    let answers = want["answers"].as_array().map_or(0, Vec::len);
    assert!(answers >= 2 && want["estimates"].as_array().is_some_and(|e| !e.is_empty()), "{want}");
    let estimate = |log: &Path| {
        let (code, out, _) = peak(&["estimate", s(log), "--json"]);
        assert_eq!(code, 0, "estimate {}", log.display());
        untimed(&json(&out))
    };
    let want_estimate = estimate(&scene);
    let (code, out, _) = peak(&["inspect", s(&scene), "--json"]);
    assert_eq!(code, 0);
    let want_topics = json(&out)["topics"].clone();
    let counts = |topics: &Value| -> Vec<(String, u64)> {
        let mut c: Vec<(String, u64)> = topics
            .as_array()
            .into_iter()
            .flatten()
            .filter(|t| t["encoding"] != "json")
            .map(|t| (t["topic"].as_str().unwrap_or("").to_string(), t["messages"].as_u64().unwrap_or(0)))
            .collect();
        c.sort();
        c
    };
    for (what, log) in &bags {
        let (got, _) = run(log);
        assert_eq!(got["answers"], want["answers"], "{what}: answers");
        assert_eq!(got["estimates"], want["estimates"], "{what}: estimates");
        assert_eq!(got["glasses_frames"], want["glasses_frames"], "{what}");
        assert_eq!(estimate(log), want_estimate, "{what}: estimate");
        let (code, out, _) = peak(&["inspect", s(log), "--json"]);
        assert_eq!(code, 0, "inspect {what}");
        let info = json(&out);
        assert_eq!(counts(&info["topics"]), counts(&want_topics), "{what}: topics and counts");
        let kind = if what.starts_with("bag") { "bag" } else { "db3" };
        assert_eq!(info["kind"], kind, "{what}");
    }
    // The page takes a bag as it takes the MCAP (same objects, same replayed answers); a .db3 it
    // refuses with the reason (sqlite is not in the browser build).
    let start = std::time::Instant::now();
    let mut page = gazepick_web::demo::Demo::new(None, Box::new(move || start.elapsed().as_secs_f64() * 1e3));
    let from_mcap = page.load(&std::fs::read(&scene).expect("mcap"), "scene.mcap").expect("page: mcap").clone();
    let centres = |s: &gazepick_web::page::Summary| -> Vec<[f64; 3]> { s.objects.iter().map(|o| o.center_m).collect() };
    let picks = |s: &gazepick_web::page::Summary| -> Vec<(Option<usize>, gazepick_core::session::Action)> {
        s.replay.answers.iter().map(|a| (a.answer.chosen(), a.answer.action.clone())).collect()
    };
    for c in ["bz2", "lz4"] {
        let bag = dir.path().join(format!("scene_{c}.bag"));
        let got = page.load(&std::fs::read(&bag).expect("bag"), "scene.bag").expect("page: bag").clone();
        assert_eq!(centres(&got), centres(&from_mcap), "page, {c} bag: objects");
        assert_eq!(picks(&got), picks(&from_mcap), "page, {c} bag: answers");
    }
    let db3 = std::fs::read(dir.path().join("scene_iron/scene_iron.db3")).expect("db3");
    let e = page.load(&db3, "scene.db3").expect_err("the page has no sqlite").to_string();
    assert!(e.contains(".db3") && e.contains("gazepick run"), "{e}");

    // A bag of the long log streams as its MCAP does: memory does not grow with it.
    let (_, long) = logs();
    let long_bag = dir.path().join("long.bag");
    assert!(to_rosbag(long, &long_bag, &["--bag", "lz4"]));
    let long_db3 = dir.path().join("long_db3");
    assert!(to_rosbag(long, &long_db3, &["--db3", "humble"]));
    let (_, mcap_mb) = run(long);
    for log in [long_bag, long_db3] {
        let (got, mb) = run(&log);
        assert_eq!(got["estimates"].as_array().map_or(0, Vec::len), 18, "{}", log.display());
        assert!(mb < mcap_mb + 60.0, "{}: peak {mb:.0} MB, the MCAP's {mcap_mb:.0} MB", log.display());
    }
}

/// `gazepick live`'s way of running a log (issue 24): robot frames estimated elsewhere and handed
/// back late (latest wins), a 10 ms hold for the robot topics and none for gaze, so each trigger
/// is answered as soon as the data its answer reads is in. With a fixed robot latency it gives
/// the answers of the log run (1 s hold, estimates in line) on the same log, message for message.
#[test]
fn a_run_fed_as_live_feeds_it_answers_as_the_log_run() {
    use gazepick_core::io::messages::{stream_messages, Flow};
    use gazepick_core::pipeline::{run_log, EstimateJob, LogRun, RunOptions};
    let (short, _) = logs();
    let bytes = std::fs::read(short).expect("log");
    let model = gazepick_core::matching::onnx::OnnxEmbedder::open(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("models/siamese-mobilenetv2.onnx"),
    )
    .expect("committed model");
    let clock = || 0.0;
    let mut opts = RunOptions { robot_latency_ms: Some(120.0), pick_threshold: Some(0.0), ..RunOptions::default() };
    let reference = run_log(&bytes, "log", None, &model, &opts, &clock).expect("log run").report;
    assert!(reference.answers.len() >= 2, "{} answers", reference.answers.len());

    opts.log.hold_ns = 10_000_000;
    opts.log.gaze_hold_ns = 0;
    // An estimate comes back this many messages after its frame was handed out (~25 ms of log).
    for late_by in [1, 40] {
        let mut run = LogRun::new("log", None, &model, &opts, &clock).expect("run");
        run.defer_estimates();
        let mut in_flight: Option<(EstimateJob, usize)> = None;
        let (mut seen, mut max_backlog) = (0, 0);
        stream_messages(&bytes[..], usize::MAX, |msg| {
            run.push(&msg, &mut ())?;
            seen += 1;
            if let Some((job, at)) = in_flight.take() {
                if seen >= at + late_by {
                    run.add_estimated(job.run(&model, None, &clock), &mut ())?;
                } else {
                    in_flight = Some((job, at));
                }
            }
            if in_flight.is_none() {
                in_flight = run.next_job().map(|j| (j, seen));
            }
            max_backlog = max_backlog.max(usize::from(in_flight.is_some()));
            Ok(Flow::Go)
        })
        .expect("stream");
        if let Some((job, _)) = in_flight {
            run.add_estimated(job.run(&model, None, &clock), &mut ()).expect("last estimate");
        }
        assert_eq!(run.superseded(), 0, "a 2 s robot period leaves nothing to supersede");
        let report = run.finish(&mut ()).expect("finish").report;
        assert!(max_backlog <= 1);
        let key = |r: &gazepick_core::pipeline::RunReport| -> Vec<String> {
            r.answers
                .iter()
                .map(|a| {
                    let crops: Vec<_> = a.crops.iter().map(|c| (c.stamp_ns, c.box_px, c.gaze_px)).collect();
                    let t = &a.answer;
                    format!(
                        "{} {:?} {:?} {crops:?} {}",
                        t.trigger.stamp_ns, t.action, t.probability, t.estimate_stamp_ns
                    )
                })
                .collect()
        };
        assert_eq!(key(&report), key(&reference), "late by {late_by} messages");
        let stamps =
            |r: &gazepick_core::pipeline::RunReport| r.estimates.iter().map(|e| e.stamp_ns).collect::<Vec<_>>();
        assert_eq!(stamps(&report), stamps(&reference));
    }
}
