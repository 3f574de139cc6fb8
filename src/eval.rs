//! `gazepick eval`: accuracy on generated views, ours against the paper's pipeline.

use anyhow::Result;
use clap::Subcommand;
use gazepick_core::robot::estimate::EstimateOptions;
use gazepick_core::robot::synthetic::{fit_errors, fit_views, render_cloud, FitErrors};

#[derive(Subcommand)]
pub enum EvalCommand {
    /// Superquadric accuracy on the 48 single views (box, cylinder, jar; Table 1 sizes).
    Fit {
        /// Noise seed.
        #[arg(long, default_value_t = 7)]
        seed: u64,
        /// Print every view, not just the summary.
        #[arg(long)]
        verbose: bool,
    },
    /// Shape accuracy on generated scenes, per category (the paper's Table 1): the core's estimate
    /// from the simulated Xtion depth against the exact ground truth.
    /// (`--spec` default: the embedded scenes/default.toml.)
    Shape {
        #[command(flatten)]
        scenes: SceneSelection,
        /// Use the paper's pipeline (hull extrusion + Eq. 2) instead of ours.
        #[arg(long)]
        paper: bool,
        /// Print JSON instead of the table.
        #[arg(long)]
        json: bool,
    },
    /// The paper's Table 3 protocol on a `gazepick dataset` export: each test glasses crop against
    /// every robot crop of its scene (objects at least `--min-visible` visible), accuracy,
    /// precision, recall and F1 at the best threshold in [0.1, 2], with and without masks; also
    /// top-1 within the scene, for trained and held-out objects.
    Pairs {
        /// Folder written by `gazepick dataset`.
        data: std::path::PathBuf,
        /// Split to score.
        #[arg(long, default_value = "test")]
        split: String,
        /// Smallest visible fraction of the objects scored ("unoccluded").
        #[arg(long, default_value_t = 0.95)]
        min_visible: f64,
        /// Print JSON.
        #[arg(long)]
        json: bool,
        #[command(flatten)]
        matching: crate::run::MatchArgs,
    },
    /// Our I-VT fixation detector against a recording's own fixations (Pupil Labs' detector):
    /// a native Neon / Invisible folder or a Pupil Cloud export. Event-level F1 (a pair matches
    /// when its overlap covers half of the longer fixation), onset and offset errors.
    Fixations {
        /// Recording folder (`gaze ps1.raw` + `fixations ps1.raw`, or `gaze.csv` + `fixations.csv`).
        dir: std::path::PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
        /// Velocity threshold, degrees per second (default: the detector's).
        #[arg(long)]
        velocity_deg_s: Option<f64>,
    },
    /// The paper's identification protocol (§6.2.2) end to end on generated scenes: each object
    /// gazed at in turn from a random standing point, dwell trigger, glasses crops, matching.
    /// Top-1 with and without superquadric masks and the Table 4 pair metrics.
    /// (`--spec` default: scenes/occlusion200.toml, embedded.)
    Identify {
        #[command(flatten)]
        scenes: SceneSelection,
        /// Trials per object, each from another standing point.
        #[arg(long, default_value_t = 1)]
        trials_per_object: u32,
        /// Print JSON.
        #[arg(long)]
        json: bool,
        /// Write the crops of the first 40 scored trials to this folder (one PNG strip per trial:
        /// glasses crops, then each robot crop masked and plain; file names say right or wrong).
        #[arg(long)]
        crops_out: Option<std::path::PathBuf>,
        /// Scenes of scenes/unseen.toml (objects held out of training) for `top1_unseen`; 0 skips.
        #[arg(long, default_value_t = 50)]
        unseen_count: usize,
        #[command(flatten)]
        frames: FrameArgs,
        #[command(flatten)]
        matching: crate::run::MatchArgs,
    },
}

/// Which generated scenes an evaluation runs on.
#[derive(Debug, Clone, clap::Args)]
pub struct SceneSelection {
    /// Scene spec TOML (default: the subcommand's, embedded).
    #[arg(long)]
    pub spec: Option<std::path::PathBuf>,
    /// Object catalog TOML (default: the embedded scenes/catalog.toml).
    #[arg(long)]
    pub catalog: Option<std::path::PathBuf>,
    /// First seed (default: the spec's; another seed draws held-out scenes of the same spec).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Scenes: the first N (default: the spec's `count`).
    #[arg(long)]
    pub count: Option<usize>,
}

