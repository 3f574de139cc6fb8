//! `gazepick merge` and `gazepick eval merge` refuse what is not one whole run, naming the file,
//! the field and the value, and never replace a merged file without `--overwrite`. (That merged
//! runs equal one process's is `distributed/tests`, through Ray.)

use super::common::{fails_with, gazepick};

fn ok(args: &[&str]) {
    let run = gazepick(args);
    assert!(run.status.success(), "{args:?}: {}", String::from_utf8_lossy(&run.stderr));
}

#[test]
fn merge_refuses_missing_foreign_and_incomplete_shards_and_keeps_its_output() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().to_str().expect("utf8");
    for i in 0..2 {
        ok(&["generate", "--count", "3", "--no-mcap", "--out", out, "--shard", &format!("{i}/2")]);
    }
    let shard1 = dir.path().join("index-1-of-2.json");
    let good = std::fs::read_to_string(&shard1).expect("shard 1");
    std::fs::remove_file(&shard1).expect("rm");
    fails_with(&["merge", out], &["shard 1/2 is missing"]);
    // Another run's shard: its seed differs.
    let mut v: serde_json::Value = serde_json::from_str(&good).expect("json");
    v["seed"] = 99.into();
    std::fs::write(&shard1, v.to_string()).expect("write");
    fails_with(&["merge", out], &["index-1-of-2.json", "field seed: 99", "another run's shard"]);
    // A shard that stopped early.
    v["seed"] = serde_json::from_str::<serde_json::Value>(&good).expect("json")["seed"].clone();
    v["complete"] = false.into();
    std::fs::write(&shard1, v.to_string()).expect("write");
    fails_with(&["merge", out], &["index-1-of-2.json", "field complete: false"]);
    std::fs::write(&shard1, &good).expect("write");
    ok(&["merge", out]);
    let merged: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("index.json")).expect("index")).expect("json");
    let indices: Vec<u64> =
        merged["scenes"].as_array().expect("scenes").iter().filter_map(|s| s["index"].as_u64()).collect();
    assert_eq!(indices, [0, 1, 2]);
    assert_eq!(merged["shard"], serde_json::json!([0, 1]));
    fails_with(&["merge", out], &["index.json exists", "--overwrite"]);
    ok(&["merge", out, "--overwrite"]);
    assert!(shard1.is_file(), "the shard indexes stay");
}

#[test]
fn eval_merge_refuses_shards_of_other_runs() {
    let dir = tempfile::tempdir().expect("tmp");
    let f = |name: &str| dir.path().join(name).to_str().expect("utf8").to_string();
    ok(&["eval", "shape", "--count", "2", "--shard", "0/2", "--shard-out", &f("a.json")]);
    ok(&["eval", "shape", "--count", "3", "--shard", "1/2", "--shard-out", &f("b.json")]);
    fails_with(&["eval", "merge", &f("a.json"), &f("b.json")], &["b.json", "field run.count", "another run's shard"]);
    fails_with(&["eval", "merge", &f("a.json")], &["shard 1/2 is missing"]);
    fails_with(&["eval", "merge", &f("a.json"), &f("a.json")], &["both are shard 0/2"]);
    fails_with(
        &["eval", "shape", "--count", "2", "--shard", "0/2", "--shard-out", &f("a.json")],
        &["a.json", "exists"],
    );
    std::fs::write(f("c.json"), r#"{"format": "something else"}"#).expect("write");
    fails_with(&["eval", "merge", &f("c.json")], &["c.json", "field format: \"something else\""]);
}
