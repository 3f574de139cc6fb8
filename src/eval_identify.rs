//! `gazepick eval identify`: the paper's identification protocol (§6.2.2) on generated scenes,
//! through `gazepick-eval`, with its JSON and text reports.

use crate::eval_shard::{ReportPart, RunHeader, UnseenHeader, UnseenPart, UnseenRun};
use anyhow::{Context, Result};
use gazepick_core::matching::confidence::{
    expected_calibration_error, risk_coverage, ConfidenceModel, ConfidenceModels,
};
use gazepick_eval::identify::{identify_eval, run_scenes, FrameOptions, IdentifyEvalOptions, IdentifyReport};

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
    #[arg(long, default_value_t = 1, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    pub frame_step: usize,
    /// Pass the glasses frames through the logs' JPEG codec at this quality (as `generate`
    /// writes them: 90), rendering them whole. Default: the renders as they are.
    #[arg(long)]
    pub jpeg_quality: Option<u8>,
    /// The glasses IMU's gravity error (localisation), standard deviation per axis, degrees.
    #[arg(long, default_value_t = 0.5)]
    pub gravity_noise_deg: f64,
}

/// `gazepick eval identify` arguments.
#[derive(Debug, clap::Args)]
pub struct IdentifyArgs {
    #[command(flatten)]
    pub scenes: SceneSelection,
    /// Trials per object, each from another standing point.
    #[arg(long, default_value_t = 1)]
    pub trials_per_object: u32,
    /// Sessions: each scene's trials are one wearer's picks (seeded random order, one
    /// calibration offset), the learned gaze offset kept from pick to pick.
    #[arg(long)]
    pub session: bool,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Write the crops of the first 40 scored trials to this folder (one PNG strip per trial:
    /// glasses crops, then each robot crop masked and plain; file names say right or wrong).
    #[arg(long)]
    pub crops_out: Option<std::path::PathBuf>,
    /// Scenes of scenes/unseen.toml (objects held out of training) for `top1_unseen`; 0 skips.
    #[arg(long, default_value_t = 50)]
    pub unseen_count: usize,
    /// Fit the confidence model (the probability that an answer is right, and its pick threshold)
    /// on these scenes' answers and write it to this file (a new file; never on the protocol's
    /// own seeds: choose tuning seeds with --seed). Merge it into models/confidence.json to ship
    /// it.
    #[arg(long)]
    pub fit_confidence: Option<std::path::PathBuf>,

    /// Run only the scenes whose index is i modulo N (of the protocol's scenes and of the unseen
    /// ones), for batch systems: with `--shard-out`, and `gazepick eval merge` pools the shards.
    #[arg(long, requires = "shard_out")]
    pub shard: Option<String>,
    /// Write this shard's whole report (every trial, its pairs) to this new file, for `gazepick
    /// eval merge` (docs/FORMATS.md, "Evaluation shards").
    #[arg(long, requires = "shard")]
    pub shard_out: Option<std::path::PathBuf>,

    #[command(flatten)]
    pub frames: FrameArgs,
    #[command(flatten)]
    pub matching: crate::run::MatchArgs,
}

/// Run `eval identify`: the protocol's scenes (and the unseen objects' scenes), then the report.
pub fn eval_identify(args: &IdentifyArgs) -> Result<()> {
    let (sel, frames, matching) = (&args.scenes, &args.frames, &args.matching);
    let (spec, catalog) = (sel.spec.as_deref(), sel.catalog.as_deref());
    let shard = args.shard.as_deref().map(crate::generate::parse_shard).transpose()?.unwrap_or((0, 1));
    if let Some(out) = &args.shard_out {
        if out.exists() {
            anyhow::bail!("--shard-out {}: exists; not overwritten (remove it or name another file)", out.display());
        }
        if args.fit_confidence.is_some() {
            anyhow::bail!("--fit-confidence with --shard: fit on the whole run's answers, in one process");
        }
    }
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
    let embedder = chosen.embedder.as_ref();
    let opts = IdentifyEvalOptions {
        run: matching.run_options(&chosen),
        trials_per_object: args.trials_per_object,
        // Also the crops the trigger latency is measured on.
        keep_crops: if args.crops_out.is_some() { 40 } else { LATENCY_TRIALS },
        gravity_noise_deg: frames.gravity_noise_deg,
        frames: FrameOptions { step: frames.frame_step, jpeg_quality: frames.jpeg_quality },
        session: args.session,
    };
    let scenes = run_scenes(seed, count, shard);
    let bar = crate::progress(scenes.len() as u64, "scenes");
    let r = identify_eval(&mut l.world, &l.spec, &l.pool, &scenes, embedder, &opts, |_| bar.inc(1))?;
    bar.finish_and_clear();
    if let Some(dir) = &args.crops_out {
        write_trial_crops(dir, &r)?;
    }
    if let Some(out) = &args.fit_confidence {
        let what = format!(
            "eval identify --seed {seed} --count {count}{}",
            if opts.run.localize.is_some() { " --localize" } else { "" }
        );
        let model = fit_confidence(&r, embedder.name(), opts.run.localize.is_some(), &what)?;
        crate::output::write_new_file(out, &serde_json::to_string_pretty(&model)?)
            .with_context(|| format!("--fit-confidence {}", out.display()))?;
        eprintln!("wrote the confidence model fitted on {} answers to {}", r.trials(), out.display());
    }
    let latency = trigger_latency_ms(&r, embedder, &opts.run.identify, &opts.run.crops)?;
    let unseen = unseen_eval(args.unseen_count, catalog, embedder, &opts, shard)?;
    let run = RunHeader {
        spec: l.spec.name.clone(),
        spec_file: l.spec_file.clone(),
        seed,
        count,
        unseen_count: args.unseen_count,
        embedder: embedder.name().into(),
        masks: serde_json::to_value(opts.run.masks.mode)?,
        session: opts.session,
        trials_per_object: opts.trials_per_object,
        options: format!("{:?} {:?} {}", opts.run, opts.frames, opts.gravity_noise_deg),
    };
    if let Some(out) = &args.shard_out {
        let part = crate::eval_shard::IdentifyShard {
            format: crate::eval_shard::SHARD_FORMAT.into(),
            kind: "identify".into(),
            shard: [shard.0, shard.1],
            run: run.clone(),
            adapter: l.world.renderer.adapter.clone(),
            part: ReportPart::of(&r),
            unseen: unseen.as_ref().map(|u| UnseenPart { header: u.header.clone(), part: ReportPart::of(&u.report) }),
            trigger_latency_ms: latency,
        };
        crate::eval_shard::write_shard(out, &part)?;
        eprintln!(
            "wrote shard {}/{} ({} scenes, {} trials) to {}",
            shard.0,
            shard.1,
            r.scenes,
            r.trials(),
            out.display()
        );
    }
    let v = identify_json(&r, &run, unseen.as_ref().map(|u| unseen_json(&u.header, &u.report)), latency);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print_identify(&v, &l.spec_file, &l.world.renderer.adapter);
    }
    Ok(())
}