/// How the evaluation makes the wearer's glasses frames and IMU.
#[derive(Debug, Clone, Copy, clap::Args)]
pub struct FrameArgs {
    /// Keep every N-th glasses frame (as `generate --frame-step`).
    #[arg(long, default_value_t = 1)]
    pub frame_step: usize,
    /// Pass the glasses frames through the logs' JPEG codec at this quality (as `generate`
    /// writes them: 90), rendering them whole. Default: the renders as they are.
    #[arg(long)]
    pub jpeg_quality: Option<u8>,
    /// The glasses IMU's gravity error (localisation), standard deviation per axis, degrees.
    #[arg(long, default_value_t = 0.5)]
    pub gravity_noise_deg: f64,
}

fn eval_fixations(dir: &std::path::Path, json: bool, velocity: Option<f64>) -> Result<()> {
    use anyhow::Context;
    use gazepick_core::glasses::fixations::{detect_fixations, fixation_agreement, FixationOptions};
    let r = gazepick_core::io::pupil::read_recording_dir(dir).with_context(|| format!("reading {}", dir.display()))?;
    let (rec, kind) = (r.recording, r.kind);
    let camera = rec.camera.ok_or_else(|| {
        anyhow::anyhow!(
            "{}: no scene camera (calibration.bin or scene_camera.json) to turn pixels into angles",
            dir.display()
        )
    })?;
    if rec.fixations.is_empty() {
        anyhow::bail!("{}: the recording holds no reference fixations to compare with", dir.display());
    }
    let mut options = FixationOptions::default();
    if let Some(v) = velocity {
        if !(v.is_finite() && v > 0.0) {
            anyhow::bail!("--velocity-deg-s {v}: must be a positive number");
        }
        options.velocity_deg_s = v;
    }
    let ours = detect_fixations(&rec.gaze, &camera, &options);
    let a = fixation_agreement(&rec.fixations, &ours);
    if json {
        println!("{}", serde_json::to_string_pretty(&a)?);
    } else {
        println!(
            "{} ({kind}, {} gaze samples): {} reference fixations, {} detected, {} matched: precision {:.3}, recall {:.3}, F1 {:.3}; onset error {:.1} ms, offset error {:.1} ms",
            dir.display(),
            rec.gaze.len(),
            a.reference,
            a.detected,
            a.matched,
            a.precision,
            a.recall,
            a.f1,
            a.onset_error_ms,
            a.offset_error_ms
        );
    }
    Ok(())
}

fn write_trial_crops(dir: &std::path::Path, r: &gazepick_eval::identify::IdentifyReport) -> Result<()> {
    use anyhow::Context;
    use gazepick_sim::preview::{strip, Image};
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for c in &r.crops {
        let Some(o) = r.outcomes.get(c.outcome) else { continue };
        let h = 128;
        let mut parts: Vec<Image> =
            c.glasses.iter().map(|g| Image::new(g.width_px, g.height_px, g.data.clone()).scaled_to_height(h)).collect();
        for (id, masked, plain) in &c.robot {
            let mut m = Image::new(masked.width_px, masked.height_px, masked.data.clone()).scaled_to_height(h);
            if Some(*id) == o.target_estimate {
                let (w, hh) = (m.width, m.height);
                m.rect([0, 0, w, hh], [40, 220, 60]);
            }
            if Some(*id) == o.best_masked {
                let (w, hh) = (m.width, m.height);
                m.rect([2, 2, w.saturating_sub(2), hh.saturating_sub(2)], [230, 200, 40]);
            }
            parts.push(m);
            parts.push(Image::new(plain.width_px, plain.height_px, plain.data.clone()).scaled_to_height(h));
        }
        let right = o.target_estimate.is_some() && o.best_masked == o.target_estimate;
        let name = format!("trial_{:04}_{}_{}.png", c.outcome, o.target, if right { "right" } else { "wrong" });
        let png = strip(&parts)?;
        std::fs::write(dir.join(&name), png).with_context(|| format!("writing {name}"))?;
    }
    Ok(())
}

