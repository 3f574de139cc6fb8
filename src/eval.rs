//! `gazepick eval`: accuracy on generated views, ours against the paper's pipeline.

use anyhow::Result;
use clap::Subcommand;
use gazepick_core::base::file::{read_capped, read_text_capped, MAX_IMAGE_BYTES, MAX_TEXT_BYTES};
use gazepick_core::robot::estimate::EstimateOptions;
use gazepick_core::robot::fusion::FusionOptions;
use gazepick_core::robot::synthetic::{fit_errors, fit_views, render_cloud, FitErrors};

use crate::eval_identify::{IdentifyArgs, SceneSelection};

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
        /// Split stacked clusters (as `estimate --split-stacks`).
        #[arg(long)]
        split_stacks: bool,
        /// Views per scene: the scene's own and `N - 1` more from the robot turned round the
        /// table (`--head-sweep`), fused (as `estimate --views`).
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=16))]
        views: u32,
        /// The other views turn round the table by up to this much either side, degrees.
        #[arg(long, default_value_t = 20.0)]
        head_sweep: f64,
        /// Print JSON instead of the table.
        #[arg(long)]
        json: bool,
        /// Run only the scenes whose index is i modulo N, for batch systems: with `--shard-out`,
        /// and `gazepick eval merge` pools the shards.
        #[arg(long, requires = "shard_out")]
        shard: Option<String>,
        /// Write this shard's scores to this new file (docs/FORMATS.md, "Evaluation shards").
        #[arg(long, requires = "shard")]
        shard_out: Option<std::path::PathBuf>,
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
    Identify(IdentifyArgs),
    /// Pool the shards of one `eval identify` run (`--shard i/N --shard-out FILE`) into the
    /// report one process gives on the same scenes (equal up to the timings).
    Merge(crate::eval_merge::MergeArgs),
    /// The simulated wearer's gaze against a real recording's: fixation durations, saccade
    /// amplitudes and peak velocities, in-fixation noise, blink rate, with the two-sample KS
    /// statistic per quantity (generated trials of the recording's glasses profile).
    Wearer(crate::eval_wearer::WearerArgs),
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
    let text = read_text_capped(&index, MAX_TEXT_BYTES, "dataset index")?;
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
            let bytes = read_capped(&path, MAX_IMAGE_BYTES, "crop PNG")?;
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

pub fn run(cmd: EvalCommand) -> Result<()> {
    match cmd {
        EvalCommand::Identify(args) => crate::eval_identify::eval_identify(&args),
        EvalCommand::Merge(args) => crate::eval_merge::eval_merge(&args),
        EvalCommand::Wearer(args) => crate::eval_wearer::eval_wearer(&args),
        EvalCommand::Pairs { data, split, min_visible, json, matching } => {
            eval_pairs(&data, &split, min_visible, json, &matching)
        }
        EvalCommand::Fixations { dir, json, velocity_deg_s } => eval_fixations(&dir, json, velocity_deg_s),
        EvalCommand::Fit { seed, verbose } => eval_fit(seed, verbose),
        EvalCommand::Shape { scenes, paper, split_stacks, views, head_sweep, json, shard, shard_out } => {
            let mut l = crate::generate::load(scenes.spec.as_deref(), scenes.catalog.as_deref())?;
            let seed = scenes.seed.unwrap_or(l.spec.seed);
            let count = scenes.count.unwrap_or(l.spec.count);
            let mut opts = if paper { EstimateOptions::paper() } else { EstimateOptions::default() };
            opts.stacks.enabled = split_stacks;
            if !(head_sweep.is_finite() && (0.0..=90.0).contains(&head_sweep)) {
                anyhow::bail!("--head-sweep {head_sweep}: must be 0-90 degrees");
            }
            let shard = shard.as_deref().map(crate::generate::parse_shard).transpose()?.unwrap_or((0, 1));
            if let Some(out) = shard_out.as_ref().filter(|o| o.exists()) {
                anyhow::bail!(
                    "--shard-out {}: exists; not overwritten (remove it or name another file)",
                    out.display()
                );
            }
            let run_scenes = gazepick_eval::identify::run_scenes(seed, count, shard);
            let bar = crate::progress(run_scenes.len() as u64, "scenes");
            let (world, spec, pool) = (&mut l.world, &l.spec, &l.pool);
            let tally = if views > 1 {
                let fusion = FusionOptions { estimate: opts.clone(), ..FusionOptions::default() };
                let (v, sweep) = (views as usize, head_sweep);
                gazepick_eval::views::views_tally(world, spec, pool, &run_scenes, &fusion, v, sweep, |_| bar.inc(1))?
            } else {
                gazepick_eval::shape::shape_tally(world, spec, pool, &run_scenes, &opts, |_| bar.inc(1))?
            };
            bar.finish_and_clear();
            if let Some(out) = &shard_out {
                let run = crate::eval_merge::ShapeRun {
                    spec: l.spec.name.clone(),
                    spec_file: l.spec_file.clone(),
                    seed,
                    count,
                    paper,
                    options: format!("{opts:?} views {views} sweep {head_sweep}"),
                };
                let adapter = l.world.renderer.adapter.clone();
                crate::eval_merge::write_shape_shard(out, shard, run, adapter, &tally)?;
            }
            let report = tally.report();
            crate::eval_merge::print_shape(
                &report,
                json,
                &l.spec.name,
                &l.spec_file,
                seed,
                paper,
                &l.world.renderer.adapter,
            )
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
