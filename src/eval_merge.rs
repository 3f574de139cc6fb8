//! `gazepick eval merge`: the shards of one `eval identify` or `eval shape` run (`--shard i/N
//! --shard-out FILE`, each a scene range of the spec) pooled into the report one process gives on
//! the same scenes: the trials, pairs and per-object scores of all shards in the run's order,
//! every figure computed once on the pool (never an average of averages). Only the timings differ
//! (docs/FORMATS.md, "Evaluation shards").

use anyhow::{bail, Context, Result};
use gazepick_core::base::file::read_text_capped;
use gazepick_eval::identify::IdentifyReport;
use serde::{de::DeserializeOwned, Deserialize, Serialize};
use std::path::{Path, PathBuf};

use crate::eval_shard::{write_shard, IdentifyShard, ReportPart, SHARD_FORMAT};

/// Largest shard file read (an 800-trial shard with its pairs is a few MB).
const MAX_SHARD_BYTES: u64 = 1 << 30;

/// `gazepick eval merge`.
#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// The shard files of one run (`eval identify` or `eval shape` with `--shard i/N --shard-out
    /// FILE`), all N of them.
    #[arg(required = true)]
    pub shards: Vec<PathBuf>,
    /// Print JSON (the report `eval identify --json` prints).
    #[arg(long)]
    pub json: bool,
}

/// One run of `eval shape`: the same for all its shards.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShapeRun {
    pub spec: String,
    pub spec_file: String,
    pub seed: u64,
    pub count: usize,
    /// The paper's pipeline (`--paper`).
    pub paper: bool,
    /// Every other option, as the pipeline holds them.
    pub options: String,
}

/// One shard of `eval shape` (the file its `--shard-out` writes).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ShapeShard {
    /// [`SHARD_FORMAT`].
    pub format: String,
    /// `shape`.
    pub kind: String,
    pub shard: [usize; 2],
    pub run: ShapeRun,
    pub adapter: String,
    pub tally: gazepick_eval::shape::Tally,
}

/// Write an `eval shape` shard.
pub fn write_shape_shard(
    path: &Path,
    shard: (usize, usize),
    run: ShapeRun,
    adapter: String,
    tally: &gazepick_eval::shape::Tally,
) -> Result<()> {
    let s = ShapeShard {
        format: SHARD_FORMAT.into(),
        kind: "shape".into(),
        shard: [shard.0, shard.1],
        run,
        adapter,
        tally: tally.clone(),
    };
    write_shard(path, &s)?;
    eprintln!("wrote shard {}/{} ({} scenes) to {}", shard.0, shard.1, tally.scores.len(), path.display());
    Ok(())
}

/// What every shard file has, whatever its kind.
#[derive(Deserialize)]
struct Common {
    kind: String,
    shard: [usize; 2],
    run: serde_json::Value,
    adapter: String,
}

pub fn eval_merge(args: &MergeArgs) -> Result<()> {
    let files = args.shards.iter().map(|p| read_shard(p).map(|v| (p.as_path(), v))).collect::<Result<Vec<_>>>()?;
    let common: Vec<Common> = typed(&files)?;
    check_one_run(&files.iter().map(|f| f.0).collect::<Vec<_>>(), &common)?;
    let (n, adapter) = (common[0].shard[1], &common[0].adapter);
    if common[0].kind == "identify" {
        merge_identify(&typed::<IdentifyShard>(&files)?, args.json, adapter)
    } else {
        let shards: Vec<ShapeShard> = typed(&files)?;
        let run = &shards[0].run;
        let report = gazepick_eval::shape::Tally::pool(shards.iter().map(|s| s.tally.clone())).report();
        print_shape(&report, args.json, &run.spec, &run.spec_file, run.seed, run.paper, adapter)?;
        eprintln!("merged {n} shards: {} scenes", report.scenes);
        Ok(())
    }
}

/// The shards' contents as `T`.
fn typed<T: DeserializeOwned>(files: &[(&Path, serde_json::Value)]) -> Result<Vec<T>> {
    files
        .iter()
        .map(|(p, v)| {
            serde_json::from_value(v.clone()).with_context(|| format!("{}: not a well-formed shard", p.display()))
        })
        .collect()
}

