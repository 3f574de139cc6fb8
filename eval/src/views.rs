//! Shape accuracy from several views: each scene seen from its own camera and from that camera
//! turned round the table ([`gazepick_sim::views`]), every view's cloud in `base` through its
//! true pose, folded into one [`Fusion`] in stamp order, the fused estimate scored as
//! [`crate::shape::shape_eval`] scores one view's (visibility bands from the first view).

use gazepick_core::robot::fusion::{Fusion, FusionOptions};
use gazepick_sim::scene::World;
use gazepick_sim::spec::SceneSpec;
use gazepick_sim::views::{sweep_poses, view_rng};
use serde::Serialize;

use crate::shape::{ShapeReport, Tally, ViewTimings};
use crate::{Error, Result};

/// The multi-view part of a [`ShapeReport`].
#[derive(Debug, Clone, Serialize)]
pub struct ViewsSummary {
    /// Views per scene (the first is the scene's own).
    pub views: usize,
    /// The others turn by up to this much either side, degrees.
    pub sweep_deg: f64,
    /// Views folded into an existing fusion (all but the first of each scene).
    pub folded: usize,
    /// Mean time to segment a new view, ms.
    pub segment_ms_mean: f64,
    /// Mean time to match a segmented view and refit every object on all views, ms.
    pub fold_ms_mean: f64,
    /// Its 90th percentile, ms.
    pub fold_ms_p90: f64,
}

impl ViewsSummary {
    /// The summary of a run's view timings.
    pub fn of(t: &ViewTimings) -> Self {
        let mean = |v: &[f64]| if v.is_empty() { 0.0 } else { v.iter().sum::<f64>() / v.len() as f64 };
        let mut sorted = t.fold_ms.clone();
        sorted.sort_by(f64::total_cmp);
        let p90 = sorted.get(((sorted.len() as f64 - 1.0) * 0.9).round().max(0.0) as usize).copied().unwrap_or(0.0);
        Self {
            views: t.views,
            sweep_deg: t.sweep_deg,
            folded: t.fold_ms.len(),
            segment_ms_mean: mean(&t.segment_ms),
            fold_ms_mean: mean(&t.fold_ms),
            fold_ms_p90: p90,
        }
    }
}

/// [`crate::shape::shape_eval`] with `views` views per scene over `±sweep_deg` degrees, fused
/// with `opts`. One view is the single-view estimate exactly (the fusion of one view is).
#[allow(clippy::too_many_arguments)]
pub fn views_shape_eval(
    world: &mut World,
    spec: &SceneSpec,
    pool: &[usize],
    seed: u64,
    count: usize,
    opts: &FusionOptions,
    views: usize,
    sweep_deg: f64,
    progress: impl FnMut(usize),
) -> Result<ShapeReport> {
    let scenes = crate::identify::run_scenes(seed, count, (0, 1));
    Ok(views_tally(world, spec, pool, &scenes, opts, views, sweep_deg, progress)?.report())
}

/// [`views_shape_eval`] on these scenes of a run, (index, seed): the scores, which pool with
/// other shards' ([`Tally::pool`]).
#[allow(clippy::too_many_arguments)]
pub fn views_tally(
    world: &mut World,
    spec: &SceneSpec,
    pool: &[usize],
    scenes: &[(usize, u64)],
    opts: &FusionOptions,
    views: usize,
    sweep_deg: f64,
    mut progress: impl FnMut(usize),
) -> Result<Tally> {
    let mut tally = Tally::default();
    let mut timings = ViewTimings { views, sweep_deg, ..Default::default() };
    let clock = std::time::Instant::now();
    let now_ms = || clock.elapsed().as_secs_f64() * 1e3;
    for (done, &(i, seed)) in scenes.iter().enumerate() {
        let t0 = std::time::Instant::now();
        let scene = world.generate(spec, pool, seed)?;
        let poses =
            sweep_poses(&scene.layout, sweep_deg, views).ok_or(Error::NoLookAt { scene_seed: scene.truth.seed })?;
        let mut clouds = vec![scene.cloud()?];
        for (k, pose) in poses.iter().enumerate().skip(1) {
            let view = world.render_view(spec, &scene, *pose, &mut view_rng(scene.truth.seed, k))?;
            clouds.push(view.cloud(&scene)?);
        }
        let t1 = std::time::Instant::now();
        let mut fusion = Fusion::new(opts.clone())?;
        for (k, cloud) in clouds.into_iter().enumerate() {
            let folded = fusion.add_view(k as i64, cloud, &now_ms)?;
            if k > 0 {
                timings.segment_ms.push(folded.segment_ms);
                timings.fold_ms.push(folded.fold_ms);
            }
        }
        let est = fusion.estimate_in(0).ok_or(Error::NoFusedEstimate { scene_seed: scene.truth.seed })?;
        tally.seconds[0] += (t1 - t0).as_secs_f64();
        tally.seconds[1] += t1.elapsed().as_secs_f64();
        tally.add(i, &scene, &est);
        progress(done + 1);
    }
    tally.views = Some(timings);
    Ok(tally)
}
