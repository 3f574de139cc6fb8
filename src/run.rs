//! `gazepick run LOG.mcap`: the whole method on one log. The robot side (depth -> superquadrics ->
//! masked crops -> embeddings) and the glasses side (gaze -> dwell trigger -> crops around the
//! gaze -> embeddings) meet in a [`Session`], in log time: a robot estimate counts as ready at its
//! frame's stamp plus the time it took (or a fixed `--robot-latency-ms`: the same answers on any
//! machine) plus `--robot-delay-ms`, a trigger at the gaze sample that fired it, so whichever
//! comes first waits for the other, as on the robot.
//!
//! Exit codes: 0 at least one trigger answered (sure or unsure); 3 the log was read but no trigger
//! fired or none had a usable glasses crop; 4 triggers fired but the robot saw no object on the
//! table; 1 any error (unreadable or corrupt log, a topic missing); 2 bad arguments.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use gazepick_core::glasses::crop::GlassesCropOptions;
use gazepick_core::glasses::localize::LocateOptions;
use gazepick_core::glasses::snap::SnapOptions;
use gazepick_core::glasses::trigger::DwellOptions;
use gazepick_core::io::log::{GlassesLog, GlassesOptions, LogOptions};
use gazepick_core::io::messages::open_log;
use gazepick_core::matching::choice::{ChosenEmbedder, EmbedderKind};
use gazepick_core::matching::identify::{Fusion, IdentifyOptions, Unsure};
use gazepick_core::matching::onnx::{ModelCard, OnnxEmbedder};
use gazepick_core::pipeline::{run_stream, RunOptions, RunSink};
pub use gazepick_core::pipeline::{AnswerRecord, Run, RunReport};
use gazepick_core::robot::project::MaskOptions;
use gazepick_core::session::{Action, CropVariant, Outcome};

/// Which masks the robot crops get.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MaskArg {
    /// Ours: superquadric silhouettes checked against the measured depth.
    Depth,
    /// The paper's: silhouettes minus the closer objects' silhouettes.
    Projection,
    /// No masks: the direct crop of the superquadric's box.
    None,
}

