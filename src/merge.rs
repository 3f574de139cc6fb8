//! `gazepick merge DIR`: the shard indexes of `generate --shard i/N` (`index-I-of-N.json`) or of
//! `dataset --shard i/N` (`index-I-of-N.jsonl` + `dataset-I-of-N.json`) in one folder, checked
//! (one run, every shard once, each complete) and merged into the `index.json` or `index.jsonl` +
//! `dataset.json` one process writes on the same seeds. The scene files are the shards' own; the
//! shard indexes are kept (docs/FORMATS.md, "Shards and their merge").

use anyhow::{bail, Context, Result};
use gazepick_core::base::file::{read_text_capped, MAX_TEXT_BYTES};
use serde_json::Value;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Largest dataset shard index read (a crop line is ~500 bytes; 1 GiB is two million crops).
const MAX_JSONL_BYTES: u64 = 1 << 30;

#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// Folder holding the shards of one `generate` or `dataset` run.
    pub dir: PathBuf,
    /// Replace an `index.json` / `index.jsonl` / `dataset.json` already there.
    #[arg(long)]
    pub overwrite: bool,
}

/// The shard files named `{stem}-I-of-N.{ext}` in `dir`: (i, n, path), sorted by i.
fn shard_files(dir: &Path, stem: &str, ext: &str) -> Result<Vec<(usize, usize, PathBuf)>> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))? {
        let e = e?;
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(mid) = name.strip_prefix(&format!("{stem}-")).and_then(|r| r.strip_suffix(&format!(".{ext}"))) else {
            continue;
        };
        let Some((i, n)) = mid.split_once("-of-") else { continue };
        if let (Ok(i), Ok(n)) = (i.parse::<usize>(), n.parse::<usize>()) {
            out.push((i, n, e.path()));
        }
    }
    out.sort();
    Ok(out)
}

/// Check that `files` are shards 0..N of one N, each once.
fn check_complete_set(dir: &Path, what: &str, files: &[(usize, usize, PathBuf)]) -> Result<usize> {
    let n = files[0].1;
    if let Some((_, m, p)) = files.iter().find(|f| f.1 != n) {
        bail!(
            "{}: a shard of {m}, but {} is of {n}: two runs' shards in one folder",
            p.display(),
            files[0].2.display()
        );
    }
    for i in 0..n {
        if !files.iter().any(|f| f.0 == i) {
            bail!("{}: {what} of shard {i}/{n} is missing ({} of {n} there)", dir.display(), files.len());
        }
    }
    Ok(n)
}

fn read_json(path: &Path) -> Result<Value> {
    let text = read_text_capped(path, MAX_TEXT_BYTES, "a shard index")?;
    serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))
}

/// Check `v`'s `shard` is `[i, n]`, `complete` is true and `fields` equal `first`'s.
fn check_shard(v: &Value, path: &Path, i: usize, n: usize, first: &(Value, PathBuf), fields: &[&str]) -> Result<()> {
    if v["shard"] != serde_json::json!([i, n]) {
        bail!("{}: field shard: {}, expected [{i}, {n}] (from its name)", path.display(), v["shard"]);
    }
    if v["complete"] != Value::Bool(true) {
        bail!(
            "{}: field complete: {} (the shard stopped early; run it again with --overwrite)",
            path.display(),
            v["complete"]
        );
    }
    for f in fields {
        if v[*f] != first.0[*f] {
            bail!(
                "{}: field {f}: {}, but {} has {}: another run's shard",
                path.display(),
                v[*f],
                first.1.display(),
                first.0[*f]
            );
        }
    }
    Ok(())
}

/// Write `text` to `path` (through a temporary file), refusing an existing file unless `overwrite`.
fn write_output(path: &Path, text: &str, overwrite: bool) -> Result<()> {
    if path.exists() && !overwrite {
        bail!("{} exists: not overwritten (pass --overwrite to replace it)", path.display());
    }
    crate::output::write_atomic(path, |f| Ok(f.write_all(text.as_bytes())?))
}

pub fn merge(args: &MergeArgs) -> Result<()> {
    let dir = args.dir.as_path();
    let generate = shard_files(dir, "index", "json")?;
    let dataset = shard_files(dir, "dataset", "json")?;
    match (generate.is_empty(), dataset.is_empty()) {
        (false, true) => merge_generate(dir, &generate, args.overwrite),
        (true, false) => merge_dataset(dir, &dataset, args.overwrite),
        (true, true) => bail!("{}: no shard index (index-I-of-N.json or dataset-I-of-N.json) in it", dir.display()),
        (false, false) => bail!("{}: holds shards of both generate and dataset", dir.display()),
    }
}