/// The whole JSON report of `eval identify` (docs/FORMATS.md) from the pooled report, its run and
/// the unseen objects' JSON; `latency_ms` is [`trigger_latency_ms`]'s.
pub fn identify_json(
    r: &IdentifyReport,
    run: &RunHeader,
    unseen: Option<serde_json::Value>,
    latency_ms: Option<f64>,
) -> serde_json::Value {
    let mut v = report_json(r, &run.embedder, &run.masks, run.session, unseen);
    v["spec"] = serde_json::Value::from(run.spec.clone());
    v["seed"] = serde_json::Value::from(run.seed);
    v["trigger_latency_ms"] = serde_json::json!(latency_ms);
    v
}

/// The confidence model fitted on the answers of `r` (L2 1e-2) with the default pick threshold
/// ([`DEFAULT_PICK_THRESHOLD`]); `what` says what it was fitted on.
fn fit_confidence(r: &IdentifyReport, embedder: &str, localized: bool, what: &str) -> Result<ConfidenceModels> {
    use gazepick_core::matching::confidence::{fit_logistic, ConfidenceMode, DEFAULT_PICK_THRESHOLD, FEATURES};
    let (x, right): (Vec<[f64; 6]>, Vec<bool>) =
        r.outcomes.iter().filter_map(|o| o.features.map(|f| (f, o.right()))).unzip();
    let (weights, bias) = fit_logistic(&x, &right, 1e-2)?;
    let model = ConfidenceModel {
        embedder: embedder.into(),
        mode: if localized { ConfidenceMode::Localized } else { ConfidenceMode::Appearance },
        features: FEATURES.iter().map(|f| f.to_string()).collect(),
        weights,
        bias,
        threshold: DEFAULT_PICK_THRESHOLD,
        fitted_on: format!("{what}: {} answers, {} right", right.len(), right.iter().filter(|&&r| r).count()),
    };
    Ok(ConfidenceModels { format: gazepick_core::matching::confidence::FORMAT.into(), models: vec![model] })
}

/// The protocol on `count` scenes of scenes/unseen.toml (those of `shard`), `None` when `count`
/// is 0.
fn unseen_eval(
    count: usize,
    catalog: Option<&std::path::Path>,
    embedder: &dyn gazepick_core::matching::embed::Embedder,
    opts: &IdentifyEvalOptions,
    shard: (usize, usize),
) -> Result<Option<UnseenRun>> {
    if count == 0 {
        return Ok(None);
    }
    let mut u = crate::generate::load_text(gazepick_sim::spec::UNSEEN_SPEC, "scenes/unseen.toml (embedded)", catalog)?;
    let held_out =
        gazepick_sim::spec::SceneSpec::parse(gazepick_sim::spec::DATASET_SPEC, "scenes/dataset.toml")?.dataset.held_out;
    let scenes = run_scenes(u.spec.seed, count, shard);
    let bar = crate::progress(scenes.len() as u64, "unseen scenes");
    let opts = IdentifyEvalOptions { keep_crops: 0, ..opts.clone() };
    let report = identify_eval(&mut u.world, &u.spec, &u.pool, &scenes, embedder, &opts, |_| bar.inc(1))?;
    bar.finish_and_clear();
    let header = UnseenHeader { spec: u.spec.name.clone(), seed: u.spec.seed, scenes: count, held_out };
    Ok(Some(UnseenRun { header, report }))
}

