//! `gazepick estimate LOG --views all|N`: the robot frames of a log fused into one estimate
//! ([`gazepick_core::robot::fusion::Fusion`]), each frame's cloud put in the base frame through
//! its own TF (interpolated at its stamp). A frame without TF to the base frame is skipped with a
//! warning naming it, never fused with a wrong pose.

use std::path::Path;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use gazepick_core::base::cloud::cloud_from_depth;
use gazepick_core::io::log::{stream_robot_frames, LogOptions, RobotFrame};
use gazepick_core::io::mcapread::Flow;
use gazepick_core::robot::estimate::{EstimateOptions, SceneEstimate, Timing};
use gazepick_core::robot::fusion::{Fusion, FusionOptions};

use crate::inputs::LogSelect;

/// How many views `--views` asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ViewCount {
    /// Every frame of the log (the newest [`FusionOptions::max_views`] held).
    All,
    /// The first `n` frames with TF.
    First(usize),
}

impl std::str::FromStr for ViewCount {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "all" => Ok(Self::All),
            n => match n.parse::<usize>() {
                Ok(k) if (1..=64).contains(&k) => Ok(Self::First(k)),
                _ => Err(format!("{s:?}: expected `all` or a number of views 1-64")),
            },
        }
    }
}

/// The fused estimate of a log, the frame it is in, and what was used and skipped.
pub struct Fused {
    /// In the newest fused view's numbering (its points' indices).
    pub estimate: SceneEstimate,
    /// The base frame.
    pub frame: String,
    /// Stamps of the views fused, ns.
    pub used_ns: Vec<i64>,
    /// Frames skipped (no TF), with the warning printed.
    pub skipped: Vec<String>,
    /// Per object, how many views saw it.
    pub views_per_object: Vec<usize>,
    /// Time to fold each view after the first in (segment + fold), ms.
    pub fold_ms: Vec<f64>,
}

/// Fuse the robot frames of the log at `input` (see the module documentation).
pub fn fuse_log(input: &Path, sel: &LogSelect, count: ViewCount, opts: &EstimateOptions) -> Result<Fused> {
    let name = input.display().to_string();
    let max_views = match count {
        ViewCount::All => FusionOptions::default().max_views,
        ViewCount::First(n) => n,
    };
    let mut fusion = Fusion::new(FusionOptions { estimate: opts.clone(), max_views, ..FusionOptions::default() })?;
    let log =
        LogOptions { depth_topic: sel.depth_topic.clone(), base_frame: sel.base_frame.clone(), ..Default::default() };
    let (mut used_ns, mut skipped, mut fold_ms) = (Vec::new(), Vec::new(), Vec::new());
    // Every view's segmenting (the first's plane search too) and folding, ms.
    let (mut segment_total_ms, mut fold_total_ms) = (0.0, 0.0);
    let start = Instant::now();
    let now_ms = || start.elapsed().as_secs_f64() * 1e3;
    let mut take = |f: RobotFrame| -> gazepick_core::Result<Flow> {
        let Some(base_from_camera) = f.base_from_camera else {
            let w = format!(
                "{name}: the depth frame at {} ns on {} has no TF from {:?} to {:?}: skipped, not fused",
                f.stamp_ns, f.topic, f.frame_id, sel.base_frame
            );
            eprintln!("warning: {w}");
            skipped.push(w);
            return Ok(Flow::Go);
        };
        let cloud = cloud_from_depth(&f.depth, &f.camera, &base_from_camera)?;
        let folded = fusion.add_view(f.stamp_ns, cloud, &now_ms)?;
        segment_total_ms += folded.segment_ms;
        fold_total_ms += folded.fold_ms;
        if !used_ns.is_empty() {
            fold_ms.push(folded.segment_ms + folded.fold_ms);
        }
        used_ns.push(f.stamp_ns);
        Ok(match count {
            ViewCount::First(n) if used_ns.len() >= n => Flow::Stop,
            _ => Flow::Go,
        })
    };
    let source = gazepick_core::io::messages::open_log(input)?;
    let stream =
        stream_robot_frames(source, &log, &mut |_, _| true, &mut take).with_context(|| format!("reading {name}"))?;
    for w in gazepick_core::pipeline::tf_warnings(stream.tf(), &name) {
        eprintln!("warning: {w}");
    }
    if used_ns.is_empty() {
        bail!("{name}: no depth frame with TF to {:?} to fuse ({} skipped)", sel.base_frame, skipped.len());
    }
    if let ViewCount::First(n) = count {
        if used_ns.len() < n {
            eprintln!("warning: {name}: --views {n} but the log has {} frames with TF; fused those", used_ns.len());
        }
    }
    let mut estimate = fusion.estimate().context("no view held")?;
    // The single view's stages do not map one to one: segmenting counts as clustering, folding
    // (matching and refitting on all views) as fitting.
    estimate.timing = Timing {
        cluster_ms: segment_total_ms,
        fit_ms: fold_total_ms,
        total_ms: segment_total_ms + fold_total_ms,
        ..Timing::default()
    };
    Ok(Fused {
        estimate,
        frame: stream.base_frame(),
        used_ns,
        skipped,
        views_per_object: fusion.views_per_object(),
        fold_ms,
    })
}
