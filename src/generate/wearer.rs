//! `gazepick generate --wearer`: the wearer's trials of a scene planned and rendered (one trial,
//! or a session of `--picks`), their preview strip, Pupil export and clean renders.

use std::io::Write;

use anyhow::{bail, Context, Result};
use gazepick_sim::egocam::{EgoFrame, EgoOptions, Egocam, Shot};
use gazepick_sim::preview::{strip, Image};
use gazepick_sim::scene::Scene;
use gazepick_sim::wearer::{plan_trial, SceneRays, Trial};

use super::{Args, Loaded};
use crate::output::{write_atomic, OutputDir};

/// A rendered trial: the wearer's plan and its glasses frames.
pub(super) type Rendered = (Trial, Vec<(i64, EgoFrame)>);

/// Plan and render the wearer's trials of one scene: one (at `--target` or a drawn object), or a
/// session of `--picks` chained in time. Writes the first one's preview strip (and Pupil export).
pub(super) fn trials(
    l: &mut Loaded,
    ego: &Egocam,
    scene: &Scene,
    args: &Args,
    stamp_ns: i64,
    stem: &str,
    dir: &mut OutputDir,
) -> Result<Vec<Rendered>> {
    let n = scene.layout.objects.len();
    if n == 0 {
        bail!("the scene holds no object to look at (objects.count = 0)");
    }
    if args.picks == 1 {
        let target = match args.target {
            Some(t) if t >= n => bail!("--target {t}: the scene holds {n} objects (0..{n})"),
            Some(t) => t,
            None => gazepick_sim::wearer::drawn_target(scene.truth.seed, n).unwrap_or(0),
        };
        let trial = first_trial(l, scene, target, stamp_ns)?;
        return Ok(vec![render_trial(l, ego, scene, args, trial, stem, dir)?]);
    }
    // The evaluation's session (`eval identify --session`): its order, offset and trial seeds.
    let order = gazepick_eval::identify::pick_order(n, scene.truth.seed, true);
    let offset = gazepick_sim::wearer::session_offset_deg(&l.spec.wearer, scene.truth.seed);
    let rays = SceneRays::new(&scene.layout, &l.world.assets)?;
    let mut out: Vec<Rendered> = Vec::with_capacity(args.picks);
    let mut start_ns = stamp_ns;
    for (p, &target) in order.iter().cycle().take(args.picks).enumerate() {
        let object_id = scene.truth.objects.get(target).map_or(target as u32 + 1, |o| o.id);
        // A second round over the objects draws new trials (the evaluation's trial index).
        let seed = gazepick_sim::wearer::trial_seed(scene.truth.seed, object_id, (p / n) as u32);
        let spec = &l.spec.wearer;
        let trial = gazepick_sim::wearer::plan_trial_with_offset(
            &scene.layout,
            &l.world.catalog,
            &rays,
            target,
            spec,
            seed,
            start_ns,
            Some(offset),
        )
        .with_context(|| format!("pick {p} (object {target})"))?;
        start_ns = trial.ns_of(trial.duration_s) + 1_000_000;
        let keep_preview = if p == 0 { stem.to_string() } else { String::new() };
        out.push(render_trial(l, ego, scene, args, trial, &keep_preview, dir)?);
    }
    Ok(out)
}

/// Render `trial`'s glasses frames; with a `stem`, write its preview strip (and Pupil export).
fn render_trial(
    l: &mut Loaded,
    ego: &Egocam,
    scene: &Scene,
    args: &Args,
    trial: Trial,
    stem: &str,
    dir: &mut OutputDir,
) -> Result<Rendered> {
    let target = trial.target;
    let options = EgoOptions {
        max_subframes: l.spec.wearer.max_subframes,
        rgb_noise: l.spec.wearer.rgb_noise,
        ..EgoOptions::default()
    };
    let mut frames = Vec::new();
    for (j, &stamp) in trial.frame_stamps_ns.iter().enumerate() {
        if j % args.frame_step.max(1) != 0 {
            continue;
        }
        let f = ego.render(
            &mut l.world,
            &Shot {
                layout: &scene.layout,
                trial: &trial,
                stamp_ns: stamp,
                region: None,
                noise_seed: gazepick_sim::wearer::frame_noise_seed(trial.seed, j),
            },
            &options,
        )?;
        frames.push((stamp, f));
    }
    // Preview: robot view with the target's box | the glasses frame in the middle of the dwell
    // with the last second of gaze (measured yellow, truth cyan).
    let mid = (trial.dwell_ns[0] + trial.dwell_ns[1]) / 2;
    if stem.is_empty() {
        return Ok((trial, frames));
    }
    if args.clean_renders {
        // The frame the page renders for this trial, before the log's JPEG coding (rendered
        // here when --frame-step left it out of the log).
        let (j, mid_ns) = trial.dwell_middle_frame().context("the trial has no frame")?;
        let rendered;
        let f = match frames.iter().find(|(s, _)| *s == mid_ns) {
            Some((_, f)) => f,
            None => {
                let noise_seed = gazepick_sim::wearer::frame_noise_seed(trial.seed, j);
                let shot = Shot { layout: &scene.layout, trial: &trial, stamp_ns: mid_ns, region: None, noise_seed };
                rendered = ego.render(&mut l.world, &shot, &options)?;
                &rendered
            }
        };
        let ids: Vec<u8> = f.ids.iter().flat_map(|v| v.to_le_bytes()).collect();
        write_atomic(&dir.path(format!("{stem}_wearer_ids.u32")), |file| Ok(file.write_all(&ids)?))?;
        write_atomic(&dir.path(format!("{stem}_wearer_rgb.u8")), |file| Ok(file.write_all(&f.rgb)?))?;
    }
    if let Some((stamp, f)) = frames.iter().min_by_key(|(s, _)| (s - mid).abs()) {
        let (w, h) = (scene.frame.width_px, scene.frame.height_px);
        let mut robot = Image::new(w, h, scene.rgb.clone());
        if let Some(b) = scene.truth.objects.get(target).and_then(|o| o.unoccluded_bbox_px) {
            robot.rect(b, [255, 40, 40]);
        }
        let mut glasses = Image::new(f.width_px, f.height_px, f.rgb.clone());
        gazepick_sim::preview::draw_gaze_trace(&mut glasses, &trial, *stamp);
        let png = strip(&[robot, glasses.scaled_to_height(h)])?;
        write_atomic(&dir.path(format!("{stem}_trial.png")), |file| Ok(file.write_all(&png)?))?;
    }
    if args.pupil {
        gazepick_sim::record::write_pupil_export(&dir.path(format!("{stem}_pupil")), &trial, &frames)?;
    }
    Ok((trial, frames))
}

/// The evaluation's first trial at object `target` of `scene`, starting at `stamp_ns`
/// (`gazepick eval identify` replays it in memory; `eval wearer` takes its statistics).
pub fn first_trial(l: &Loaded, scene: &Scene, target: usize, stamp_ns: i64) -> Result<Trial> {
    let object_id = scene.truth.objects.get(target).map_or(0, |o| o.id);
    let seed = gazepick_sim::wearer::trial_seed(scene.truth.seed, object_id, 0);
    let rays = SceneRays::new(&scene.layout, &l.world.assets)?;
    Ok(plan_trial(&scene.layout, &l.world.catalog, &rays, target, &l.spec.wearer, seed, stamp_ns)?)
}