/// How crops are matched (shared by `run` and `eval identify`).
#[derive(Debug, Clone, clap::Args)]
pub struct MatchArgs {
    /// Crop embedder: `onnx` (the Siamese network: the committed model, or `--model`),
    /// `colour-texture` (the classical baseline, no training) or `fused` (both: the network's
    /// distance plus `--fuse-weight` times the baseline's).
    #[arg(long, default_value = "onnx")]
    pub embedder: String,
    /// Weight of the colour-texture distance in `--embedder fused` (the network's is 1).
    #[arg(long, default_value_t = 0.5)]
    pub fuse_weight: f32,
    /// ONNX model for `--embedder onnx` (its card `STEM.json` beside it); default: the committed
    /// models/siamese-mobilenetv2.onnx, built into the binary.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Robot crop masks (`eval identify` reports masked and unmasked crops either way; this picks
    /// the mask rule).
    #[arg(long, value_enum, default_value_t = MaskArg::Depth)]
    pub masks: MaskArg,
    /// Dwell before the trigger fires, ms.
    #[arg(long, default_value_t = DwellOptions::default().dwell_ms)]
    pub dwell_ms: f64,
    /// Fixation frames before the trigger frame to crop as well.
    #[arg(long, default_value_t = GlassesCropOptions::default().frames_before)]
    pub frames_before: usize,
    /// Frames after the trigger to crop as well (waits for them).
    #[arg(long, default_value_t = GlassesCropOptions::default().frames_after)]
    pub frames_after: usize,
    /// Side of the glasses crop around the gaze, px.
    #[arg(long, default_value_t = GlassesCropOptions::default().side_px)]
    pub glasses_crop_px: u32,
    /// Side of a second, tighter glasses crop around the same gaze point, px (0: none); both are
    /// embedded and their distances averaged.
    #[arg(long, default_value_t = GlassesCropOptions::default().zoom_px)]
    pub glasses_zoom_px: u32,
    /// Gaze snapping: a gaze on the table within this of an object blob (the robot's table-colour
    /// model tells table from not-table in the glasses image) is moved onto it, px (0: off).
    #[arg(long, default_value_t = SnapOptions::default().radius_px)]
    pub snap_px: u32,
    /// Do not localise the glasses: match by appearance alone. By default each trigger localises
    /// them against the robot's objects (object blobs of the glasses frame matched to the robot's
    /// objects, gravity from the glasses' orientation on /tf; skipped where a log has no such
    /// pose) and adds how far the gaze is from each object's visible part to its appearance
    /// distance; `eval identify` reports `top1_localized` beside the appearance-only figures.
    #[arg(long)]
    pub no_localize: bool,
    /// Localise the glasses (the default since 2026-12-22; kept so that older command lines run).
    #[arg(long, hide = true, conflicts_with = "no_localize")]
    pub localize: bool,
    /// Weight of that geometric term (an object 30 px or more from the gaze pays this much).
    #[arg(long, default_value_t = LocateOptions::default().weight)]
    pub geo_weight: f32,
    /// Localising, take the best pose by appearance agreement alone instead of choosing
    /// among the best three by how their objects' outlines cover the frame (before 2026-12-17).
    #[arg(long)]
    pub no_silhouette: bool,
    /// Localising, also report this many of the pose search's best hypotheses, each with
    /// how its objects' outlines cover the frame (diagnostics: `localized.alternatives`).
    #[arg(long, default_value_t = LocateOptions::default().alternatives)]
    pub alternatives: usize,
    /// Localise in the fixation's last frame this long before the dwell
    /// completes, ms (0: the trigger's frame): its blobs are found and embedded while the dwell
    /// runs.
    #[arg(long, default_value_t = LocateOptions::default().frame_lead_ms, value_parser = lead_ms)]
    pub frame_lead_ms: f64,
    /// Do not work on a fixation's frames (decode, crops, blobs) before its trigger fires: the
    /// same answers, all the work after the trigger (for comparison).
    #[arg(long)]
    pub no_prepare: bool,
    /// Split clusters of objects standing on each other at their support surface, as
    /// `estimate --split-stacks` (off by default: docs/BENCHMARKS.md, "Stacks").
    #[arg(long)]
    pub split_stacks: bool,
    /// Unsure above this squared embedding distance (default: the embedder's).
    #[arg(long)]
    pub max_distance: Option<f32>,
    /// Unsure below this relative margin between the best two (default 0.05).
    #[arg(long)]
    pub min_margin: Option<f32>,
    /// Fuse the glasses crops by the best frame instead of the mean distance.
    #[arg(long)]
    pub fuse_min: bool,
    /// Test-time mirroring: embed every crop (robot and glasses) as it is and mirrored left to
    /// right and average the two (twice the network's work per crop).
    #[arg(long)]
    pub mirror: bool,
    /// Pick (act on the answer) when its calibrated probability of being right is at least this;
    /// ask otherwise. Default: the threshold of the committed confidence model
    /// (models/confidence.json), chosen on tuning seeds.
    #[arg(long)]
    pub pick_threshold: Option<f64>,
    /// Do not learn the wearer's gaze offset from the sure picks (by default it is learned when
    /// the glasses are localised, and taken out of later triggers' gaze).
    #[arg(long)]
    pub no_offset_learning: bool,
}