/// What `eval identify` writes besides its report.
struct IdentifyOutput<'a> {
    json: bool,
    crops_out: Option<&'a std::path::Path>,
    unseen_count: usize,
}

fn eval_identify(
    sel: &SceneSelection,
    trials_per_object: u32,
    out: &IdentifyOutput<'_>,
    frames: &FrameArgs,
    matching: &crate::run::MatchArgs,
) -> Result<()> {
    let IdentifyOutput { json, crops_out, unseen_count } = *out;
    let (spec, catalog) = (sel.spec.as_deref(), sel.catalog.as_deref());
    let mut l = match spec {
        Some(_) => crate::generate::load(spec, catalog)?,
        None => crate::generate::load_text(
            gazepick_sim::spec::OCCLUSION200_SPEC,
            "scenes/occlusion200.toml (embedded)",
            catalog,
        )?,
    };
    let seed = sel.seed.unwrap_or(l.spec.seed);
    let count = sel.count.unwrap_or(l.spec.count);
    let chosen = matching.embedder()?;
    let embedder = &chosen.embedder;
    let opts = gazepick_eval::identify::IdentifyEvalOptions {
        run: matching.run_options(&chosen),
        trials_per_object,
        // Also the crops the trigger latency is measured on.
        keep_crops: if crops_out.is_some() { 40 } else { LATENCY_TRIALS },
        gravity_noise_deg: frames.gravity_noise_deg,
        frames: gazepick_eval::identify::FrameOptions { step: frames.frame_step, jpeg_quality: frames.jpeg_quality },
    };
    let bar = crate::progress(count as u64, "scenes");
    let r = gazepick_eval::identify::identify_eval(
        &mut l.world,
        &l.spec,
        &l.pool,
        &gazepick_eval::identify::scene_seeds(seed, count),
        embedder.as_ref(),
        &opts,
        |_| bar.inc(1),
    )?;
    bar.finish_and_clear();
    if let Some(dir) = crops_out {
        write_trial_crops(dir, &r)?;
    }
    let (pair, pair_no_mask) = r.pair_metrics();
    let latency = trigger_latency_ms(&r, embedder.as_ref(), &opts.run.identify, &opts.run.crops)?;
    let unseen = if unseen_count > 0 {
        let mut u =
            crate::generate::load_text(gazepick_sim::spec::UNSEEN_SPEC, "scenes/unseen.toml (embedded)", catalog)?;
        let held_out = gazepick_sim::spec::SceneSpec::parse(gazepick_sim::spec::DATASET_SPEC, "scenes/dataset.toml")?
            .dataset
            .held_out;
        let bar = crate::progress(unseen_count as u64, "unseen scenes");
        let opts = gazepick_eval::identify::IdentifyEvalOptions { keep_crops: 0, ..opts.clone() };
        let seeds = gazepick_eval::identify::scene_seeds(u.spec.seed, unseen_count);
        let ru = gazepick_eval::identify::identify_eval(
            &mut u.world,
            &u.spec,
            &u.pool,
            &seeds,
            embedder.as_ref(),
            &opts,
            |_| bar.inc(1),
        )?;
        bar.finish_and_clear();
        let (top1, trials) = ru.top1_of(&held_out);
        Some(serde_json::json!({
            "spec": u.spec.name, "seed": u.spec.seed, "scenes": unseen_count, "held_out": held_out,
            "trials": trials, "top1": top1, "top1_all_objects": ru.top1(), "trials_all_objects": ru.trials(),
            "top1_localized": ru.top1_localized_of(&held_out),
        }))
    } else {
        None
    };
    let top1_unseen = unseen.as_ref().and_then(|u| u["top1"].as_f64());
    // The look-alike families (the two cereals, milks, jams) are where the matching is hardest.
    let split = |some: bool| {
        let (top1, trials) = r.top1_where(|o| (o.lookalikes > 0) == some);
        serde_json::json!({ "top1": top1, "trials": trials })
    };
    let lookalike_split = (split(false), split(true));
    let v = {
        serde_json::json!({
            "spec": l.spec.name,
            "seed": seed,
            "scenes": r.scenes,
            "embedder": embedder.name(),
            "masks": opts.run.masks.mode,
            "trials": r.trials(),
            "top1": r.top1(),
            "top1_no_mask": r.top1_no_mask(),
            "top1_both_crops": r.top1_both(),
            "top1_localized": r.top1_localized(),
            "localized_share": r.top1_localized().map(|_| r.localized_share()),
            "localize_ms_median": r.localize_ms_median(),
            "localize_reprojection_px_median": r.reprojection_px_median(),
            "gaze_nearest_target": r.gaze_nearest_target(),
            "unsure": r.unsure(),
            "sure_precision": r.sure_precision(),
            "pair": pair,
            "pair_no_mask": pair_no_mask,
            "planned": r.planned,
            "not_visible": r.not_visible,
            "no_trigger": r.no_trigger,
            "no_crop": r.no_crop,
            "off_target_triggers": r.off_target_triggers,
            "seconds": r.seconds,
            "top1_by_lookalikes": {
                "none_on_table": lookalike_split.0,
                "some_on_table": lookalike_split.1,
            },
            "top1_unseen": top1_unseen,
            "unseen": unseen,
            "trigger_latency_ms": latency,
            "outcomes": r.outcomes,
        })
    };
    if json {
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print_identify(&v, &l.spec_file, &l.world.renderer.adapter);
    }
    Ok(())
}

