//! A robot that turns round the table: `generate --views 3` logs (each view's camera pose on
//! /tf) fused by `estimate --views all` refine the occluded objects' centres against the
//! single-view estimate of the same log; a view whose TF is missing is skipped with a warning
//! naming it, not fused with a wrong pose.

use std::path::{Path, PathBuf};

use serde_json::Value;

mod common;
use common::{gazepick, rewrite, s, stdout_json};

const SCENES: usize = 6;

/// `SCENES` occlusion200 scenes on the test seeds, 3 views over +-20 degrees each.
fn logs(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    let spec = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/occlusion200.toml");
    let count = SCENES.to_string();
    let out = gazepick(&[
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
    ]);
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
        .map(|o| xyz(&o["center_m"]).distance(c))
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn turned_views_refine_occluded_objects_and_a_view_without_tf_is_skipped() {
    let dir = logs("views_logs");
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

    // The second view's TF dropped: that view is skipped by name, the other two fused.
    let log = dir.join("scene_00000.mcap");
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
