//! What a shard of `eval identify` holds (`--shard i/N --shard-out FILE`) and how it is written:
//! its run's header, its report with the pairs, its unseen part (docs/FORMATS.md, "Evaluation
//! shards"). `eval_merge` reads them back.

use anyhow::{bail, Context, Result};
use gazepick_eval::identify::IdentifyReport;
use serde::{de::DeserializeOwned, Deserialize, Serialize};
use std::path::Path;

/// The `format` of a shard file.
pub const SHARD_FORMAT: &str = "gazepick-eval-shard/1";

/// What a run of `eval identify` was: the same for all its shards (the merge checks).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunHeader {
    /// The spec's name and file.
    pub spec: String,
    pub spec_file: String,
    /// First seed and scenes of the run (all shards together).
    pub seed: u64,
    pub count: usize,
    /// Scenes of scenes/unseen.toml.
    pub unseen_count: usize,
    /// The embedder's name (its model card's) and the masks' mode.
    pub embedder: String,
    pub masks: serde_json::Value,
    pub session: bool,
    pub trials_per_object: u32,
    /// Every other option, as the pipeline holds them (a shard run with other options is refused
    /// by the merge).
    pub options: String,
}

/// The unseen objects' run: what its JSON says besides the report.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct UnseenHeader {
    pub spec: String,
    pub seed: u64,
    pub scenes: usize,
    pub held_out: Vec<String>,
}

/// The unseen objects' report with its header.
pub struct UnseenRun {
    pub header: UnseenHeader,
    pub report: IdentifyReport,
}

/// The unseen objects' part of a shard.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct UnseenPart {
    pub header: UnseenHeader,
    pub part: ReportPart,
}

/// A report with its pairs (which the report's own JSON leaves out): what a shard holds.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct ReportPart {
    pub report: IdentifyReport,
    pub pairs: Vec<gazepick_eval::identify::Pair>,
}

impl ReportPart {
    /// `r` without its crops (images stay with `--crops-out`).
    pub fn of(r: &IdentifyReport) -> Self {
        Self { report: IdentifyReport { crops: Vec::new(), pairs: Vec::new(), ..r.clone() }, pairs: r.pairs.clone() }
    }
    /// The report with its pairs back in place.
    pub fn into_report(self) -> IdentifyReport {
        IdentifyReport { pairs: self.pairs, ..self.report }
    }
}

/// One shard of `eval identify` (the file `--shard-out` writes).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct IdentifyShard {
    /// [`SHARD_FORMAT`].
    pub format: String,
    /// `identify`.
    pub kind: String,
    /// `[i, N]`: this shard ran the scenes whose index is `i` modulo `N`.
    pub shard: [usize; 2],
    pub run: RunHeader,
    /// The renderer's adapter (shards rendered on other adapters may differ in the last pixels).
    pub adapter: String,
    pub part: ReportPart,
    pub unseen: Option<UnseenPart>,
    /// This shard's trigger-to-answer latency, ms (a timing: the merge reports the shards' median).
    pub trigger_latency_ms: Option<f64>,
}

/// Write `shard` to the new file `path` as JSON, after checking that it reads back to the same
/// JSON (so that a merge pools exactly what this process computed).
pub fn write_shard<T: Serialize + DeserializeOwned>(path: &Path, shard: &T) -> Result<()> {
    let text = serde_json::to_string(shard)?;
    let back: T = serde_json::from_str(&text).context("reading the shard back")?;
    if serde_json::to_string(&back)? != text {
        bail!("{}: the shard does not read back to the same JSON (not written)", path.display());
    }
    crate::output::write_new_file(path, &text)
}