impl MatchArgs {
    /// The embedder named by `--embedder` (and `--model`, `--fuse-weight`, `--mirror`), chosen by
    /// the core's rules (the page's too).
    pub fn embedder(&self) -> Result<ChosenEmbedder> {
        let kind = EmbedderKind::parse(&self.embedder).with_context(|| format!("--embedder {:?}", self.embedder))?;
        let network = if kind.needs_network() {
            Some(self.network()?)
        } else if let Some(m) = &self.model {
            bail!("--model {}: only with --embedder onnx or fused", m.display());
        } else {
            None
        };
        ChosenEmbedder::new(kind, network, self.fuse_weight, self.mirror)
            .with_context(|| format!("--embedder {kind} --fuse-weight {}", self.fuse_weight))
    }
    /// The network: `--model`, or the committed one.
    fn network(&self) -> Result<OnnxEmbedder> {
        match &self.model {
            Some(path) => OnnxEmbedder::open(path).with_context(|| format!("loading --model {}", path.display())),
            None => committed_model(),
        }
    }
    /// Mask options.
    pub fn mask_options(&self) -> MaskOptions {
        match self.masks {
            MaskArg::Depth | MaskArg::None => MaskOptions::default(),
            MaskArg::Projection => MaskOptions::paper(),
        }
    }
    /// Which robot crop the session embeds.
    pub fn variant(&self) -> CropVariant {
        if self.masks == MaskArg::None {
            CropVariant::Plain
        } else {
            CropVariant::Masked
        }
    }
    /// Trigger options.
    pub fn dwell_options(&self) -> DwellOptions {
        DwellOptions { dwell_ms: self.dwell_ms, ..DwellOptions::default() }
    }
    /// Glasses crop options.
    pub fn crop_options(&self) -> GlassesCropOptions {
        GlassesCropOptions {
            side_px: self.glasses_crop_px,
            zoom_px: self.glasses_zoom_px,
            snap: SnapOptions { radius_px: self.snap_px, ..SnapOptions::default() },
            frames_before: self.frames_before,
            frames_after: self.frames_after,
            ..GlassesCropOptions::default()
        }
    }
    /// Localisation options (`--geo-weight` ...), `None` with `--no-localize`.
    pub fn locate_options(&self) -> Option<LocateOptions> {
        (!self.no_localize).then(|| LocateOptions {
            weight: self.geo_weight,
            alternatives: self.alternatives,
            frame_lead_ms: self.frame_lead_ms,
            silhouette: if self.no_silhouette { None } else { LocateOptions::default().silhouette },
            ..LocateOptions::default()
        })
    }
    /// The pipeline's options these arguments and the embedder `chosen` set (the rest default):
    /// what `gazepick run` and `gazepick eval identify` both run with.
    pub fn run_options(&self, chosen: &ChosenEmbedder) -> RunOptions {
        RunOptions {
            masks: self.mask_options(),
            variant: self.variant(),
            dwell: self.dwell_options(),
            crops: self.crop_options(),
            identify: self.identify_options(chosen),
            glasses_background: chosen.glasses_background,
            localize: self.locate_options(),
            pick_threshold: self.pick_threshold,
            gaze_offset: if self.no_offset_learning { None } else { RunOptions::default().gaze_offset },
            prepare_frames: !self.no_prepare,
            estimate: {
                let mut e = gazepick_core::robot::estimate::EstimateOptions::default();
                e.stacks.enabled = self.split_stacks;
                e
            },
            ..RunOptions::default()
        }
    }
    /// Identification options (`--max-distance` defaults to the embedder's).
    pub fn identify_options(&self, chosen: &ChosenEmbedder) -> IdentifyOptions {
        let d = IdentifyOptions::default();
        IdentifyOptions {
            max_distance: self.max_distance.unwrap_or(chosen.max_distance),
            min_margin: self.min_margin.unwrap_or(d.min_margin),
            fusion: if self.fuse_min { Fusion::Min } else { Fusion::Mean },
        }
    }
}

/// `--frame-lead-ms`: a finite duration in [0, 60000] ms.
fn lead_ms(text: &str) -> std::result::Result<f64, String> {
    let v: f64 = text.parse().map_err(|e| format!("{text:?} is not a number: {e}"))?;
    if (0.0..=60_000.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{text} ms is not in [0, 60000]"))
    }
}

/// The committed Siamese model (models/), built into the binary so that it runs from anywhere.
const MODEL_ONNX: &[u8] = include_bytes!("../models/siamese-mobilenetv2.onnx");
const MODEL_CARD: &str = include_str!("../models/siamese-mobilenetv2.json");

/// The committed model.
pub fn committed_model() -> Result<OnnxEmbedder> {
    let card = ModelCard::from_json(MODEL_CARD, "models/siamese-mobilenetv2.json (built in)")?;
    Ok(OnnxEmbedder::from_bytes(MODEL_ONNX, card, "models/siamese-mobilenetv2.onnx (built in)")?)
}

/// `gazepick run` arguments.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// The log with the robot's depth + RGB (+ camera info, TF) and the glasses' scene images,
    /// camera info and gaze: MCAP, a ROS 1 .bag, or a rosbag2 .db3 / folder.
    pub log: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Write the input log plus the results (boxes, masks, superquadrics, the chosen object) as
    /// Foxglove annotations to this MCAP file.
    #[arg(long)]
    pub annotate: Option<PathBuf>,
    /// Take the glasses side from a recording folder instead of the log: a Pupil Cloud export
    /// (gaze.csv, world_timestamps.csv, scene_camera.json) or a native Neon / Invisible folder,
    /// with its scene video as frames/*.png|jpg (docs/FORMATS.md: ffmpeg command).
    #[arg(long)]
    pub glasses: Option<PathBuf>,
    /// With --glasses: added to the recording's stamps to put them on the log's clock, ms.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub glasses_offset_ms: f64,
    #[command(flatten)]
    pub pipeline: PipelineArgs,
}

