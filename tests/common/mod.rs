//! What the end-to-end tests share: the CLI, generated logs, and rewriting a log message by
//! message. (Each test binary uses a part of it.)
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use gazepick_core::io::mcapread::{for_each_message, MAX_RECORD_BYTES};
use serde_json::Value;

/// Run the `gazepick` binary.
pub fn gazepick(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gazepick")).args(args).output().expect("run gazepick")
}

/// The JSON a successful command printed.
pub fn stdout_json(out: &Output) -> Value {
    assert!(out.status.success(), "failed: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

/// `args` fail with exit code 1, an `Error: ` line naming every needle, and no panic.
pub fn fails_with(args: &[&str], needles: &[&str]) {
    let out = gazepick(args);
    assert_eq!(out.status.code(), Some(1), "{args:?} should fail with exit code 1");
    let err = String::from_utf8_lossy(&out.stderr);
    // Mesa may print its own noise first (XDG_RUNTIME_DIR); our message is a line of its own.
    assert!(err.lines().any(|l| l.starts_with("Error: ")), "{err}");
    for n in needles {
        assert!(err.contains(n), "expected {n:?} in {err}");
    }
    assert!(!err.contains("panicked"), "{err}");
}

/// `../shared/data/SUB` (or under `$GAZEPICK_SHARED_DATA`) when it holds `file`; else `None`
/// with a loud note, and a failure under CI, where the data must be there.
pub fn shared_data(sub: &str, file: &str) -> Option<std::path::PathBuf> {
    let dir = std::env::var_os("GAZEPICK_SHARED_DATA")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data"))
        .join(sub);
    if dir.join(file).is_file() {
        return Some(dir);
    }
    assert!(std::env::var_os("CI").is_none(), "{} is missing under CI", dir.join(file).display());
    eprintln!("\n*** real-data test NOT RUN: {} is missing ***\n", dir.join(file).display());
    None
}

/// A path as `&str`.
pub fn s(p: &Path) -> &str {
    p.to_str().expect("utf8 path")
}

/// `count` occlusion200 scenes with a wearer trial each (every third glasses frame, to keep the
/// software renderer's time down), each trial also as a Pupil Cloud export with `pupil`, in
/// `CARGO_TARGET_TMPDIR/name`.
pub fn generate_logs(name: &str, count: usize, pupil: bool) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    let spec = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/occlusion200.toml");
    let count = count.to_string();
    let mut args = vec!["generate", "--spec", s(&spec), "--count", &count, "--wearer", "--frame-step", "3"];
    if pupil {
        args.push("--pupil");
    }
    args.extend(["--out", s(&dir)]);
    let out = gazepick(&args);
    assert!(out.status.success(), "generate failed: {}", String::from_utf8_lossy(&out.stderr));
    dir
}

/// `gazepick run ARGS --json`, its report (exit 0 or 3).
pub fn run_json(args: &[&str]) -> Value {
    let out = gazepick(&[&["run"], args, &["--json"]].concat());
    assert!(
        matches!(out.status.code(), Some(0 | 3)),
        "run {args:?}: {:?} {}",
        out.status.code(),
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("JSON on stdout")
}

/// A second log and which of its topics to take.
pub type Extra<'a> = (&'a Path, &'a dyn Fn(&str) -> bool);

/// Copy `input` to `out`, passing each message through `f(topic, data)` (`None` drops it) and
/// adding `extra`'s messages on the topics `take` accepts.
pub fn rewrite(input: &Path, out: &Path, mut f: impl FnMut(&str, &[u8]) -> Option<Vec<u8>>, extra: Option<Extra<'_>>) {
    let mut w = mcap::WriteOptions::new()
        .create(std::io::BufWriter::new(std::fs::File::create(out).expect("create")))
        .expect("writer");
    let mut ids = std::collections::BTreeMap::<(usize, u16), u16>::new();
    let sources: Vec<(PathBuf, bool)> = std::iter::once((input.to_path_buf(), true))
        .chain(extra.iter().map(|(p, _)| (p.to_path_buf(), false)))
        .collect();
    for (k, (path, first)) in sources.iter().enumerate() {
        let bytes = std::fs::read(path).expect("read");
        for_each_message(&bytes, MAX_RECORD_BYTES, |m| {
            let ch = m.channel;
            let data = if *first {
                match f(&ch.topic, m.data) {
                    Some(d) => d,
                    None => return Ok(()),
                }
            } else if extra.is_some_and(|(_, take)| take(&ch.topic)) {
                m.data.to_vec()
            } else {
                return Ok(());
            };
            let id = *ids.entry((k, ch.id)).or_insert_with(|| {
                let schema = w.add_schema(&ch.schema_name, &ch.schema_encoding, &ch.schema_data).expect("schema");
                w.add_channel(schema, &ch.topic, &ch.message_encoding, &Default::default()).expect("channel")
            });
            let h = mcap::records::MessageHeader {
                channel_id: id,
                sequence: 0,
                log_time: m.log_time,
                publish_time: m.log_time,
            };
            w.write_to_known_channel(&h, &data).expect("write");
            Ok(())
        })
        .expect("read");
    }
    w.finish().expect("finish");
}

/// A report (or a part of one) less what depends on timing and on the input's name: keys ending
/// in `_ms`, and `log`.
pub fn untimed(v: &Value) -> Value {
    match v {
        Value::Object(m) => Value::Object(
            m.iter()
                .filter(|(k, _)| !k.ends_with("_ms") && *k != "log")
                .map(|(k, x)| (k.clone(), untimed(x)))
                .collect(),
        ),
        Value::Array(a) => Value::Array(a.iter().map(untimed).collect()),
        other => other.clone(),
    }
}