/// The `unseen` object of the JSON report: top-1 over the objects held out of training (and over
/// all) on scenes/unseen.toml.
pub fn unseen_json(h: &UnseenHeader, ru: &IdentifyReport) -> serde_json::Value {
    let (top1, trials) = ru.top1_of(&h.held_out);
    serde_json::json!({
        "spec": h.spec, "seed": h.seed, "scenes": h.scenes, "held_out": h.held_out,
        "trials": trials, "top1": top1, "top1_all_objects": ru.top1(), "trials_all_objects": ru.trials(),
        "top1_localized": ru.top1_localized_of(&h.held_out),
    })
}

/// The JSON report of `eval identify` (docs/FORMATS.md); the caller adds `spec`, `seed` and
/// `trigger_latency_ms`.
fn report_json(
    r: &IdentifyReport,
    embedder: &str,
    masks: &serde_json::Value,
    session: bool,
    unseen: Option<serde_json::Value>,
) -> serde_json::Value {
    let (pair, pair_no_mask) = r.pair_metrics();
    let (coverage, precision) = r.coverage_precision();
    let (p, right) = r.calibration_data();
    let thresholds: Vec<f64> = (0..=20).map(|k| f64::from(k) * 0.05).collect();
    // The look-alike families (the two cereals, milks, jams) are where the matching is hardest.
    let split = |some: bool| {
        let (top1, trials) = r.top1_where(|o| (o.lookalikes > 0) == some);
        serde_json::json!({ "top1": top1, "trials": trials })
    };
    serde_json::json!({
        "spec": null,
        "seed": null,
        "scenes": r.scenes,
        "embedder": embedder,
        "masks": masks,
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
        "top1_shipped": r.rate_right(),
        "session": session,
        "offset_error": r.offset_error(3),
        "coverage": coverage,
        "precision_at_coverage": precision,
        "ece": (!p.is_empty()).then(|| expected_calibration_error(&p, &right, 10)),
        "confidence_answers": p.len(),
        "risk_coverage": risk_coverage(&p, &right, &thresholds),
        "pair": pair,
        "pair_no_mask": pair_no_mask,
        "planned": r.planned,
        "not_visible": r.not_visible,
        "no_trigger": r.no_trigger,
        "no_crop": r.no_crop,
        "off_target_triggers": r.off_target_triggers,
        "seconds": r.seconds,
        "top1_by_lookalikes": { "none_on_table": split(false), "some_on_table": split(true) },
        "top1_unseen": unseen.as_ref().and_then(|u| u["top1"].as_f64()),
        "unseen": unseen,
        "trigger_latency_ms": null,
        "outcomes": r.outcomes,
    })
}

/// One PNG strip per kept trial: glasses crops, then each robot crop masked and plain (the target
/// framed green, the masked pick yellow).
fn write_trial_crops(dir: &std::path::Path, r: &IdentifyReport) -> Result<()> {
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

/// Trials whose crops are kept for the latency measurement.
const LATENCY_TRIALS: usize = 20;

/// Median time from a trigger to its answer with the robot embeddings cached: embed one glasses
/// frame's crop (the trigger frame's; with `--glasses-zoom-px` also the tighter one, cut from the
/// middle of the kept crop) and pick the nearest robot crop. On this thread only (tract runs a
/// model on one thread). `None` when no trial kept its crops.
fn trigger_latency_ms(
    r: &IdentifyReport,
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

/// The text report of `eval identify` from its JSON report `v`.
pub fn print_identify(v: &serde_json::Value, spec_file: &str, adapter: &str) {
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
            "top-1 with the glasses localised: {t:.3}; {:.3} of trials localised (median image-space error {:.1} px), median {:.1} ms per trigger",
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
    println!(
        "the robot picks (acts without asking) in {:.3} of trials, and {:.3} of those picks are right; expected calibration error of the probability {:.3} over {} answers",
        f("coverage"),
        f("precision_at_coverage"),
        f("ece"),
        n("confidence_answers")
    );
    let oe = &v["offset_error"];
    if !oe["trials"].is_null() && oe["trials"].as_u64() != Some(0) {
        println!(
            "learned gaze offset after {} or more sure picks: median error {:.2} deg against the simulated offset's {:.2} deg ({:.2} of it), over {} trials",
            oe["after_picks"], oe["median_error_deg"].as_f64().unwrap_or(f64::NAN),
            oe["median_offset_deg"].as_f64().unwrap_or(f64::NAN), oe["median_ratio"].as_f64().unwrap_or(f64::NAN), oe["trials"]
        );
    }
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
