//! A robot that turns round the table: `generate --views 3` logs (each view's camera pose on
//! /tf) fused by `estimate --views all` refine the occluded objects' centres against the
//! single-view estimate of the same log; a view whose TF is missing is skipped with a warning
//! naming it, not fused with a wrong pose.

use std::path::{Path, PathBuf};

use serde_json::Value;

mod common;
use common::{gazepick, rewrite, s, stdout_json};

const SCENES: usize = 6;

/// `count` occlusion200 scenes on the test seeds, 3 views over +-20 degrees each, with `extra`
/// flags.
fn logs(name: &str, count: usize, extra: &[&str]) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    let spec = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/occlusion200.toml");
    let count = count.to_string();
    let mut args = vec![
        "generate",
        "--spec",
        s(&spec),
        "--seed",
        "4242",
        "--count",
        &count,
        "--views",
        "3",
        "--head-sweep",
        "20",
        "--out",
        s(&dir),
    ];
    args.extend_from_slice(extra);
    let out = gazepick(&args);
    assert!(out.status.success(), "generate failed: {}", String::from_utf8_lossy(&out.stderr));
    dir
}

fn xyz(v: &Value) -> glam::DVec3 {
    let c: Vec<f64> = v.as_array().expect("xyz").iter().filter_map(Value::as_f64).collect();
    glam::DVec3::new(c[0], c[1], c[2])
}

/// The truth's objects of a log: centre and visible fraction in the first view.
fn truth(path: &Path) -> Vec<(glam::DVec3, f64)> {
    let bytes = std::fs::read(path).expect("read log");
    let msgs = gazepick_core::io::log::messages_on(&bytes, "/gazepick/ground_truth").expect("truth");
    let t: Value = serde_json::from_slice(&msgs[0]).expect("json");
    t["objects"]
        .as_array()
        .expect("objects")
        .iter()
        .map(|o| (xyz(&o["superquadric"]["center_m"]), o["visible_fraction"].as_f64().expect("visible")))
        .collect()
}