/// What `run` and `live` share: topics, frames, the robot side's pacing, the matching.
#[derive(Debug, clap::Args)]
pub struct PipelineArgs {
    /// Robot depth topic (default: Tiago's, else the first depth topic).
    #[arg(long)]
    pub depth_topic: Option<String>,
    /// Robot RGB topic (default: /xtion/rgb/image_raw, else the first non-glasses colour topic).
    #[arg(long)]
    pub rgb_topic: Option<String>,
    /// Frame the superquadrics are reported in.
    #[arg(long, default_value = "base_link")]
    pub base_frame: String,
    /// Glasses scene image topic (default: /glasses/scene/image).
    #[arg(long)]
    pub glasses_topic: Option<String>,
    /// Gaze topic (default: the first gaze topic).
    #[arg(long)]
    pub gaze_topic: Option<String>,
    /// Estimate a robot frame at most this often, s of log time.
    #[arg(long, default_value_t = RunOptions::default().robot_period_s)]
    pub robot_period_s: f64,
    /// Run the fixation detector in scene-camera pixels even when the log has the glasses' pose
    /// on /tf (by default the head motion is compensated with it).
    #[arg(long)]
    pub no_head_compensation: bool,
    /// Extra delay before a robot estimate counts as ready, ms of log time (e.g. to replay a slow
    /// robot: with a large value the triggers come first and wait).
    #[arg(long, default_value_t = RunOptions::default().robot_delay_ms)]
    pub robot_delay_ms: f64,
    /// Count each robot estimate as taking this long, ms of log time, instead of the time it
    /// took here: replays give the same answers on any machine and under any load.
    #[arg(long)]
    pub robot_latency_ms: Option<f64>,
    /// Fuse the robot frames estimated (one per --robot-period-s), the newest N, each through its
    /// own TF: a robot that moves refines what it saw, and answers use the refined objects. 1:
    /// each frame alone.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=gazepick_core::pipeline::MAX_VIEWS as i64))]
    pub views: u16,
    #[command(flatten)]
    pub matching: MatchArgs,
}

impl PipelineArgs {
    /// The run options these flags give with embedder `chosen`.
    pub fn run_options(&self, chosen: &ChosenEmbedder) -> RunOptions {
        RunOptions {
            log: LogOptions {
                depth_topic: self.depth_topic.clone(),
                rgb_topic: self.rgb_topic.clone(),
                base_frame: self.base_frame.clone(),
                ..Default::default()
            },
            glasses: GlassesOptions {
                image_topic: self.glasses_topic.clone(),
                gaze_topic: self.gaze_topic.clone(),
                ..Default::default()
            },
            robot_period_s: self.robot_period_s,
            robot_delay_ms: self.robot_delay_ms,
            robot_latency_ms: self.robot_latency_ms,
            head_compensation: !self.no_head_compensation,
            views: usize::from(self.views),
            ..self.matching.run_options(chosen)
        }
    }
}

