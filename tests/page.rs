//! The browser page's state (`gazepick-web`, run natively here): the same pipeline as the CLI on
//! generated logs, robot-only inputs, and the JSON shapes `www/gazepick.d.ts` declares.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use serde_json::Value;

mod common;
use common::{generate_logs, rewrite, run_json, s};

/// Two generated logs, once per test run.
fn log(i: usize) -> PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| generate_logs("page_logs", 2, false)).join(format!("scene_{i:05}.mcap"))
}

/// The browser demo's state (`gazepick-web`, here natively) runs the CLI's pipeline: same objects,
/// same answers on the recorded gaze; the visitor's gaze at the truth pixel gets a ranking of every
/// robot crop; a pointer held still fires the dwell trigger after the dwell and not before; a bad
/// drop names the file and keeps the loaded log.
#[test]
fn the_browser_demo_runs_the_same_pipeline_as_the_cli() {
    use gazepick_core::matching::choice::EmbedderKind;
    use gazepick_web::demo::Demo;
    let start = std::time::Instant::now();
    let clock = Box::new(move || start.elapsed().as_secs_f64() * 1e3);
    let model = gazepick_core::matching::onnx::OnnxEmbedder::open(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("models/siamese-mobilenetv2.onnx"),
    )
    .expect("committed model");
    let mut demo = Demo::new(Some(model), clock);
    for i in 0..2 {
        let path = log(i);
        let bytes = std::fs::read(&path).expect("log");
        let name = format!("scene_{i}.mcap");
        let cli = run_json(&[s(&path)]);
        let summary = demo.load(&bytes, &name).expect("load").clone();
        let cli_objects = cli["estimates"][0]["objects"].as_array().expect("objects").len();
        assert_eq!(summary.objects.len(), cli_objects, "{name}: objects");
        let chosen = |answers: Vec<Value>| -> Vec<Option<u64>> {
            answers
                .iter()
                .map(|a| a["outcome"]["unsure"].is_null().then(|| a["outcome"]["best"]["id"].as_u64()).flatten())
                .collect()
        };
        let ours = serde_json::to_value(&summary.replay.answers).expect("json");
        assert_eq!(
            chosen(ours.as_array().cloned().unwrap_or_default()),
            chosen(cli["answers"].as_array().cloned().unwrap_or_default()),
            "{name}: answers on the recorded gaze"
        );
        assert!(summary.objects.iter().all(|o| o.outline.len() >= 3), "{name}: outlines");
        let truth = summary.truth.clone().expect("generated logs carry their truth");
        let [x, y] = truth.pixel.expect("the target's gaze pixel");
        demo.show_frame(truth.frame).expect("frame");
        let a = demo.gaze_at(x, y).expect("gaze");
        let gazepick_core::session::Outcome::Identified(id) = &a.answer.outcome else { panic!("no objects") };
        assert_eq!(id.ranking.len(), demo.crop_ids().expect("crops").len(), "{name}: every crop ranked");
        // The pointer: still for less than the dwell (350 ms) does nothing; past it, one answer.
        let mut fired = Vec::new();
        for k in 0..40 {
            let t_ms = 1000.0 + 16.0 * f64::from(k);
            if let Some(a) = demo.pointer(t_ms, x + f64::from(k % 2), y).expect("pointer") {
                fired.push(t_ms - 1000.0);
                let gazepick_core::session::Outcome::Identified(d) = &a.answer.outcome else { panic!("no objects") };
                // A click where the dwell's fixation was (its mean, half a pixel off the first
                // click: near an object's edge that may crop another object) answers the same.
                let (tx, ty) = (f64::from(a.answer.trigger.x_px), f64::from(a.answer.trigger.y_px));
                let click = demo.gaze_at(tx, ty).expect("gaze");
                let gazepick_core::session::Outcome::Identified(c) = &click.answer.outcome else {
                    panic!("no objects")
                };
                assert_eq!(d.best.id, c.best.id, "{name}: dwell and click at its point agree");
                assert_eq!(d.ranking, c.ranking, "{name}: the same ranking, distance for distance");
            }
        }
        assert_eq!(fired.len(), 1, "{name}: the dwell fired at {fired:?} ms");
        assert!(fired[0] >= 350.0, "{name}: fired after {} ms", fired[0]);
    }
    demo.set_embedder(EmbedderKind::ColourTexture).expect("baseline");
    assert_eq!(demo.summary().expect("summary").replay.embedder, "colour-texture");
    let kept = demo.summary().expect("summary").log.clone();
    let bytes = std::fs::read(log(0)).expect("log");
    for (name, bad) in [("notes.txt", b"not a log".to_vec()), ("cut.mcap", bytes[..bytes.len() / 3].to_vec())] {
        let e = demo.load(&bad, name).expect_err("a bad drop");
        assert!(e.to_string().starts_with(name), "{e}");
        assert_eq!(demo.summary().expect("kept").log, kept, "{name} replaced the loaded log");
    }
    let outside = demo.gaze_at(-50.0, 20.0).expect_err("outside");
    assert!(outside.to_string().contains("outside"), "{outside}");
}