#[derive(serde::Deserialize)]
struct IndexLine {
    file: String,
    camera: String,
    variant: String,
    held_out: bool,
    instance_id: u32,
    scene_index: usize,
    split: String,
    visible_fraction: f64,
}

fn eval_pairs(
    data: &std::path::Path,
    split: &str,
    min_visible: f64,
    json: bool,
    matching: &crate::run::MatchArgs,
) -> Result<()> {
    use anyhow::Context;
    use gazepick_core::matching::embed::{squared_distance, CropView};
    use gazepick_eval::identify::best_threshold;
    let index = data.join("index.jsonl");
    let text = std::fs::read_to_string(&index).with_context(|| format!("reading {}", index.display()))?;
    let mut lines = Vec::new();
    for (n, l) in text.lines().enumerate() {
        let line: IndexLine =
            serde_json::from_str(l).with_context(|| format!("{}:{}: not a crop record", index.display(), n + 1))?;
        if line.split == split && line.visible_fraction >= min_visible {
            lines.push(line);
        }
    }
    if !lines.iter().any(|l| l.camera == "glasses") {
        anyhow::bail!("{}: no glasses crop in split {split:?} with visible fraction >= {min_visible}", index.display());
    }
    let chosen = matching.embedder()?;
    let e = chosen.embedder.as_ref();
    let bar = crate::progress(lines.len() as u64, "crops");
    let mut emb = Vec::with_capacity(lines.len());
    for chunk in lines.chunks(16) {
        let mut images = Vec::new();
        for l in chunk {
            let path = data.join(&l.file);
            let bytes = std::fs::read(&path).with_context(|| format!("reading {}", path.display()))?;
            images.push(
                gazepick_core::io::log::rgb_from_compressed(&bytes, "png")
                    .with_context(|| format!("decoding {}", path.display()))?,
            );
        }
        let views: Vec<CropView<'_>> = images.iter().map(CropView::whole).collect();
        emb.extend(e.embed_all(&views)?);
        bar.inc(chunk.len() as u64);
    }
    bar.finish_and_clear();
    let mut out = serde_json::Map::new();
    for variant in ["masked", "plain"] {
        let mut pairs = Vec::new();
        let (mut hits, mut n) = ([0usize; 2], [0usize; 2]);
        for (i, g) in lines.iter().enumerate().filter(|(_, l)| l.camera == "glasses") {
            let cands: Vec<(usize, f32)> = lines
                .iter()
                .enumerate()
                .filter(|(_, r)| r.camera == "robot" && r.variant == variant && r.scene_index == g.scene_index)
                .map(|(j, _)| (j, squared_distance(&emb[i], &emb[j])))
                .collect();
            let Some(&(best, _)) = cands.iter().min_by(|a, b| a.1.total_cmp(&b.1)) else { continue };
            let k = usize::from(g.held_out);
            n[k] += 1;
            hits[k] += usize::from(lines[best].instance_id == g.instance_id);
            pairs.extend(cands.iter().map(|&(j, d)| (d, lines[j].instance_id == g.instance_id)));
        }
        let m = best_threshold(&pairs);
        let rate = |k: usize| if n[k] > 0 { Some(hits[k] as f64 / n[k] as f64) } else { None };
        out.insert(
            variant.into(),
            serde_json::json!({
                "pairs": pairs.len(), "best": m, "top1_trained": rate(0), "top1_held_out": rate(1),
                "glasses_trained": n[0], "glasses_held_out": n[1],
            }),
        );
    }
    let v = serde_json::json!({
        "data": data.display().to_string(), "split": split, "min_visible": min_visible,
        "embedder": e.name(), "crops": lines.len(), "results": out,
    });
    if json {
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{} split of {}, objects >= {min_visible} visible, {} crops, embedder {}",
            split,
            data.display(),
            lines.len(),
            e.name()
        );
        println!("Table 3 pair metrics at the best-F1 threshold in [0.1, 2] (paper, ResNet-50: 0.971 / 0.830 / 0.965 / 0.892 at 1.597):");
        println!(
            "| robot crops | pairs | threshold | accuracy | precision | recall | F1 | top-1 trained | top-1 held out |"
        );
        println!("| --- | --- | --- | --- | --- | --- | --- | --- | --- |");
        for (variant, r) in &out {
            let b = &r["best"];
            let f = |x: &serde_json::Value| x.as_f64().map_or("-".into(), |x| format!("{x:.3}"));
            println!(
                "| {variant} | {} | {} | {} | {} | {} | {} | {} | {} |",
                r["pairs"],
                f(&b["threshold"]),
                f(&b["accuracy"]),
                f(&b["precision"]),
                f(&b["recall"]),
                f(&b["f1"]),
                f(&r["top1_trained"]),
                f(&r["top1_held_out"])
            );
        }
    }
    Ok(())
}