/// The glasses side from a recording folder (Pupil Cloud export or native), frames read lazily,
/// and a warning when its stored gaze offset is missing, malformed or absurd.
fn glasses_from_dir(dir: &std::path::Path, offset_ms: f64) -> Result<(GlassesLog, Option<String>)> {
    if !offset_ms.is_finite() || offset_ms.abs() > 1e12 {
        bail!("--glasses-offset-ms {offset_ms}: not a usable offset");
    }
    let r = gazepick_core::io::pupil::read_recording_dir(dir).with_context(|| format!("reading {}", dir.display()))?;
    let (rec, kind) = (r.recording, r.kind);
    let stored = r.info.as_ref().map_or(Ok(None), |i| i.gaze_offset_px());
    let rec = rec.shifted((offset_ms * 1e6).round() as i64);
    let camera = rec.camera.with_context(|| {
        format!("{}: no scene camera (scene_camera.json or calibration.bin) in the {kind}", dir.display())
    })?;
    let paths =
        gazepick_core::io::pupil::frame_paths(dir).with_context(|| format!("listing {}/frames", dir.display()))?;
    if paths.is_empty() {
        bail!(
            "{}: no frames/ folder of scene images; extract the scene video with ffmpeg (docs/FORMATS.md)",
            dir.display()
        );
    }
    if paths.len() != rec.world_stamps_ns.len() {
        bail!(
            "{}: {} scene frames in frames/ but {} world timestamps: the k-th frame file must be the k-th timestamp",
            dir.display(),
            paths.len(),
            rec.world_stamps_ns.len()
        );
    }
    let frames =
        rec.world_stamps_ns.iter().zip(paths).map(|(&t, p)| gazepick_core::io::log::GlassesFrame::file(t, p)).collect();
    // Already applied to the recorded gaze by the Companion app: checked and reported, no prior.
    let warning = gazepick_core::glasses::calibration::stored_offset_deg(stored, &camera)
        .err()
        .map(|w| format!("{}: {w}", dir.display()));
    let log = GlassesLog {
        image_topic: format!("{}/frames", dir.display()),
        gaze_topic: format!("{} ({kind})", dir.display()),
        frame_id: String::new(),
        camera,
        frames,
        gaze: rec.gaze,
    };
    Ok((log, warning))
}

/// Run the method on a log, read once as a stream (no printing); `sink` sees the run as it goes.
pub fn process(args: &RunArgs, sink: &mut dyn RunSink) -> Result<Run> {
    let input = args.log.display().to_string();
    let source = open_log(&args.log)?;
    let chosen = args.pipeline.matching.embedder()?;
    let opts = args.pipeline.run_options(&chosen);
    let glasses = args.glasses.as_ref().map(|dir| glasses_from_dir(dir, args.glasses_offset_ms)).transpose()?;
    let (glasses, warning) = glasses.map_or((None, None), |(g, w)| (Some(g), w));
    let start = Instant::now();
    let clock = || start.elapsed().as_secs_f64() * 1e3;
    let mut run = run_stream(source, &input, glasses, chosen.embedder.as_ref(), &opts, &clock, sink)?;
    run.report.warnings.extend(warning);
    Ok(run)
}

/// One answer in words (stamps from `t0`).
pub fn describe(a: &AnswerRecord, frame: &str, t0: i64) -> String {
    let t = &a.answer.trigger;
    let head = format!(
        "trigger {} at {:.3} s (gaze {:.0}, {:.0} px, {} crops):",
        t.id,
        (t.stamp_ns - t0) as f64 * 1e-9,
        t.x_px,
        t.y_px,
        a.answer.glasses_crops
    );
    let p = a.answer.probability.map_or(String::new(), |p| format!(" (p right {p:.2})"));
    let action = match &a.answer.action {
        Action::Pick { id } => format!("-> pick object {id}{p}"),
        Action::Ask { candidates } => {
            let ids: Vec<String> = candidates.iter().map(|c| format!("object {c}")).collect();
            format!("-> ask: {}?{p}", ids.join(" or "))
        }
        Action::Nothing => "-> nothing to pick".into(),
    };
    let offset = a.answer.gaze_offset.filter(|o| o.picks > 0).map_or(String::new(), |o| {
        format!("; gaze offset {:+.1}, {:+.1} deg taken out (from {} picks)", o.offset_deg[0], o.offset_deg[1], o.picks)
    });
    let latency = format!(
        "{action}{offset}; latency {:.1} ms compute + {:.1} ms waiting ({:.1} ms worked ahead)",
        a.compute_ms, a.waited_ms, a.prepared_ms
    );
    match &a.answer.outcome {
        Outcome::NoObjects => format!("{head} the robot sees no object on the table; {latency}"),
        Outcome::Identified(id) => {
            let runner = id
                .ranking
                .get(1)
                .map_or(String::new(), |r| format!(", runner-up object {} at {:.3}", r.id, r.distance));
            match (&a.answer.object, &id.unsure) {
                (Some(o), None) => {
                    let sq = &o.superquadric;
                    let c = sq.center_m;
                    format!(
                        "{head} object {} at ({:.3}, {:.3}, {:.3}) m in {frame}, yaw {:.1} deg, size {:.3} x {:.3} x {:.3} m, shape {:.2} {:.2}; distance {:.3}{runner}, confidence {:.2}; {latency}",
                        o.id,
                        c.x,
                        c.y,
                        c.z,
                        o.yaw_rad.to_degrees(),
                        sq.size_m[0],
                        sq.size_m[1],
                        sq.size_m[2],
                        sq.shape[0],
                        sq.shape[1],
                        id.best.distance,
                        id.confidence
                    )
                }
                (_, why) => {
                    let why = match why {
                        Some(Unsure::TooClose { margin }) => {
                            format!("the best two are within {:.1} % of each other", 100.0 * margin)
                        }
                        Some(Unsure::TooFar { distance }) => format!("even the best is far, {distance:.3}"),
                        None => "no crop for the chosen object".to_string(),
                    };
                    format!(
                        "{head} unsure: {why}; best object {} at {:.3}{runner}, confidence {:.2}; {latency}",
                        id.best.id, id.best.distance, id.confidence
                    )
                }
            }
        }
    }
}