/// The page draws its first scene before the network is loaded (`Demo::awaiting_network`): the
/// robot side is the same as with the network given up front, answers wait with a reason, and once
/// the network is there the deferred load embeds the robot view and replays the recorded gaze to
/// the same answers.
#[test]
fn the_page_draws_before_its_network_loads_and_answers_the_same_after() {
    use gazepick_web::demo::Demo;
    let model = gazepick_core::matching::onnx::OnnxEmbedder::open(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("models/siamese-mobilenetv2.onnx"),
    )
    .expect("committed model");
    let start = std::time::Instant::now();
    let clock = move || start.elapsed().as_secs_f64() * 1e3;
    let bytes = std::fs::read(log(0)).expect("log");
    let mut eager = Demo::new(Some(model.clone()), Box::new(clock));
    let full = eager.load(&bytes, "scene_0.mcap").expect("load").clone();
    let mut lazy = Demo::awaiting_network(Box::new(clock));
    let first = lazy.load(&bytes, "scene_0.mcap").expect("load before the network").clone();
    assert!(first.replay_pending, "the load waits for the network");
    assert!(first.replay.answers.is_empty(), "no replay yet");
    assert_eq!(first.timings_ms.embed_ms, 0.0, "nothing embedded yet");
    let outlines = |s: &gazepick_web::page::Summary| -> Vec<String> {
        s.objects.iter().map(|o| serde_json::to_string(&o.outline).expect("json")).collect()
    };
    assert_eq!(outlines(&first), outlines(&full), "the same robot side");
    let truth = first.truth.clone().expect("truth");
    let [x, y] = truth.pixel.expect("pixel");
    lazy.show_frame(truth.frame).expect("frame");
    let waiting = lazy.gaze_at(x, y).expect_err("no network yet");
    assert!(waiting.to_string().contains("still loading"), "{waiting}");
    lazy.set_network(model);
    let done = lazy.replay_recorded().expect("deferred load finished").clone();
    assert!(!done.replay_pending);
    assert!(done.timings_ms.embed_ms > 0.0, "the robot view embedded now");
    let ids = |s: &gazepick_web::page::Summary| -> Vec<String> {
        s.replay.answers.iter().map(|a| serde_json::to_string(&a.answer.outcome).expect("json")).collect()
    };
    assert!(!ids(&full).is_empty(), "the log's recorded gaze answers");
    assert_eq!(ids(&done), ids(&full), "the same answers on the recorded gaze");
    eager.show_frame(truth.frame).expect("frame");
    let (a, b) = (lazy.gaze_at(x, y).expect("gaze"), eager.gaze_at(x, y).expect("gaze"));
    assert_eq!(
        serde_json::to_string(&a.answer.outcome).expect("json"),
        serde_json::to_string(&b.answer.outcome).expect("json"),
        "a gaze answers the same"
    );
}