/// Trials whose crops are kept for the latency measurement.
const LATENCY_TRIALS: usize = 20;

/// Median time from a trigger to its answer with the robot embeddings cached: embed one glasses
/// frame's crop (the trigger frame's; with `--glasses-zoom-px` also the tighter one, cut from the
/// middle of the kept crop) and pick the nearest robot crop. On this thread only (tract runs a
/// model on one thread). `None` when no trial kept its crops.
fn trigger_latency_ms(
    r: &gazepick_eval::identify::IdentifyReport,
    embedder: &dyn gazepick_core::matching::embed::Embedder,
    opts: &gazepick_core::matching::identify::IdentifyOptions,
    crops: &gazepick_core::glasses::crop::GlassesCropOptions,
) -> Result<Option<f64>> {
    use gazepick_core::matching::embed::CropView;
    let mut times = Vec::new();
    for t in r.crops.iter().take(LATENCY_TRIALS) {
        let Some(glasses) = t.glasses.last() else { continue };
        let zoomed: Vec<gazepick_core::base::image::RgbImage> = crops
            .sides_px()
            .skip(1)
            .map(|side| {
                let (u0, v0) = (glasses.width_px.saturating_sub(side) / 2, glasses.height_px.saturating_sub(side) / 2);
                let b = gazepick_core::base::image::BoxPx { u0, v0, u1: u0 + side, v1: v0 + side };
                glasses.cut(b, |_, _| true)
            })
            .collect();
        let views: Vec<CropView<'_>> =
            t.robot.iter().map(|(_, masked, _)| CropView { image: masked, mask: None }).collect();
        let robot: Vec<(usize, Vec<f32>)> =
            t.robot.iter().map(|(id, _, _)| *id).zip(embedder.embed_all(&views)?).collect();
        for _ in 0..3 {
            let t0 = std::time::Instant::now();
            let mut g = vec![embedder.embed(CropView::whole(glasses))?];
            for z in &zoomed {
                g.push(embedder.embed(CropView::whole(z))?);
            }
            let id = gazepick_core::matching::identify::identify(&g, &robot, opts)?;
            std::hint::black_box(id);
            times.push(t0.elapsed().as_secs_f64() * 1e3);
        }
    }
    times.sort_by(f64::total_cmp);
    Ok(times.get(times.len() / 2).copied())
}