/// The distance from `c` to the nearest estimated centre, m.
fn centre_error(est: &Value, c: glam::DVec3) -> f64 {
    est["objects"]
        .as_array()
        .expect("objects")
        .iter()
        // `estimate --json`'s objects, or a run's estimates' (the superquadric whole).
        .map(|o| if o["center_m"].is_null() { &o["superquadric"]["center_m"] } else { &o["center_m"] })
        .map(|centre| xyz(centre).distance(c))
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn turned_views_refine_occluded_objects_and_a_view_without_tf_is_skipped() {
    let dir = logs("views_logs", SCENES, &[]);
    let (mut single, mut fused, mut occluded) = (0.0, 0.0, 0);
    for i in 0..SCENES {
        let log = dir.join(format!("scene_{i:05}.mcap"));
        let one = stdout_json(&gazepick(&["estimate", s(&log), "--json"]));
        let all = stdout_json(&gazepick(&["estimate", s(&log), "--views", "all", "--json"]));
        assert_eq!(all["views"]["used_ns"].as_array().map(Vec::len), Some(3), "{}", all["views"]);
        for (c, visible) in truth(&log) {
            let (e1, e3) = (centre_error(&one, c), centre_error(&all, c));
            // Every object found in the fused estimate, none far off.
            assert!(e3 < 0.03, "scene {i}: an object at {c} is {e3} m from the nearest fused estimate");
            if visible < 0.7 {
                single += e1.min(0.05);
                fused += e3;
                occluded += 1;
            }
        }
    }
    assert!(occluded >= 3, "only {occluded} occluded objects");
    let (single, fused) = (single / occluded as f64, fused / occluded as f64);
    eprintln!("occluded objects' centre error: {:.1} mm in one view, {:.1} mm in three", single * 1e3, fused * 1e3);
    assert!(fused < 0.8 * single, "{occluded} occluded objects: {single} m in one view, {fused} m fused");

    // `estimate --at` picks the view nearest the time asked for (views 1 s apart), not the first.
    let log = dir.join("scene_00000.mcap");
    let at = |t: &str| stdout_json(&gazepick(&["estimate", s(&log), "--at", t, "--json"]))["objects"].clone();
    let views: Vec<Value> = ["0", "1", "2"].into_iter().map(at).collect();
    assert!(views[0] != views[1] && views[1] != views[2] && views[0] != views[2], "--at 0/1/2 gave the same frame");
    assert_eq!(at("0.4"), views[0]);
    assert_eq!(at("0.6"), views[1]);
    assert_eq!(at("9"), views[2]);

    // The second view's TF dropped: that view is skipped by name, the other two fused.
    let cut = dir.join("no_tf_view.mcap");
    let mut tf = 0;
    rewrite(
        &log,
        &cut,
        |topic, data| {
            if topic == "/tf" {
                tf += 1;
                if tf == 2 {
                    return None;
                }
            }
            Some(data.to_vec())
        },
        None,
    );
    let out = gazepick(&["estimate", s(&cut), "--views", "all", "--json"]);
    let v = stdout_json(&out);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(v["views"]["used_ns"], serde_json::json!([1_000_000_000i64, 3_000_000_000i64]), "{err}");
    assert!(err.contains("2000000000 ns") && err.contains("skipped"), "{err}");
    assert_eq!(v["views"]["skipped"].as_array().map(Vec::len), Some(1));
}

/// The centre errors (m) of the objects less than 70 % visible in the first view, in `est`.
fn occluded_errors(truth: &[(glam::DVec3, f64)], est: &Value) -> Vec<f64> {
    truth.iter().filter(|(_, visible)| *visible < 0.7).map(|(c, _)| centre_error(est, *c).min(0.05)).collect()
}

#[test]
fn run_and_the_page_fuse_the_views_and_answer_with_the_newest_fused_estimate() {
    let dir = logs("views_run_logs", SCENES, &["--wearer", "--frame-step", "6"]);
    let run = |log: &Path, views: &str| {
        let flags = ["--robot-period-s", "0.5", "--robot-latency-ms", "1", "--json", "--views", views];
        stdout_json(&gazepick(&[&["run", s(log)][..], &flags].concat()))
    };
    let (mut single, mut fused, mut on_fused) = (Vec::new(), Vec::new(), 0);
    let start = std::time::Instant::now();
    let mut page = gazepick_web::demo::Demo::new(None, Box::new(move || start.elapsed().as_secs_f64() * 1e3));
    let mut page_mm = [0.0; 2];
    for i in 0..SCENES {
        let log = dir.join(format!("scene_{i:05}.mcap"));
        // The page fuses the log's robot frames (its camera moved) and says what that changed.
        let bytes = std::fs::read(&log).expect("log");
        let summary = serde_json::to_value(page.load(&bytes, "views.mcap").expect("page load")).expect("json");
        let r = &summary["refinement"];
        assert_eq!(r["views"].as_u64(), Some(3), "scene {i}: the page's refinement {r}");
        assert_eq!(summary["estimate"]["views"].as_u64(), Some(3));
        page_mm[0] += r["truth"]["first_view_mm"].as_f64().expect("first view error");
        page_mm[1] += r["truth"]["fused_mm"].as_f64().expect("fused error");
        let (one, three) = (run(&log, "1"), run(&log, "3"));
        let estimates = three["estimates"].as_array().expect("estimates");
        let views: Vec<u64> = estimates.iter().filter_map(|e| e["views"].as_u64()).collect();
        assert_eq!(views, [1, 2, 3], "scene {i}: views per estimate");
        for a in three["answers"].as_array().expect("answers") {
            let trigger_ns = a["trigger"]["stamp_ns"].as_i64().expect("trigger");
            // The newest estimate ready at the trigger, or a newer one.
            let newest_ready = estimates
                .iter()
                .filter(|e| e["ready_ns"].as_i64().is_some_and(|r| r <= trigger_ns))
                .filter_map(|e| e["stamp_ns"].as_i64())
                .max();
            let used_ns = a["estimate_stamp_ns"].as_i64().expect("estimate stamp");
            assert!(
                newest_ready.is_some_and(|n| used_ns >= n),
                "scene {i}: answered on {used_ns}, {newest_ready:?} ready"
            );
            let used = estimates.iter().find(|e| e["stamp_ns"].as_i64() == Some(used_ns)).expect("used estimate");
            on_fused += usize::from(used["views"].as_u64() > Some(1));
            if let Some(id) = a["object"]["id"].as_u64() {
                let objects = used["objects"].as_array().expect("objects");
                let o = objects.iter().find(|o| o["id"].as_u64() == Some(id)).expect("the answer's object");
                assert_eq!(o["superquadric"], a["object"]["superquadric"], "scene {i}: the answer's object");
            }
        }
        let t = truth(&log);
        let last = |r: &Value| r["estimates"].as_array().and_then(|e| e.last()).cloned().expect("an estimate");
        single.extend(occluded_errors(&t, &last(&one)));
        fused.extend(occluded_errors(&t, &last(&three)));
    }
    assert!(on_fused > 0, "no answer used a fused estimate");
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    eprintln!(
        "run, {} occluded objects' centre error in the last frame: {:.1} mm alone, {:.1} mm fused; {on_fused} answers on fused estimates",
        fused.len(),
        mean(&single) * 1e3,
        mean(&fused) * 1e3
    );
    assert!(fused.len() >= 2 && mean(&fused) < 0.8 * mean(&single), "{single:?} alone, {fused:?} fused");
    eprintln!(
        "page: every found object's centre error {:.1} mm in the first view, {:.1} mm fused",
        page_mm[0] / SCENES as f64,
        page_mm[1] / SCENES as f64
    );
    assert!(page_mm[1] < page_mm[0], "the page's fused estimates are no better: {page_mm:?}");
}

#[test]
fn views_on_what_is_not_a_log_and_sweeps_out_of_range_are_refused() {
    let dir = tempfile::tempdir().expect("tmp");
    let pcd = dir.path().join("cloud.pcd");
    std::fs::write(&pcd, b"# not read").expect("write");
    common::fails_with(&["estimate", s(&pcd), "--views", "all"], &["--views", "cloud.pcd", "is not a log"]);
    common::fails_with(
        &["generate", "--count", "1", "--views", "3", "--head-sweep", "200", "--out", s(&dir.path().join("g"))],
        &["--head-sweep 200", "0-90 degrees"],
    );
    let out = gazepick(&["estimate", s(&pcd), "--views", "0"]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("1-64") && !err.contains("panicked"), "{err}");
}