/// The browser demo on inputs with the robot side only: a log without its glasses topics, and the
/// same robot frame as an organized PCD. Both estimate what `gazepick run` estimates on the full
/// log, a click on the robot view picks the object under it, and gazing is refused with a reason.
#[test]
fn the_browser_demo_takes_robot_only_logs_and_pcds() {
    use gazepick_web::demo::Demo;
    use gazepick_web::page::Input;
    let start = std::time::Instant::now();
    let mut demo = Demo::new(None, Box::new(move || start.elapsed().as_secs_f64() * 1e3));
    let full_bytes = std::fs::read(log(0)).expect("log");
    let full = demo.load(&full_bytes, "full.mcap").expect("full log").clone();
    assert_eq!(full.input, Input::Log);

    let dir = tempfile::tempdir().expect("tmp");
    let robot_only = dir.path().join("robot_only.mcap");
    rewrite(&log(0), &robot_only, |topic, d| (!topic.starts_with("/glasses")).then(|| d.to_vec()), None);
    let bytes = std::fs::read(&robot_only).expect("robot-only log");
    let summary = demo.load(&bytes, "robot_only.mcap").expect("robot-only log").clone();
    assert_eq!(summary.input, Input::RobotLog);
    assert_eq!((summary.glasses_px, summary.glasses_frames), ([0, 0], 0));
    let centres = |s: &gazepick_web::page::Summary| -> Vec<[f64; 3]> { s.objects.iter().map(|o| o.center_m).collect() };
    assert_eq!(centres(&summary), centres(&full), "the robot side does not depend on the glasses");
    for o in &summary.objects {
        let [u0, v0, u1, v1] = o.box_px;
        let picked = demo.pick(f64::from(u0 + u1) / 2.0, f64::from(v0 + v1) / 2.0).expect("pick");
        assert!(picked.is_some(), "nothing under object {}'s box centre", o.id);
    }
    assert_eq!(demo.pick(-5.0, 3.0).expect("off the image"), None);
    let e = demo.gaze_at(10.0, 10.0).expect_err("no wearer");
    assert!(e.to_string().contains("no wearer's view"), "{e}");
    assert!(demo.glasses_rgba().is_err());

    // The same depth + colour as a PCD (camera frame): the same objects (the log's superquadrics
    // are in base_link, the PCD's in the camera frame: compare through the log's camera pose).
    let frame = gazepick_core::io::log::read_robot_log(&full_bytes, &Default::default()).expect("robot log").frames;
    let f = frame.last().expect("a robot frame");
    let cloud =
        gazepick_core::base::cloud::cloud_from_depth(&f.depth, &f.camera, &glam::DAffine3::IDENTITY).expect("cloud");
    let colors = f.rgb.as_ref().expect("rgb").data.chunks_exact(3).map(|p| [p[0], p[1], p[2]]).collect();
    let cloud = gazepick_core::base::cloud::PointCloud { colors: Some(colors), ..cloud };
    let pcd = gazepick_core::io::pcd::write_pcd(&cloud, gazepick_core::io::pcd::PcdEncoding::BinaryCompressed);
    let from_pcd = demo.load(&pcd, "frame.pcd").expect("pcd").clone();
    assert_eq!(from_pcd.input, Input::Cloud);
    assert_eq!(from_pcd.objects.len(), full.objects.len(), "objects from the PCD");
    let base_from_camera = full.estimate.camera_from_frame.inverse();
    for o in &from_pcd.objects {
        let c = base_from_camera.transform_point3(glam::DVec3::from_array(o.center_m));
        let d =
            full.objects.iter().map(|n| glam::DVec3::from_array(n.center_m).distance(c)).fold(f64::INFINITY, f64::min);
        // The log's fit runs in base_link with the table's up as a prior, the PCD's in the camera
        // frame without: with the realistic sensor's missing depth they settle up to ~6 mm apart
        // (5.6 mm measured on this log, 2026-12-18; under 5 mm with the clean sensor).
        assert!(d < 0.008, "PCD object {} is {d} m from the log's nearest", o.id);
    }
    // An unorganized PCD cannot be drawn: a clear error, and the loaded input stays.
    let flat = gazepick_core::base::cloud::PointCloud::unorganized(
        cloud.points.iter().copied().filter(|p| p.is_finite()).collect(),
        glam::Vec3::ZERO,
    );
    let e = demo
        .load(&gazepick_core::io::pcd::write_pcd(&flat, gazepick_core::io::pcd::PcdEncoding::Binary), "flat.pcd")
        .expect_err("unorganized");
    assert!(e.to_string().contains("flat.pcd") && e.to_string().contains("unorganized"), "{e}");
    assert_eq!(demo.summary().expect("kept").log, "frame.pcd");
}