/// `gazepick run`: prints the answers; returns the exit code.
pub fn run(args: &RunArgs) -> Result<i32> {
    // Before any work: the annotated copy must not replace the log (or a folder, a device).
    if let Some(out) = &args.annotate {
        let inputs: Vec<&std::path::Path> =
            std::iter::once(args.log.as_path()).chain(args.glasses.as_deref()).collect();
        crate::output::check_output(out, &inputs).context("--annotate")?;
    }
    let Run { report, glasses_camera, first_gaze_ns } = match &args.annotate {
        Some(out) => annotated(args, out)?,
        None => process(args, &mut ())?,
    };
    for w in &report.warnings {
        eprintln!("warning: {w}");
    }
    let code = exit_code(&report);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        let t0 = first_gaze_ns.unwrap_or(0);
        for e in &report.estimates {
            let fused = if e.views > 1 { format!(" (fused from {} views)", e.views) } else { String::new() };
            println!(
                "robot frame at {:.3} s: {} objects{fused}, {} crops; estimate {:.1} ms, masks {:.1} ms, embeddings {:.1} ms",
                (e.stamp_ns - t0) as f64 * 1e-9,
                e.objects.len(),
                e.crops,
                e.estimate_ms,
                e.masks_ms,
                e.embed_ms
            );
        }
        let frame = report.estimates.first().map_or(args.pipeline.base_frame.as_str(), |e| e.frame.as_str());
        for a in &report.answers {
            println!("{}", describe(a, frame, t0));
        }
        for s in &report.skipped {
            println!(
                "trigger {} at {:.3} s: no answer: {}",
                s.trigger.id,
                (s.trigger.stamp_ns - t0) as f64 * 1e-9,
                s.reason
            );
        }
    }
    match code {
        3 => {
            let g = report.gaze;
            let why = if report.skipped.is_empty() {
                format!("no fixation lasted {} ms", args.pipeline.matching.dwell_ms)
            } else {
                format!("{} triggers had no usable glasses crop", report.skipped.len())
            };
            eprintln!(
                "{}: no trigger answered: {} gaze samples on {}, {} worn, {} inside the {}x{} scene image; {why}",
                report.log,
                g.samples,
                report.gaze_topic,
                g.worn,
                g.inside,
                glasses_camera.width_px,
                glasses_camera.height_px,
            );
        }
        4 => eprintln!("{}: the robot sees no object on the table", report.log),
        _ => {}
    }
    Ok(code)
}

/// The run with its annotated copy written to `out` while the log is read: through a temporary
/// file renamed when both are done, removed when either fails (the run's own error is returned).
fn annotated(args: &RunArgs, out: &std::path::Path) -> Result<Run> {
    let mut run = None;
    let mut failed = None;
    crate::output::write_atomic(out, |file| {
        let mut sink = crate::annotate::Annotator::new(file)?;
        match process(args, &mut sink) {
            Ok(r) => run = Some(r),
            Err(e) => {
                failed = Some(e);
                anyhow::bail!("the run failed");
            }
        }
        sink.finish()
    })
    .map_err(|e| match failed.take() {
        Some(run_error) => run_error,
        None => e.context(format!("writing annotations to {}", out.display())),
    })?;
    run.context("the run gave no result")
}

/// The exit code of a report: 0 answered, 3 no trigger answered, 4 no object on the table.
pub fn exit_code(r: &RunReport) -> i32 {
    if r.answers.is_empty() {
        3
    } else if r.answers.iter().all(|a| a.answer.outcome == Outcome::NoObjects) {
        4
    } else {
        0
    }
}
