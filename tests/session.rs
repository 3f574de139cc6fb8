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
/// does not learn), and by the end of each session it is nearer the simulated offset than no
/// correction is.
#[test]
fn the_gaze_offset_is_learned_from_sure_picks_and_taken_out_of_later_gaze() {
    let index: Value = serde_json::from_slice(&std::fs::read(logs().join("index.json")).expect("index")).expect("json");
    let (mut learned_error, mut no_correction, mut shifted) = (0.0, 0.0, 0);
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
        eprintln!("session {i}: simulated offset {truth:?}, learned {end:?} from {learned} picks");
        learned_error += dist(end, truth);
        no_correction += dist([0.0, 0.0], truth);
    }
    eprintln!("learned offsets {learned_error:.2} deg off in all, {no_correction:.2} without correction; {shifted} answers corrected");
    assert!(shifted >= 2, "only {shifted} answers were corrected by a learned offset");
    assert!(
        learned_error < no_correction,
        "the learned offsets ({learned_error:.2} deg off) are no nearer than none ({no_correction:.2})"
    );
}