/// The page's JSON (a load's summary, an answer by either embedder, a glasses recording's
/// summary) has exactly the shapes `www/gazepick.d.ts` declares: every declared field with its
/// type, nothing undeclared. And the check itself fails on a missing, extra or mistyped field.
#[test]
fn the_page_json_has_the_declared_shapes() {
    use gazepick_core::matching::choice::EmbedderKind;
    use gazepick_web::demo::Demo;
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("www/gazepick.d.ts")).expect("d.ts");
    let decls = dts::parse(&text);
    for name in ["Summary", "GazeAnswer", "RecordingSummary", "Outcome"] {
        assert!(decls.contains_key(name), "gazepick.d.ts declares no {name}");
    }
    let shape = |v: &Value, ty: &str| dts::check(v, ty, &decls);
    let start = std::time::Instant::now();
    let model = gazepick_core::matching::onnx::OnnxEmbedder::open(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("models/siamese-mobilenetv2.onnx"),
    )
    .expect("committed model");
    let mut demo = Demo::new(Some(model), Box::new(move || start.elapsed().as_secs_f64() * 1e3));
    let bytes = std::fs::read(log(0)).expect("log");
    let summary = serde_json::to_value(demo.load(&bytes, "scene_0.mcap").expect("load")).expect("json");
    assert_eq!(shape(&summary, "Summary"), Vec::<String>::new(), "a log's summary");
    let truth = &summary["truth"];
    let (x, y) = (truth["pixel"][0].as_f64().expect("x"), truth["pixel"][1].as_f64().expect("y"));
    demo.show_frame(truth["frame"].as_u64().expect("frame") as usize).expect("frame");
    for kind in [EmbedderKind::Network, EmbedderKind::ColourTexture] {
        demo.set_embedder(kind).expect("embedder");
        let answer = serde_json::to_value(demo.gaze_at(x, y).expect("gaze")).expect("json");
        assert_eq!(answer["embedder"], kind.name());
        assert_eq!(shape(&answer, "GazeAnswer"), Vec::<String>::new(), "{kind}: an answer");
    }
    // A robot-only log: no truth, an empty replay.
    let dir = tempfile::tempdir().expect("tmp");
    let robot_only = dir.path().join("robot_only.mcap");
    rewrite(&log(0), &robot_only, |topic, d| (!topic.starts_with("/glasses")).then(|| d.to_vec()), None);
    let bytes = std::fs::read(&robot_only).expect("robot-only log");
    let robot = serde_json::to_value(demo.load(&bytes, "robot_only.mcap").expect("robot-only")).expect("json");
    assert_eq!(robot["truth"], Value::Null);
    assert_eq!(shape(&robot, "Summary"), Vec::<String>::new(), "a robot-only summary");
    // The real Neon recording in ../shared/data.
    let neon = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data/neon-demo");
    let owned: Vec<(String, Vec<u8>)> = std::fs::read_dir(&neon)
        .expect("neon-demo")
        .filter_map(Result::ok)
        .filter(|e| e.path().is_file())
        .map(|e| (e.file_name().to_string_lossy().into_owned(), std::fs::read(e.path()).expect("read")))
        .collect();
    let files = owned.iter().map(|(n, b)| (n.clone(), b.as_slice())).collect();
    let rec = gazepick_web::recording::recording_summary(&files, demo.dwell_options()).expect("recording");
    let rec = serde_json::to_value(rec).expect("json");
    assert_eq!(shape(&rec, "RecordingSummary"), Vec::<String>::new(), "the Neon recording");

    // The check can fail: a field gone, one added, one of the wrong type, a literal out of its set.
    let mut gone = summary.clone();
    gone["estimate"].as_object_mut().expect("object").remove("frame");
    assert!(shape(&gone, "Summary").iter().any(|e| e.contains(".estimate.frame") && e.contains("missing")));
    let mut extra = summary.clone();
    extra["objects"][0]["colour"] = Value::from("red");
    assert!(shape(&extra, "Summary").iter().any(|e| e.contains(".objects[0].colour") && e.contains("not declared")));
    let mut typed = summary.clone();
    typed["glasses_frames"] = Value::from("23");
    assert!(shape(&typed, "Summary").iter().any(|e| e.contains(".glasses_frames")));
    let mut input = summary;
    input["input"] = Value::from("video");
    assert!(!shape(&input, "Summary").is_empty());
}

