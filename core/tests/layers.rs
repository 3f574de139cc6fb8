//! The crate's layering (lib.rs, docs/ARCHITECTURE.md) as a test: every `crate::<layer>` path in
//! the code of a module of one layer names a layer it may import, and no two files import each
//! other, directly or round a longer loop.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The layers and what each may import (besides itself and the crate's `Error` / `Result`).
const LAYERS: &[(&str, &[&str])] = &[
    ("base", &[]),
    ("io", &["base"]),
    ("robot", &["base"]),
    ("matching", &["base"]),
    ("glasses", &["base", "io", "robot", "matching"]),
    ("session", &["base", "io", "robot", "matching", "glasses"]),
    ("pipeline", &["base", "io", "robot", "matching", "glasses", "session"]),
];

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).expect("read src") {
        let path = entry.expect("entry").path();
        if path.is_dir() {
            rust_files(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

/// The code of a file without comments (line comments, doc comments, block comments) and
/// string literals, so a path named in prose or a message does not count.
fn code_of(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let b = text.as_bytes();
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'/' && b.get(i + 1) == Some(&b'/') {
            while i < b.len() && b[i] != b'\n' {
                i += 1;
            }
        } else if b[i] == b'/' && b.get(i + 1) == Some(&b'*') {
            while i + 1 < b.len() && !(b[i] == b'*' && b[i + 1] == b'/') {
                i += 1;
            }
            i += 2;
        } else if b[i] == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' {
                i += if b[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
        } else {
            out.push(b[i] as char);
            i += 1;
        }
    }
    out
}

/// `(layer, module)` of a file under `src/` (`lib.rs`, `error.rs`: the crate root, `None`).
fn place(src: &Path, file: &Path) -> Option<(String, String)> {
    let rel = file.strip_prefix(src).ok()?;
    let parts: Vec<String> = rel.iter().map(|p| p.to_string_lossy().trim_end_matches(".rs").to_string()).collect();
    match parts.as_slice() {
        [one] if one == "lib" || one == "error" => None,
        [one] => Some((one.clone(), one.clone())),
        // `layer/module.rs`, or a module in a folder of its own (`layer/module/part.rs`).
        [layer, module, ..] => Some((layer.clone(), module.clone())),
        _ => None,
    }
}

/// Every `crate::a::b` path in `code`: `(a, b)` (`b` empty for `crate::a` alone).
fn crate_paths(code: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut rest = code;
    while let Some(k) = rest.find("crate::") {
        let before = rest[..k].chars().last();
        rest = &rest[k + "crate::".len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue;
        }
        let ident = |s: &str| s.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect::<String>();
        if let Some(list) = rest.strip_prefix('{') {
            // `crate::{a::b, c}`: each name of the list.
            let end = list.find('}').unwrap_or(list.len());
            for name in list[..end].split(',') {
                let name = name.trim();
                let a = ident(name);
                let b = name[a.len()..].strip_prefix("::").map(ident).unwrap_or_default();
                out.push((a, b));
            }
            continue;
        }
        let a = ident(rest);
        let after = &rest[a.len()..];
        let b = after.strip_prefix("::").map(ident).unwrap_or_default();
        out.push((a, b));
    }
    out
}

/// Depth-first search for a back edge: the loop of files, if any.
fn visit(
    n: &str,
    graph: &BTreeMap<String, BTreeSet<String>>,
    state: &mut BTreeMap<String, u8>,
    stack: &mut Vec<String>,
) -> Option<Vec<String>> {
    state.insert(n.to_string(), 1);
    stack.push(n.to_string());
    for m in graph.get(n).into_iter().flatten() {
        match state.get(m.as_str()).copied().unwrap_or(0) {
            1 => {
                let from = stack.iter().position(|s| s == m).unwrap_or(0);
                let mut cycle = stack[from..].to_vec();
                cycle.push(m.clone());
                return Some(cycle);
            }
            0 => {
                if let Some(c) = visit(m, graph, state, stack) {
                    return Some(c);
                }
            }
            _ => {}
        }
    }
    stack.pop();
    state.insert(n.to_string(), 2);
    None
}

fn assert_no_cycle(graph: &BTreeMap<String, BTreeSet<String>>) {
    let mut state = BTreeMap::new();
    for n in graph.keys() {
        if state.get(n.as_str()).copied().unwrap_or(0) == 0 {
            let cycle = visit(n, graph, &mut state, &mut Vec::new());
            assert!(cycle.is_none(), "files import each other: {}", cycle.unwrap_or_default().join(" -> "));
        }
    }
}

#[test]
fn imports_point_one_way_and_no_files_import_each_other() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let allowed: BTreeMap<&str, &[&str]> = LAYERS.iter().copied().collect();
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    files.sort();
    let mut wrong = Vec::new();
    let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for file in &files {
        let Some((layer, module)) = place(&src, file) else { continue };
        let may =
            allowed.get(layer.as_str()).unwrap_or_else(|| panic!("{}: layer {layer} not in the table", file.display()));
        let text = std::fs::read_to_string(file).expect("read");
        let me = format!("{layer}::{module}");
        for (a, b) in crate_paths(&code_of(&text)) {
            if matches!(a.as_str(), "Error" | "Result" | "VERSION" | "error") {
                continue;
            }
            if a != layer && !may.contains(&a.as_str()) {
                wrong.push(format!("{}: crate::{a}::{b} ({layer} may import {may:?})", file.display()));
            }
            let target = match a.as_str() {
                "session" | "pipeline" => format!("{a}::{a}"),
                _ if b.is_empty() => continue,
                _ => format!("{a}::{b}"),
            };
            if target != me {
                graph.entry(me.clone()).or_default().insert(target);
            }
        }
    }
    assert!(wrong.is_empty(), "imports against the layer table:\n{}", wrong.join("\n"));
    // No cycles between files.
    assert_no_cycle(&graph);
    assert!(graph.len() >= 25, "only {} modules import anything: is the scan reading the code?", graph.len());
}

#[test]
fn the_scan_sees_paths_in_code_and_not_in_prose() {
    let code = code_of(
        "use crate::robot::plane; // crate::io::log\nlet s = \"crate::session\"; crate::base::rng::X;\nuse crate::{Error, io::pcd};",
    );
    let pair = |a: &str, b: &str| (a.to_string(), b.to_string());
    assert_eq!(
        crate_paths(&code),
        vec![pair("robot", "plane"), pair("base", "rng"), pair("Error", ""), pair("io", "pcd")]
    );
}

/// The simulation is the world only: it may use core's base, io and robot types for its truth and
/// logs, never the matching, the glasses side, the session or the pipeline (the evaluation crate
/// runs those on its scenes).
#[test]
fn the_simulation_uses_no_part_of_the_pipeline() {
    let sim = Path::new(env!("CARGO_MANIFEST_DIR")).join("../sim/src");
    let mut files = Vec::new();
    rust_files(&sim, &mut files);
    assert!(files.len() >= 10, "{} files under {}", files.len(), sim.display());
    let mut wrong = Vec::new();
    for file in &files {
        let code = code_of(&std::fs::read_to_string(file).expect("read"));
        for layer in ["matching", "glasses", "session", "pipeline"] {
            if code.contains(&format!("gazepick_core::{layer}")) {
                wrong.push(format!("{}: gazepick_core::{layer}", file.display()));
            }
        }
    }
    assert!(wrong.is_empty(), "sim uses the pipeline:\n{}", wrong.join("\n"));
}

/// The simulation's and the CLI's files (flat crates) import no file that imports them back.
#[test]
fn no_files_of_sim_or_the_cli_import_each_other() {
    // The least number of files that import another, so a scan that reads nothing fails.
    for (dir, least) in [("../sim/src", 10), ("../src", 3)] {
        let src = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
        let mut files = Vec::new();
        rust_files(&src, &mut files);
        // A file's module path: `spec`, `sensor` (sensor/mod.rs), `sensor::spec`.
        let module = |f: &Path| -> String {
            let rel = f.strip_prefix(&src).unwrap_or(f).with_extension("");
            let parts: Vec<String> = rel.components().map(|c| c.as_os_str().to_string_lossy().to_string()).collect();
            parts.iter().filter(|p| p.as_str() != "mod").cloned().collect::<Vec<_>>().join("::")
        };
        let modules: BTreeSet<String> = files.iter().map(|f| module(f)).collect();
        let mut graph: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
        for file in &files {
            let me = module(file);
            for (a, b) in crate_paths(&code_of(&std::fs::read_to_string(file).expect("read"))) {
                let nested = format!("{a}::{b}");
                let target = if modules.contains(&nested) { nested } else { a };
                if target != me && modules.contains(&target) {
                    graph.entry(me.clone()).or_default().insert(target);
                }
            }
        }
        assert!(graph.len() >= least, "{dir}: only {} files import another", graph.len());
        assert_no_cycle(&graph);
    }
}