pub fn run(cmd: EvalCommand) -> Result<()> {
    match cmd {
        EvalCommand::Identify { scenes, trials_per_object, json, crops_out, unseen_count, frames, matching } => {
            let out = IdentifyOutput { json, crops_out: crops_out.as_deref(), unseen_count };
            eval_identify(&scenes, trials_per_object, &out, &frames, &matching)
        }
        EvalCommand::Pairs { data, split, min_visible, json, matching } => {
            eval_pairs(&data, &split, min_visible, json, &matching)
        }
        EvalCommand::Fixations { dir, json, velocity_deg_s } => eval_fixations(&dir, json, velocity_deg_s),
        EvalCommand::Fit { seed, verbose } => eval_fit(seed, verbose),
        EvalCommand::Shape { scenes, paper, json } => {
            let mut l = crate::generate::load(scenes.spec.as_deref(), scenes.catalog.as_deref())?;
            let seed = scenes.seed.unwrap_or(l.spec.seed);
            let count = scenes.count.unwrap_or(l.spec.count);
            let opts = if paper { EstimateOptions::paper() } else { EstimateOptions::default() };
            let bar = crate::progress(count as u64, "scenes");
            let report =
                gazepick_eval::shape::shape_eval(&mut l.world, &l.spec, &l.pool, seed, count, &opts, |_| bar.inc(1))?;
            bar.finish_and_clear();
            if json {
                println!("{}", serde_json::to_string_pretty(&report)?);
            } else {
                println!(
                    "spec {} ({}), seed {seed}, {} pipeline",
                    l.spec.name,
                    l.spec_file,
                    if paper { "paper" } else { "our" }
                );
                print!("{}", report.table());
                println!(
                    "time: {:.1} s generating, {:.1} s estimating ({})",
                    report.seconds[0], report.seconds[1], l.world.renderer.adapter
                );
            }
            Ok(())
        }
    }
}

#[derive(Default)]
struct Summary {
    n: usize,
    missed: usize,
    axes: f64,
    center: f64,
    yaw: f64,
    yaw_n: usize,
    surface: f64,
    worst_surface: f64,
    over_20mm: usize,
    time_ms: f64,
}

impl Summary {
    fn add(&mut self, e: &FitErrors, ms: f64) {
        self.n += 1;
        self.axes += e.axes_m;
        self.center += e.center_m;
        if let Some(y) = e.yaw_rad {
            self.yaw += y;
            self.yaw_n += 1;
        }
        self.surface += e.surface_m;
        self.worst_surface = self.worst_surface.max(e.surface_m);
        self.over_20mm += usize::from(e.surface_m > 0.02);
        self.time_ms += ms;
    }
    fn line(&self, name: &str) -> String {
        let n = self.n.max(1) as f64;
        format!(
            "{:<18} {:>5} {:>6} {:>9.2} {:>9.2} {:>9.2} {:>10.2} {:>10.2} {:>6} {:>9.2}",
            name,
            self.n,
            self.missed,
            self.axes / n * 1e3,
            self.center / n * 1e3,
            (self.yaw / self.yaw_n.max(1) as f64).to_degrees(),
            self.surface / n * 1e3,
            self.worst_surface * 1e3,
            self.over_20mm,
            self.time_ms / n
        )
    }
}