/// A reader for the small TypeScript subset `www/gazepick.d.ts` keeps to, and a check of JSON
/// values against its types.
mod dts {
    use std::collections::BTreeMap;

    use serde_json::Value;

    /// A declaration: a type alias, or an interface's fields (`name`, optional, type) with the
    /// interfaces it extends.
    pub enum Decl {
        Alias(String),
        Interface { fields: Vec<(String, bool, String)>, extends: Vec<String> },
    }

    /// The text without `//` and `/* */` comments.
    fn strip_comments(text: &str) -> String {
        let mut out = String::new();
        let mut rest = text;
        while !rest.is_empty() {
            if let Some(r) = rest.strip_prefix("//") {
                rest = r.find('\n').map_or("", |k| &r[k..]);
            } else if let Some(r) = rest.strip_prefix("/*") {
                rest = r.find("*/").map_or("", |k| &r[k + 2..]);
            } else {
                let c = rest.chars().next().unwrap_or(' ');
                out.push(c);
                rest = &rest[c.len_utf8()..];
            }
        }
        out
    }

    /// Every `export type` and `export interface`, by name.
    pub fn parse(text: &str) -> BTreeMap<String, Decl> {
        let code = strip_comments(text);
        let mut out = BTreeMap::new();
        let mut rest = code.as_str();
        while let Some(k) = rest.find("export ") {
            rest = &rest[k + "export ".len()..];
            if let Some(r) = rest.strip_prefix("type ") {
                let (name, r) = r.split_once('=').expect("type NAME =");
                let (ty, r) = r.split_once(';').expect("type ends with ;");
                out.insert(name.trim().to_string(), Decl::Alias(ty.trim().to_string()));
                rest = r;
            } else if let Some(r) = rest.strip_prefix("interface ") {
                let (head, r) = r.split_once('{').expect("interface NAME {");
                let (body, r) = r.split_once('}').expect("interface ends with }");
                let mut head = head.split(" extends ");
                let name = head.next().unwrap_or_default().trim().to_string();
                let extends = head.next().map_or(Vec::new(), |e| e.split(',').map(|s| s.trim().to_string()).collect());
                let fields = (body.split(';').map(str::trim).filter(|f| !f.is_empty()))
                    .map(|f| {
                        let (n, ty) = f.split_once(':').expect("field NAME: TYPE");
                        let n = n.trim();
                        (n.trim_end_matches('?').to_string(), n.ends_with('?'), ty.trim().to_string())
                    })
                    .collect();
                out.insert(name, Decl::Interface { fields, extends });
                rest = r;
            }
        }
        out
    }

