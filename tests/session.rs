//! Sessions end to end: one wearer makes several picks in one recording (`generate --wearer
//! --picks 4`: one calibration offset, four objects one after the other), and `gazepick run
//! --localize` learns the offset from the sure picks and takes it out of the later ones' gaze;
//! and the protocol's session variant (`eval identify --session`) with its pick/ask figures.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use serde_json::Value;

mod common;
use common::{gazepick, run_json, s};

const SCENES: usize = 2;
const PICKS: usize = 4;

/// Session logs generated once per test run: occlusion200 scenes, four picks each.
fn logs() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("session_logs");
        let _ = std::fs::remove_dir_all(&dir);
        let spec = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/occlusion200.toml");
        let (count, picks) = (SCENES.to_string(), PICKS.to_string());
        let args =
            ["generate", "--spec", s(&spec), "--count", &count, "--wearer", "--picks", &picks, "--frame-step", "3"];
        let out = gazepick(&[&args[..], &["--out", s(&dir)]].concat());
        assert!(out.status.success(), "generate failed: {}", String::from_utf8_lossy(&out.stderr));
        dir
    })
}

fn xy(v: &Value) -> [f64; 2] {
    let a: Vec<f64> = v.as_array().expect("pair").iter().filter_map(Value::as_f64).collect();
    [a[0], a[1]]
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// The learned offset: it moves only on picks (never on an "ask"), each answer's gaze is
/// corrected by the offset learned before it (the crops' centres move by it against a run that
/// does not learn). Whether it nears the simulated offset is not asserted here: with the
/// simulated fixation error (1.5 degrees per axis) as large as the offsets (0.5-3), two sessions
/// of four picks cannot tell (a first version asserted it and passed or failed with the
/// confidence model's choice of picks); `eval identify --session` measures it over 100 sessions
/// (docs/BENCHMARKS.md) and `core::glasses::calibration`'s tests hold the estimator to it.
#[test]
fn the_gaze_offset_is_learned_from_sure_picks_and_taken_out_of_later_gaze() {
    let index: Value = serde_json::from_slice(&std::fs::read(logs().join("index.json")).expect("index")).expect("json");
    let (mut learned_error, mut no_correction, mut shifted, mut learned_in_all) = (0.0, 0.0, 0, 0);
    for i in 0..SCENES {
        let log = logs().join(format!("scene_{i:05}.mcap"));
        let picks = index["scenes"][i]["picks"].as_array().expect("picks in the index");
        assert_eq!(picks.len(), PICKS);
        let truth = xy(&picks[0]["calibration_offset_deg"]);
        assert!(picks.iter().all(|p| xy(&p["calibration_offset_deg"]) == truth), "one offset per session");
        let fixed = ["--localize", "--robot-latency-ms", "100"];
        let learning = run_json(&[&[s(&log)], &fixed[..]].concat());
        let plain = run_json(&[&[s(&log)], &fixed[..], &["--no-offset-learning"]].concat());
        assert!(plain["gaze_offset"].is_null() && learning["gaze_offset"]["picks"].is_u64());
        let answers = learning["answers"].as_array().expect("answers");
        let mut learned = 0;
        for a in answers {
            let applied = &a["gaze_offset"];
            assert_eq!(
                applied["picks"].as_u64(),
                Some(learned),
                "answer {}: applied what was learned before it",
                a["trigger"]["id"]
            );
            let pick = a["action"]["kind"] == "pick";
            if a["offset_learned"] == true {
                assert!(pick, "learned from an answer that was not a pick: {}", a["action"]);
                learned += 1;
            }
            // Against the run that does not learn: the same trigger's crops, moved by the offset.
            let other =
                plain["answers"].as_array().expect("answers").iter().find(|b| b["trigger"]["id"] == a["trigger"]["id"]);
            let (Some(other), true) = (other, learned > 0 && applied["picks"].as_u64() > Some(0)) else { continue };
            let off = xy(&applied["offset_deg"]);
            let (c, p) = (xy(&a["crops"][0]["gaze_px"]), xy(&other["crops"][0]["gaze_px"]));
            let moved = [c[0] - p[0], c[1] - p[1]];
            // Invisible's focal length ~766 px: right moves the gaze left, up moves it down.
            let expected = [-766.0 * off[0].to_radians(), 766.0 * off[1].to_radians()];
            let agree = moved[0] * expected[0] + moved[1] * expected[1];
            let (m, e) = (moved[0].hypot(moved[1]), expected[0].hypot(expected[1]));
            assert!(
                e < 3.0 || (agree > 0.9 * m * e && (m - e).abs() < 0.3 * e + 3.0),
                "crops moved {moved:?}, offset says {expected:?}"
            );
            shifted += 1;
        }
        let end = xy(&learning["gaze_offset"]["offset_deg"]);
        assert_eq!(
            learning["gaze_offset"]["picks"].as_u64(),
            Some(learned),
            "the report's offset rests on the learned picks"
        );
        assert!(end[0].hypot(end[1]) <= 6.0 + 1e-9, "the estimate is capped at 6 degrees: {end:?}");
        learned_in_all += learned;
        eprintln!("session {i}: simulated offset {truth:?}, learned {end:?} from {learned} picks");
        learned_error += dist(end, truth);
        no_correction += dist([0.0, 0.0], truth);
    }
    eprintln!("learned offsets {learned_error:.2} deg off in all, {no_correction:.2} without correction; {shifted} answers corrected");
    assert!(learned_in_all >= 2, "only {learned_in_all} picks were learned from");
    assert!(shifted >= 2, "only {shifted} answers were corrected by a learned offset");
}

/// Working on a fixation's frames while its dwell runs (the default) changes no answer: the
/// same objects, probabilities, actions and crops as a run that does all the work after the
/// trigger (`--no-prepare`); and the trigger takes most of its crops' embeddings and the
/// localisation frame's blobs from that work (`reused`), whose time is reported apart
/// (`prepared_ms`). How much faster it answers is measured, not asserted (docs/BENCHMARKS.md,
/// "Trigger latency with localisation").
#[test]
fn working_on_the_fixation_ahead_changes_no_answer_and_leaves_the_trigger_the_match() {
    let (mut crops, mut reused_crops, mut answers, mut reused_blobs) = (0, 0, 0, 0);
    for i in 0..SCENES {
        let log = logs().join(format!("scene_{i:05}.mcap"));
        let fixed = [s(&log), "--localize", "--robot-latency-ms", "100"];
        let ahead = run_json(&fixed);
        let after = run_json(&[&fixed[..], &["--no-prepare"]].concat());
        let (a, b) = (ahead["answers"].as_array().expect("answers"), after["answers"].as_array().expect("answers"));
        assert_eq!(a.len(), b.len());
        for (x, y) in a.iter().zip(b) {
            for key in ["trigger", "outcome", "probability", "action", "crops", "localized", "gaze_offset"] {
                assert_eq!(x[key], y[key], "answer {}: {key} differs", x["trigger"]["id"]);
            }
            assert_eq!(y["reused"]["crops"], 0);
            assert_eq!(y["prepared_ms"], 0.0);
            let n = x["reused"]["crops"].as_u64().expect("reused crops");
            assert!(n <= x["glasses_crops"].as_u64().expect("crops"));
            assert!(n == 0 || x["prepared_ms"].as_f64() > Some(0.0), "{x}");
            crops += x["glasses_crops"].as_u64().expect("crops");
            reused_crops += n;
            reused_blobs += u64::from(x["reused"]["blobs"] == true);
            answers += 1;
        }
    }
    eprintln!("worked ahead: {reused_crops} of {crops} crops, the blobs of {reused_blobs} of {answers} answers");
    assert!(answers >= 4, "{answers} answers");
    // A crop whose gaze window ends after the trigger is cut at the trigger; the rest are ready.
    assert!(reused_crops * 10 >= crops * 6, "{reused_crops} of {crops} crops worked ahead");
    assert!(reused_blobs * 10 >= answers * 8, "the blobs of {reused_blobs} of {answers} answers worked ahead");
}

/// `eval identify --session --localize` on a few scenes of seed 31337, JSON.
fn eval_sessions(extra: &[&str]) -> Value {
    let base = [
        "eval",
        "identify",
        "--session",
        "--localize",
        "--count",
        "6",
        "--seed",
        "31337",
        "--unseen-count",
        "0",
        "--json",
    ];
    let out = gazepick(&[&base[..], extra].concat());
    assert!(out.status.success(), "eval {extra:?}: {}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).expect("JSON")
}

/// The protocol's session variant, the figures' own code: answers pick or ask with a calibrated
/// probability, the picks are mostly right, the learned offsets rest on picks; and a wearer
/// without any calibration offset learns (nearly) none and loses nothing by the learning.
#[test]
fn sessions_in_the_protocol_pick_ask_and_learn() {
    let f = |v: &Value, k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    let v = eval_sessions(&[]);
    let (trials, top1, coverage, precision, ece) =
        (f(&v, "trials"), f(&v, "top1_shipped"), f(&v, "coverage"), f(&v, "precision_at_coverage"), f(&v, "ece"));
    eprintln!("sessions: {trials} trials, top-1 {top1:.3}, coverage {coverage:.3} at precision {precision:.3}, ECE {ece:.3}, offset {}", v["offset_error"]);
    assert!(v["session"] == true && trials >= 20.0, "{trials} trials");
    assert_eq!(f(&v, "confidence_answers"), trials, "every answer has a calibrated probability");
    // Measured 2026-12-18 (docs/BENCHMARKS.md, "Picks a robot can act on"); floors well below.
    assert!(top1 >= 0.7, "top-1 {top1:.3}");
    assert!(coverage >= 0.3 && precision >= 0.85, "coverage {coverage:.3}, precision {precision:.3}");
    assert!(precision >= top1, "the picks ({precision:.3}) are no more often right than all answers ({top1:.3})");
    assert!(ece <= 0.2, "expected calibration error {ece:.3}");
    let curve = v["risk_coverage"].as_array().expect("risk-coverage curve");
    assert!(curve.len() >= 10 && curve[0]["coverage"] == 1.0, "{curve:?}");

    let dir = tempfile::tempdir().expect("tmp");
    let spec = dir.path().join("zero-offset.toml");
    let text =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/occlusion200.toml")).expect("spec");
    std::fs::write(&spec, text + "\n[wearer]\ncalibration_offset_deg = [0.0, 0.0]\n").expect("write");
    let learning = eval_sessions(&["--spec", s(&spec)]);
    let plain = eval_sessions(&["--spec", s(&spec), "--no-offset-learning"]);
    let error = learning["offset_error"]["median_error_deg"].as_f64();
    let (a, b) = (f(&learning, "top1_shipped"), f(&plain, "top1_shipped"));
    eprintln!("no calibration offset: learned offsets {error:?} deg (median after 3 picks), top-1 {a:.3} learning vs {b:.3} not");
    // Measured 1.10 deg: the fixation error (1.5 deg per axis) over a few picks.
    assert!(error.is_some_and(|e| e <= 1.6), "a wearer without offset: the learned one is {error:?} deg");
    assert!(a >= b - 0.05, "learning an offset that is not there cost top-1: {a:.3} vs {b:.3}");
}