/// The generate shards' indexes into `index.json`.
fn merge_generate(dir: &Path, files: &[(usize, usize, PathBuf)], overwrite: bool) -> Result<()> {
    let n = check_complete_set(dir, "index", files)?;
    let first = (read_json(&files[0].2)?, files[0].2.clone());
    let (mut scenes, mut seconds) = (Vec::new(), 0.0);
    for (i, _, path) in files {
        let v = read_json(path)?;
        check_shard(&v, path, *i, n, &first, &["spec", "spec_file", "seed", "count", "adapter"])?;
        let Some(s) = v["scenes"].as_array() else { bail!("{}: field scenes: not an array", path.display()) };
        scenes.extend(s.iter().cloned().map(|s| (*i, path.clone(), s)));
        seconds += v["seconds"].as_f64().unwrap_or(0.0);
    }
    let count = first.0["count"].as_u64().with_context(|| format!("{}: field count", first.1.display()))? as usize;
    let mut indices = Vec::with_capacity(scenes.len());
    for (i, path, s) in &scenes {
        match s["index"].as_u64() {
            Some(k) if (k as usize) < count && k as usize % n == *i => indices.push(k as usize),
            _ => bail!(
                "{}: field scenes[].index: {} is not one of this shard's scenes of {count}",
                path.display(),
                s["index"]
            ),
        }
    }
    let mut order: Vec<usize> = (0..scenes.len()).collect();
    order.sort_by_key(|&k| indices[k]);
    if order.iter().enumerate().any(|(k, &o)| indices[o] != k) || scenes.len() != count {
        bail!("{}: the shards list {} scenes, the run has {count}", dir.display(), scenes.len());
    }
    let f = &first.0;
    let index = serde_json::json!({
        "spec": f["spec"], "spec_file": f["spec_file"], "seed": f["seed"], "count": f["count"],
        "shard": [0, 1], "adapter": f["adapter"], "seconds": seconds,
        "scenes": order.iter().map(|&k| scenes[k].2.clone()).collect::<Vec<_>>(),
        "complete": true,
    });
    let out = dir.join("index.json");
    write_output(&out, &serde_json::to_string_pretty(&index)?, overwrite)?;
    eprintln!("merged {n} shards ({count} scenes) into {}", out.display());
    Ok(())
}

/// The dataset shards' `index-I-of-N.jsonl` into `index.jsonl` (every line as written, in scene
/// order) and their `dataset-I-of-N.json` into `dataset.json` (crops and trials summed).
fn merge_dataset(dir: &Path, files: &[(usize, usize, PathBuf)], overwrite: bool) -> Result<()> {
    let n = check_complete_set(dir, "dataset summary", files)?;
    let first = (read_json(&files[0].2)?, files[0].2.clone());
    let mut crops = std::collections::BTreeMap::<String, u64>::new();
    let mut trials = std::collections::BTreeMap::<String, u64>::new();
    let (mut seconds, mut lines) = (0.0, Vec::<(usize, String)>::new());
    for (i, _, path) in files {
        let v = read_json(path)?;
        check_shard(&v, path, *i, n, &first, &["spec", "spec_file", "seed", "count", "held_out", "splits", "adapter"])?;
        for (key, into) in [("crops", &mut crops), ("trials", &mut trials)] {
            let Some(m) = v[key].as_object() else { bail!("{}: field {key}: not an object", path.display()) };
            for (k, c) in m {
                let c =
                    c.as_u64().with_context(|| format!("{}: field {key}.{k}: {c} is not a count", path.display()))?;
                *into.entry(k.clone()).or_default() += c;
            }
        }
        seconds += v["seconds"].as_f64().unwrap_or(0.0);
        let jsonl = dir.join(format!("index-{i}-of-{n}.jsonl"));
        let text = read_text_capped(&jsonl, MAX_JSONL_BYTES, "a dataset shard index")?;
        for (k, line) in text.lines().enumerate() {
            let rec: Value =
                serde_json::from_str(line).with_context(|| format!("{}: line {}: not JSON", jsonl.display(), k + 1))?;
            match rec["scene_index"].as_u64() {
                Some(s) if s as usize % n == *i => lines.push((s as usize, line.to_string())),
                _ => bail!(
                    "{}: line {}: field scene_index: {} is not shard {i}/{n}'s",
                    jsonl.display(),
                    k + 1,
                    rec["scene_index"]
                ),
            }
        }
    }
    // Stable: a scene's crops keep their order; scenes come in the run's order.
    lines.sort_by_key(|l| l.0);
    let index: String = lines.iter().flat_map(|l| [l.1.as_str(), "\n"]).collect();
    let f = &first.0;
    let summary = serde_json::json!({
        "spec": f["spec"], "spec_file": f["spec_file"], "seed": f["seed"], "count": f["count"],
        "shard": [0, 1], "held_out": f["held_out"], "splits": f["splits"], "crops": crops, "trials": trials,
        "adapter": f["adapter"], "seconds": seconds, "complete": true,
    });
    let (index_path, summary_path) = (dir.join("index.jsonl"), dir.join("dataset.json"));
    for p in [&index_path, &summary_path] {
        if p.exists() && !overwrite {
            bail!("{} exists: not overwritten (pass --overwrite to replace it)", p.display());
        }
    }
    write_output(&index_path, &index, overwrite)?;
    write_output(&summary_path, &serde_json::to_string_pretty(&summary)?, overwrite)?;
    eprintln!("merged {n} shards ({} crops) into {} and {}", lines.len(), index_path.display(), summary_path.display());
    Ok(())
}