    /// `ty` split at `sep` outside brackets.
    fn split_top(ty: &str, sep: char) -> Vec<&str> {
        let (mut depth, mut start, mut parts) = (0i32, 0, Vec::new());
        for (i, c) in ty.char_indices() {
            match c {
                '[' | '(' | '<' => depth += 1,
                ']' | ')' | '>' => depth -= 1,
                c if c == sep && depth == 0 => {
                    parts.push(ty[start..i].trim());
                    start = i + 1;
                }
                _ => {}
            }
        }
        parts.push(ty[start..].trim());
        parts
    }

    /// How `v` departs from type `ty`: one line per problem, naming the JSON path.
    pub fn check(v: &Value, ty: &str, decls: &BTreeMap<String, Decl>) -> Vec<String> {
        let mut errors = Vec::new();
        at(v, ty, decls, "", &mut errors);
        errors
    }

    fn at(v: &Value, ty: &str, decls: &BTreeMap<String, Decl>, path: &str, errors: &mut Vec<String>) {
        let ty = ty.trim();
        let alts = split_top(ty, '|');
        if alts.len() > 1 {
            let fits = |alt: &str| {
                let mut e = Vec::new();
                at(v, alt, decls, path, &mut e);
                e
            };
            let tried: Vec<Vec<String>> = alts.iter().map(|a| fits(a)).collect();
            if !tried.iter().any(Vec::is_empty) {
                errors.push(format!("{path}: {v} is none of {ty} ({})", tried.concat().join("; ")));
            }
            return;
        }
        let bad = |errors: &mut Vec<String>, want: &str| errors.push(format!("{path}: {v} is not {want}"));
        match ty {
            "unknown" => {}
            "number" if !v.is_number() => bad(errors, ty),
            "string" if !v.is_string() => bad(errors, ty),
            "boolean" if !v.is_boolean() => bad(errors, ty),
            "null" if !v.is_null() => bad(errors, ty),
            "number" | "string" | "boolean" | "null" => {}
            lit if lit.starts_with('\'') => {
                if v.as_str() != Some(lit.trim_matches('\'')) {
                    bad(errors, lit);
                }
            }
            array if array.ends_with("[]") => match v.as_array() {
                Some(items) => {
                    for (i, item) in items.iter().enumerate() {
                        at(item, &array[..array.len() - 2], decls, &format!("{path}[{i}]"), errors);
                    }
                }
                None => bad(errors, array),
            },
            tuple if tuple.starts_with('[') => {
                let parts = split_top(&tuple[1..tuple.len() - 1], ',');
                match v.as_array() {
                    Some(items) if items.len() == parts.len() => {
                        for (i, (item, t)) in items.iter().zip(&parts).enumerate() {
                            at(item, t, decls, &format!("{path}[{i}]"), errors);
                        }
                    }
                    _ => bad(errors, tuple),
                }
            }
            name => match decls.get(name) {
                Some(Decl::Alias(t)) => at(v, t, decls, path, errors),
                Some(Decl::Interface { .. }) => object(v, name, decls, path, errors),
                None => errors.push(format!("{path}: type {name} is not declared")),
            },
        }
    }

    /// The fields of interface `name`, its bases' first.
    fn fields<'d>(name: &str, decls: &'d BTreeMap<String, Decl>) -> Vec<&'d (String, bool, String)> {
        match decls.get(name) {
            Some(Decl::Interface { fields: own, extends }) => {
                extends.iter().flat_map(|b| fields(b, decls)).chain(own.iter()).collect()
            }
            _ => Vec::new(),
        }
    }

    fn object(v: &Value, name: &str, decls: &BTreeMap<String, Decl>, path: &str, errors: &mut Vec<String>) {
        let Some(map) = v.as_object() else {
            errors.push(format!("{path}: {v} is not an object ({name})"));
            return;
        };
        let declared = fields(name, decls);
        for (field, optional, ty) in &declared {
            match map.get(field) {
                Some(value) => at(value, ty, decls, &format!("{path}.{field}"), errors),
                None if *optional => {}
                None => errors.push(format!("{path}.{field}: missing ({name})")),
            }
        }
        for key in map.keys().filter(|k| !declared.iter().any(|(f, _, _)| f == *k)) {
            errors.push(format!("{path}.{key}: not declared in {name}"));
        }
    }
}