fn eval_fit(seed: u64, verbose: bool) -> Result<()> {
    let views = fit_views();
    let methods = [("ours (free space)", EstimateOptions::default()), ("paper (hull+Eq.2)", EstimateOptions::paper())];
    let mut sums: Vec<Summary> = methods.iter().map(|_| Summary::default()).collect();
    let bar = crate::progress(views.len() as u64, "views");
    for view in &views {
        let cloud = render_cloud(&view.scene, seed)?;
        let gt = &view.scene.objects[0];
        for (k, (name, opts)) in methods.iter().enumerate() {
            let est = crate::timed_estimate(&cloud, opts)?;
            match est.objects.first() {
                Some(o) if est.objects.len() == 1 => {
                    let e = fit_errors(&o.superquadric, gt);
                    sums[k].add(&e, est.timing.fit_ms);
                    if verbose {
                        bar.println(format!(
                            "{:<28} {:<18} axes {:5.1} mm  centre {:5.1} mm  yaw {:>5}  surface {:5.1} mm",
                            view.label,
                            name,
                            e.axes_m * 1e3,
                            e.center_m * 1e3,
                            e.yaw_rad.map_or("-".to_string(), |y| format!("{:.1}", y.to_degrees())),
                            e.surface_m * 1e3
                        ));
                    }
                }
                _ => sums[k].missed += 1,
            }
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    println!("Superquadric fit on {} generated single views (seed {seed}), errors are means:", views.len());
    println!(
        "{:<18} {:>5} {:>6} {:>9} {:>9} {:>9} {:>10} {:>10} {:>6} {:>9}",
        "method", "views", "missed", "axes_mm", "centre_mm", "yaw_deg", "surface_mm", "worst_mm", ">20mm", "fit_ms"
    );
    for ((name, _), s) in methods.iter().zip(&sums) {
        println!("{}", s.line(name));
    }
    Ok(())
}

/// The text report of `eval identify` from its JSON report `v`.
fn print_identify(v: &serde_json::Value, spec_file: &str, adapter: &str) {
    let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
    let n = |k: &str| v[k].as_u64().unwrap_or(0);
    println!(
        "spec {} ({spec_file}), seed {}, {} scenes, embedder {}, masks {}",
        v["spec"].as_str().unwrap_or("?"),
        v["seed"],
        v["scenes"],
        v["embedder"].as_str().unwrap_or("?"),
        v["masks"]
    );
    println!(
        "trials: {} planned, {} target not visible to the wearer, {} no trigger in the dwell, {} no glasses crop -> {} scored ({} triggers off target)",
        n("planned"), n("not_visible"), n("no_trigger"), n("no_crop"), n("trials"), n("off_target_triggers")
    );
    println!(
        "top-1 among the objects on the table: {:.3} with superquadric masks, {:.3} without",
        f("top1"),
        f("top1_no_mask")
    );
    if let Some(t) = v["top1_localized"].as_f64() {
        println!(
            "top-1 with the glasses localised (--localize): {t:.3}; {:.3} of trials localised (median image-space error {:.1} px), median {:.1} ms per trigger",
            f("localized_share"),
            f("localize_reprojection_px_median"),
            f("localize_ms_median")
        );
    }
    println!(
        "the measured gaze is nearest to the target (true render) in {:.3} of trials: the ceiling of a pick by gaze position alone",
        f("gaze_nearest_target")
    );
    println!("unsure: {:.3} of answers; sure answers right: {:.3}", f("unsure"), f("sure_precision"));
    let split = &v["top1_by_lookalikes"];
    println!(
        "top-1 with a look-alike of the target on the table: {:.3} over {} trials; without: {:.3} over {}",
        split["some_on_table"]["top1"].as_f64().unwrap_or(f64::NAN),
        split["some_on_table"]["trials"],
        split["none_on_table"]["top1"].as_f64().unwrap_or(f64::NAN),
        split["none_on_table"]["trials"]
    );
    let u = &v["unseen"];
    if !u.is_null() {
        println!(
            "top-1 on objects never trained on ({}, {} scenes): {:.3} over {} trials ({:.3} over all {} trials there)",
            u["spec"].as_str().unwrap_or("?"),
            u["scenes"],
            u["top1"].as_f64().unwrap_or(f64::NAN),
            u["trials"],
            u["top1_all_objects"].as_f64().unwrap_or(f64::NAN),
            u["trials_all_objects"]
        );
    }
    if let Some(l) = v["trigger_latency_ms"].as_f64() {
        println!("trigger latency (one glasses crop against cached robot embeddings, one thread): median {l:.2} ms");
    }
    println!("Table 4 pair metrics at the best-F1 threshold in [0.1, 2]:");
    println!("| crops | threshold | accuracy | precision | recall | F1 |");
    println!("| --- | --- | --- | --- | --- | --- |");
    for (name, key) in [("with masks", "pair"), ("without masks", "pair_no_mask")] {
        let m = |k: &str| v[key][k].as_f64().unwrap_or(f64::NAN);
        println!(
            "| {name} | {:.3} | {:.3} | {:.3} | {:.3} | {:.3} |",
            m("threshold"),
            m("accuracy"),
            m("precision"),
            m("recall"),
            m("f1")
        );
    }
    let s = |i: usize| v["seconds"][i].as_f64().unwrap_or(f64::NAN);
    println!("time: {:.1} s generating, {:.1} s robot side, {:.1} s glasses side ({adapter})", s(0), s(1), s(2));
}