/// Check that the shards are those of one run: one kind, one N, every index once, the same run
/// header (the first field that differs is named).
fn check_one_run(paths: &[&Path], common: &[Common]) -> Result<()> {
    let (first_path, first) = (paths[0], &common[0]);
    let n = first.shard[1];
    let mut seen = vec![None::<&Path>; n];
    for (path, s) in paths.iter().zip(common) {
        if s.kind != first.kind {
            bail!("{}: field kind: {:?}, but {} is {:?}", path.display(), s.kind, first_path.display(), first.kind);
        }
        if s.shard[1] != n {
            bail!(
                "{}: field shard: [{}, {}], but {} is of {n} shards",
                path.display(),
                s.shard[0],
                s.shard[1],
                first_path.display()
            );
        }
        let Some(slot) = seen.get_mut(s.shard[0]) else {
            bail!("{}: field shard: [{}, {n}]: index out of range", path.display(), s.shard[0]);
        };
        if let Some(other) = slot.replace(path) {
            bail!("{} and {}: both are shard {}/{n}", other.display(), path.display(), s.shard[0]);
        }
        if let Some(field) = first_difference(&first.run, &s.run)? {
            bail!("{}: field run.{field} differs from {}'s: another run's shard", path.display(), first_path.display());
        }
        if s.adapter != first.adapter {
            eprintln!(
                "warning: {} rendered on {:?}, {} on {:?}",
                path.display(),
                s.adapter,
                first_path.display(),
                first.adapter
            );
        }
    }
    if let Some(missing) = seen.iter().position(Option::is_none) {
        bail!("shard {missing}/{n} is missing ({} files given)", paths.len());
    }
    Ok(())
}

/// The identify shards pooled, printed as `eval identify` prints.
fn merge_identify(shards: &[IdentifyShard], json: bool, adapter: &str) -> Result<()> {
    let first = &shards[0];
    if shards.iter().any(|s| s.unseen.as_ref().map(|u| &u.header) != first.unseen.as_ref().map(|u| &u.header)) {
        bail!("the shards' unseen runs differ (field unseen.header)");
    }
    let r = pool(shards.iter().map(|s| s.part.clone()));
    let unseen = first.unseen.as_ref().map(|u| {
        let ru = pool(shards.iter().filter_map(|s| s.unseen.as_ref().map(|u| u.part.clone())));
        crate::eval_identify::unseen_json(&u.header, &ru)
    });
    let latency = gazepick_eval::identify::median(shards.iter().filter_map(|s| s.trigger_latency_ms).collect());
    let v = crate::eval_identify::identify_json(&r, &first.run, unseen, latency);
    if json {
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        crate::eval_identify::print_identify(&v, &first.run.spec_file, adapter);
    }
    eprintln!("merged {} shards: {} scenes, {} trials", shards.len(), r.scenes, r.trials());
    Ok(())
}

/// Read one shard file and check its format and kind.
fn read_shard(path: &Path) -> Result<serde_json::Value> {
    let text = read_text_capped(path, MAX_SHARD_BYTES, "an evaluation shard")?;
    let v: serde_json::Value = serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))?;
    match v.get("format").and_then(|f| f.as_str()) {
        Some(SHARD_FORMAT) => {}
        other => bail!("{}: field format: {}, expected {SHARD_FORMAT:?}", path.display(), shown(other)),
    }
    match v.get("kind").and_then(|f| f.as_str()) {
        Some("identify" | "shape") => {}
        other => bail!("{}: field kind: {}, expected \"identify\" or \"shape\"", path.display(), shown(other)),
    }
    Ok(v)
}

/// A string field's value as an error shows it (`missing` when absent or not a string).
fn shown(v: Option<&str>) -> String {
    v.map_or("missing".into(), |s| format!("{s:?}"))
}

/// The first field of `a` and `b` (as JSON objects) whose values differ.
fn first_difference<T: Serialize>(a: &T, b: &T) -> Result<Option<String>> {
    let (a, b) = (serde_json::to_value(a)?, serde_json::to_value(b)?);
    let (Some(a), Some(b)) = (a.as_object(), b.as_object()) else { return Ok((a != b).then(String::new)) };
    Ok(a.iter().find(|(k, v)| b.get(*k) != Some(v)).map(|(k, _)| k.clone()))
}

/// The shards' reports as one: counts summed, trials and pairs in the run's scene order (each
/// scene lives in one shard, its trials in their order), seconds summed.
pub fn pool(parts: impl Iterator<Item = ReportPart>) -> IdentifyReport {
    let mut r = IdentifyReport::default();
    for p in parts {
        let s = p.into_report();
        r.scenes += s.scenes;
        r.planned += s.planned;
        r.not_visible += s.not_visible;
        r.no_trigger += s.no_trigger;
        r.no_crop += s.no_crop;
        r.off_target_triggers += s.off_target_triggers;
        r.outcomes.extend(s.outcomes);
        r.pairs.extend(s.pairs);
        for k in 0..3 {
            r.seconds[k] += s.seconds[k];
        }
    }
    r.outcomes.sort_by_key(|o| o.scene_index);
    r.pairs.sort_by_key(|p| p.scene_index);
    r
}

/// The report of `eval shape`: JSON, or the table (`spec` from `spec_file`, rendered on `adapter`).
pub fn print_shape(
    report: &gazepick_eval::shape::ShapeReport,
    json: bool,
    spec: &str,
    spec_file: &str,
    seed: u64,
    paper: bool,
    adapter: &str,
) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(report)?);
    } else {
        println!("spec {spec} ({spec_file}), seed {seed}, {} pipeline", if paper { "paper" } else { "our" });
        print!("{}", report.table());
        println!("time: {:.1} s generating, {:.1} s estimating ({adapter})", report.seconds[0], report.seconds[1]);
    }
    Ok(())
}