/// Stacks in the page: a stacked.toml log loaded with splitting on gives what `gazepick run
/// --split-stacks` gives (as many objects, the same ones standing on others), and off what `run`
/// gives without it.
#[test]
fn the_browser_demo_splits_stacks_as_the_cli_does() {
    use gazepick_web::demo::Demo;
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("page_stacked");
    let _ = std::fs::remove_dir_all(&dir);
    let spec = Path::new(env!("CARGO_MANIFEST_DIR")).join("scenes/stacked.toml");
    let out = common::gazepick(&[
        "generate",
        "--spec",
        s(&spec),
        "--count",
        "1",
        "--seed",
        "4242",
        "--wearer",
        "--frame-step",
        "3",
        "--out",
        s(&dir),
    ]);
    assert!(out.status.success(), "generate failed: {}", String::from_utf8_lossy(&out.stderr));
    let path = dir.join("scene_00000.mcap");
    let bytes = std::fs::read(&path).expect("log");
    let mut demo = Demo::new(None, Box::new(|| 0.0));
    assert!(!demo.split_stacks(), "off by default, as in run");
    let stood = |objects: &[Value]| objects.iter().filter(|o| !o["supported_by"].is_null()).count();
    for (on, flag) in [(false, None), (true, Some("--split-stacks"))] {
        demo.set_split_stacks(on);
        let summary = serde_json::to_value(demo.load(&bytes, "stacked.mcap").expect("load")).expect("json");
        let args: Vec<&str> = [s(&path)].into_iter().chain(flag).collect();
        let cli = run_json(&args);
        let ours = summary["estimate"]["objects"].as_array().cloned().unwrap_or_default();
        let theirs = cli["estimates"][0]["objects"].as_array().cloned().unwrap_or_default();
        assert_eq!(ours.len(), theirs.len(), "split {on}: objects");
        assert_eq!(stood(&ours), stood(&theirs), "split {on}: objects standing on others");
        assert_eq!(stood(&ours) > 0, on, "split {on}: {} standing on others", stood(&ours));
    }
}

/// A scene generated the page's way (`gazepick_web::generated`: the spec panel's TOML, the async
/// generation the page awaits, the robot frame handed to the demo) is the scene `gazepick
/// generate` logs from the same text: the same poses and id image natively, the same objects
/// estimated from it as from the log, the wearer's trial the one `generate --wearer` plans (its
/// frame answered on a gaze at the target), the summaries in the declared shapes; a spec the
/// parser refuses gets its error naming the field.
#[test]
fn a_scene_generated_the_pages_way_is_the_one_gazepick_generate_logs() {
    use gazepick_web::{demo::Demo, generated};
    let text = generated::spec_text("default", &[("objects.count".into(), toml::Value::Integer(3))]).expect("spec");
    let spec = generated::page_spec(&text, "the panel").expect("parsed");
    assert_eq!(spec.objects.count, 3);
    let mut world = pollster::block_on(generated::world()).expect("renderer");
    let scene = pollster::block_on(generated::generate(&mut world, &spec, 4711, 0)).expect("scene");
    assert_eq!(scene.truth.objects.len(), 3);
    let dir = tempfile::tempdir().expect("tmp");
    let spec_file = dir.path().join("panel.toml");
    std::fs::write(&spec_file, &text).expect("spec file");
    let out = dir.path().join("native");
    let args = [
        &["generate", "--spec", s(&spec_file), "--seed", "4711", "--count", "1", "--clean-renders"][..],
        &["--wearer", "--frame-step", "1000", "--out", s(&out)],
    ]
    .concat();
    let run = common::gazepick(&args);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let index: Value = serde_json::from_slice(&std::fs::read(out.join("index.json")).expect("index")).expect("json");
    assert_eq!(index["scenes"][0]["pose_hash"], scene.truth.pose_hash.as_str());
    let ids: Vec<u32> = std::fs::read(out.join("scene_00000_ids.u32"))
        .expect("ids")
        .chunks_exact(4)
        .map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    assert_eq!(ids, scene.frame.ids, "the clean id image written is the one rendered");

    let start = std::time::Instant::now();
    let mut demo = Demo::new(None, Box::new(move || start.elapsed().as_secs_f64() * 1e3));
    let bytes = std::fs::read(out.join("scene_00000.mcap")).expect("log");
    let logged = demo.load(&bytes, "scene_00000.mcap").expect("log").clone();
    let frame = generated::robot_frame(&scene).expect("frame");
    let here = demo.load_generated(frame, None, "generated").expect("generated").clone();
    let centres = |s: &gazepick_web::page::Summary| s.objects.iter().map(|o| o.center_m).collect::<Vec<_>>();
    assert!(!here.objects.is_empty());
    assert_eq!(centres(&here), centres(&logged), "the page's frame and the log's give the same objects");

    // The wearer's view: the trial `generate --wearer` plans, its frame in the middle of the dwell;
    // with it the page's frame has a wearer, and a gaze on the target's pixels is answered.
    let ego = generated::egocam(&spec);
    let view = pollster::block_on(generated::wearer_view(&mut world, &ego, &scene, &spec, None, None)).expect("wearer");
    let trial = &index["scenes"][0]["trial"];
    assert_eq!(trial["seed"], view.trial.seed);
    assert_eq!(trial["target"], view.trial.target);
    assert_eq!(trial["dwell_ns"], serde_json::json!(view.trial.dwell_ns));
    assert!(view.stamp_ns >= view.trial.dwell_ns[0] - 40_000_000 && view.stamp_ns <= view.trial.dwell_ns[1]);
    // The same frame as `generate --clean-renders` writes (same renderer here: to the pixel).
    let written = |suffix: &str| std::fs::read(out.join(format!("scene_00000_{suffix}"))).expect(suffix);
    let ids: Vec<u8> = view.frame.ids.iter().flat_map(|v| v.to_le_bytes()).collect();
    assert!(ids == written("wearer_ids.u32"), "the wearer's ids, page's path vs generate");
    assert!(view.frame.rgb == written("wearer_rgb.u8"), "the wearer's RGB, page's path vs generate");
    let target_id = view.trial.target as u32 + 1;
    let (w, on) = (view.frame.width_px as usize, view.frame.ids.iter().position(|&id| id == target_id));
    let first_px = on.expect("the target is in the wearer's frame");
    let glasses = generated::glasses_log(&view);
    let frame = generated::robot_frame(&scene).expect("frame");
    let with_wearer = demo.load_generated(frame, Some(glasses), "generated").expect("with wearer").clone();
    assert_eq!(with_wearer.glasses_frames, 1);
    assert_eq!(centres(&with_wearer), centres(&here));
    demo.gaze_at((first_px % w) as f64, (first_px / w) as f64).expect("a gaze on the target is answered");

    let decls = dts::parse(
        &std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("www/gazepick.d.ts")).expect("d.ts"),
    );
    let summary = serde_json::to_value(&here).expect("json");
    assert_eq!(summary["input"], "generated");
    assert_eq!(dts::check(&summary, "Summary", &decls), Vec::<String>::new());
    let truth = serde_json::to_value(generated::summary(&scene, &world.renderer.adapter)).expect("json");
    assert_eq!(dts::check(&truth, "GeneratedSummary", &decls), Vec::<String>::new());

    let bad =
        generated::spec_text("default", &[("objects.min_occluded".into(), toml::Value::Integer(7))]).expect("text");
    let e = generated::page_spec(&bad, "the panel").expect_err("refused");
    assert!(e.to_string().contains("objects.min_occluded") && e.to_string().contains('7'), "{e}");
    assert!(generated::parse_seed("12x").is_err() && generated::parse_seed("18446744073709551615").is_ok());
}
