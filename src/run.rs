//! `gazepick run LOG.mcap`: the whole method on one log. The robot side (depth -> superquadrics ->
//! masked crops -> embeddings) and the glasses side (gaze -> dwell trigger -> crops around the
//! gaze -> embeddings) meet in a [`Session`], in log time: a robot estimate counts as ready at its
//! frame's stamp plus the time it took (plus `--robot-delay-ms`), a trigger at the gaze sample
//! that fired it, so whichever comes first waits for the other, as on the robot.
//!
//! Exit codes: 0 at least one trigger answered (sure or unsure); 3 the log was read but no trigger
//! fired or none had a usable glasses crop; 4 triggers fired but the robot saw no object on the
//! table; 1 any error (unreadable or corrupt log, a topic missing); 2 bad arguments.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use gazepick_core::cloud::cloud_from_depth;
use gazepick_core::embed::{ColourTexture, Embedder};
use gazepick_core::estimate::{EstimateOptions, SceneEstimate};
use gazepick_core::identify::{Fusion, IdentifyOptions, Unsure};
use gazepick_core::log::{read_glasses_log, read_robot_log, GlassesLog, GlassesOptions, LogOptions};
use gazepick_core::onnx::{ModelCard, OnnxEmbedder};
use gazepick_core::project::{
    depth_in_camera, depth_in_same_camera, estimate_masks, robot_crops, table_colour_model, MaskOptions, ObjectMask,
    RgbImage,
};
use gazepick_core::session::{Answer, CropVariant, Outcome, Session};
use gazepick_core::trigger::{
    gaze_at_frame, glasses_crop, trigger_frames, DwellOptions, DwellTrigger, GlassesCrop, GlassesCropOptions,
    IntentTrigger, TriggerEvent,
};
use glam::DAffine3;
use serde::Serialize;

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
    /// Crop embedder: `onnx` (the Siamese network: the committed model, or `--model`) or
    /// `colour-texture` (the classical baseline, no training).
    #[arg(long, default_value = "onnx")]
    pub embedder: String,
    /// ONNX model for `--embedder onnx` (its card `STEM.json` beside it); default: the committed
    /// models/siamese-mobilenetv2.onnx, built into the binary.
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Robot crop masks (`eval identify` reports masked and unmasked crops either way; this picks
    /// the mask rule).
    #[arg(long, value_enum, default_value_t = MaskArg::Depth)]
    pub masks: MaskArg,
    /// Dwell before the trigger fires, ms.
    #[arg(long, default_value_t = 350.0)]
    pub dwell_ms: f64,
    /// Fixation frames before the trigger frame to crop as well.
    #[arg(long, default_value_t = 2)]
    pub frames_before: usize,
    /// Frames after the trigger to crop as well (waits for them).
    #[arg(long, default_value_t = 0)]
    pub frames_after: usize,
    /// Side of the glasses crop around the gaze, px.
    #[arg(long, default_value_t = 192)]
    pub glasses_crop_px: u32,
    /// Unsure above this squared embedding distance (default: the embedder's).
    #[arg(long)]
    pub max_distance: Option<f32>,
    /// Unsure below this relative margin between the best two (default 0.05).
    #[arg(long)]
    pub min_margin: Option<f32>,
    /// Fuse the glasses crops by the best frame instead of the mean distance.
    #[arg(long)]
    pub fuse_min: bool,
}

impl MatchArgs {
    /// The embedder named by `--embedder` (and `--model`).
    pub fn embedder(&self) -> Result<Chosen> {
        match self.embedder.as_str() {
            "colour-texture" | "color-texture" => {
                if let Some(m) = &self.model {
                    bail!("--model {}: only with --embedder onnx", m.display());
                }
                Ok(Chosen {
                    embedder: Box::new(ColourTexture::default()),
                    max_distance: IdentifyOptions::default().max_distance,
                    glasses_background: true,
                })
            }
            "onnx" | "siamese" => {
                let e = match &self.model {
                    Some(path) => {
                        OnnxEmbedder::open(path).with_context(|| format!("loading --model {}", path.display()))?
                    }
                    None => committed_model()?,
                };
                Ok(Chosen { max_distance: e.card().threshold, embedder: Box::new(e), glasses_background: false })
            }
            other => bail!("--embedder {other:?}: unknown (known: onnx, colour-texture)"),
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
            frames_before: self.frames_before,
            frames_after: self.frames_after,
            ..GlassesCropOptions::default()
        }
    }
    /// Identification options (`--max-distance` defaults to the embedder's).
    pub fn identify_options(&self, chosen: &Chosen) -> IdentifyOptions {
        let d = IdentifyOptions::default();
        IdentifyOptions {
            max_distance: self.max_distance.unwrap_or(chosen.max_distance),
            min_margin: self.min_margin.unwrap_or(d.min_margin),
            fusion: if self.fuse_min { Fusion::Min } else { Fusion::Mean },
        }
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

/// An embedder with what goes with it.
pub struct Chosen {
    /// The embedder.
    pub embedder: Box<dyn Embedder + Sync>,
    /// Its default unsure distance (the network's: its card's best-F1 threshold).
    pub max_distance: f32,
    /// Whether glasses crops get the table colour model's mask (the network sees them whole).
    pub glasses_background: bool,
}

/// `gazepick run` arguments.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// MCAP log with the robot's depth + RGB (+ camera info, TF) and the glasses' scene images,
    /// camera info and gaze.
    pub log: PathBuf,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Write the input log plus the results (boxes, masks, superquadrics, the chosen object) as
    /// Foxglove annotations to this MCAP file.
    #[arg(long)]
    pub annotate: Option<PathBuf>,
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
    /// Take the glasses side from a recording folder instead of the log: a Pupil Cloud export
    /// (gaze.csv, world_timestamps.csv, scene_camera.json) or a native Neon / Invisible folder,
    /// with its scene video as frames/*.png|jpg (docs/FORMATS.md: ffmpeg command).
    #[arg(long)]
    pub glasses: Option<PathBuf>,
    /// With --glasses: added to the recording's stamps to put them on the log's clock, ms.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub glasses_offset_ms: f64,
    /// Estimate a robot frame at most this often, s of log time.
    #[arg(long, default_value_t = 2.0)]
    pub robot_period_s: f64,
    /// Run the fixation detector in scene-camera pixels even when the log has the glasses' pose
    /// on /tf (by default the head motion is compensated with it).
    #[arg(long)]
    pub no_head_compensation: bool,
    /// Extra delay before a robot estimate counts as ready, ms of log time (e.g. to replay a slow
    /// robot: with a large value the triggers come first and wait).
    #[arg(long, default_value_t = 0.0)]
    pub robot_delay_ms: f64,
    #[command(flatten)]
    pub matching: MatchArgs,
}

/// One robot estimate of the run.
#[derive(Debug, Clone, Serialize)]
pub struct EstimateRecord {
    /// Robot frame stamp, ns.
    pub stamp_ns: i64,
    /// When it counted as ready (log time), ns.
    pub ready_ns: i64,
    /// Objects found: id, superquadric (shape and pose in `frame`), yaw, fit residual.
    pub objects: Vec<gazepick_core::estimate::ObjectEstimate>,
    /// Objects with a crop (visible in the image).
    pub crops: usize,
    /// Depth to superquadrics, ms.
    pub estimate_ms: f64,
    /// Superquadric masks and crops, ms.
    pub masks_ms: f64,
    /// Robot crop embeddings (once per estimate), ms.
    pub embed_ms: f64,
    /// Frame the superquadrics are in.
    pub frame: String,
    /// The robot camera's (optical) frame.
    pub camera_frame: String,
    /// The masks (boxes, pixel counts).
    pub masks: Vec<ObjectMask>,
    #[serde(skip)]
    pub estimate: Option<SceneEstimate>,
    #[serde(skip)]
    pub camera: Option<gazepick_core::camera::CameraModel>,
    #[serde(skip)]
    pub background: Option<gazepick_core::embed::TableColourModel>,
}

/// One answered trigger.
#[derive(Debug, Clone, Serialize)]
pub struct AnswerRecord {
    /// The session's answer.
    #[serde(flatten)]
    pub answer: Answer,
    /// The glasses crops (stamp, gaze, box).
    pub crops: Vec<CropRecord>,
    /// Wall time of the glasses side (decode, crop, embed, identify), ms.
    pub compute_ms: f64,
    /// Log time the trigger waited for frames after it or for the robot estimate, ms.
    pub waited_ms: f64,
}

/// Where a glasses crop was cut.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct CropRecord {
    /// Frame stamp, ns.
    pub stamp_ns: i64,
    /// Gaze, px.
    pub gaze_px: [f32; 2],
    /// Box `[u0, v0, u1, v1)`.
    pub box_px: [u32; 4],
}

/// A trigger that could not be answered.
#[derive(Debug, Clone, Serialize)]
pub struct SkippedTrigger {
    /// The trigger.
    pub trigger: TriggerEvent,
    /// Why.
    pub reason: String,
}

/// Everything `run` found.
#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    /// The log.
    pub log: String,
    /// Robot estimates.
    pub estimates: Vec<EstimateRecord>,
    /// Glasses topics.
    pub glasses_topic: String,
    /// Gaze topic.
    pub gaze_topic: String,
    /// Scene frames.
    pub glasses_frames: usize,
    /// What the trigger saw.
    pub gaze: gazepick_core::trigger::GazeStats,
    /// Gaze samples the trigger got the glasses' orientation for (head-motion compensation, from
    /// the scene camera's pose on /tf).
    pub head_oriented_samples: u64,
    /// Embedder.
    pub embedder: String,
    /// Answers in the order given.
    pub answers: Vec<AnswerRecord>,
    /// Triggers without an answer.
    pub skipped: Vec<SkippedTrigger>,
}

fn robot_estimates(
    bytes: &[u8],
    args: &RunArgs,
) -> Result<(Vec<EstimateRecord>, Vec<RgbImage>, gazepick_core::log::TfBuffer)> {
    let input = args.log.display();
    if !(args.robot_period_s.is_finite() && args.robot_period_s >= 0.0) {
        bail!("--robot-period-s {}: must be a number >= 0", args.robot_period_s);
    }
    if !(args.robot_delay_ms.is_finite() && args.robot_delay_ms >= 0.0) {
        bail!("--robot-delay-ms {}: must be a number >= 0", args.robot_delay_ms);
    }
    let opts = LogOptions {
        depth_topic: args.depth_topic.clone(),
        rgb_topic: args.rgb_topic.clone(),
        base_frame: args.base_frame.clone(),
        ..Default::default()
    };
    let log = read_robot_log(bytes, &opts).with_context(|| format!("reading the robot side of {input}"))?;
    let mask_opts = args.matching.mask_options();
    let estimate_opts = EstimateOptions::default();
    let (mut out, mut images) = (Vec::new(), Vec::new());
    let mut last: Option<i64> = None;
    for f in &log.frames {
        if last.is_some_and(|l| ((f.stamp_ns - l) as f64) < args.robot_period_s * 1e9) {
            continue;
        }
        last = Some(f.stamp_ns);
        let rgb = f.rgb.as_ref().with_context(|| {
            format!(
                "{input}: no robot colour image to pair with the depth on {} at {} ns: crops need colour",
                f.topic, f.stamp_ns
            )
        })?;
        let (base_from_camera, frame) = match f.base_from_camera {
            Some(t) => (t, args.base_frame.clone()),
            None => {
                eprintln!(
                    "warning: {input}: no TF from {:?} to {:?} at {} ns; superquadrics are reported in the camera frame",
                    f.frame_id, args.base_frame, f.stamp_ns
                );
                (DAffine3::IDENTITY, f.frame_id.clone())
            }
        };
        let t0 = Instant::now();
        let cloud = cloud_from_depth(&f.depth, &f.camera, &base_from_camera)
            .with_context(|| format!("{input}: depth at {} ns on {}", f.stamp_ns, f.topic))?;
        let est = crate::timed_estimate(&cloud, &estimate_opts)
            .with_context(|| format!("{input}: estimating the robot frame at {} ns on {}", f.stamp_ns, f.topic))?;
        let t1 = Instant::now();
        let (rgb_camera, base_from_rgb) = rgb_camera(f, rgb, &base_from_camera, &input.to_string())?;
        let camera_from_input = base_from_rgb.inverse();
        // Registered (the colour image is the depth camera's): pixel for pixel, no reprojection.
        let registered = rgb_camera == f.camera && base_from_rgb == base_from_camera;
        let depth = if registered {
            depth_in_same_camera(&est, &cloud, &rgb_camera)?
        } else {
            depth_in_camera(&est, &cloud, &rgb_camera, &camera_from_input)
        };
        let masks = estimate_masks(&est, &rgb_camera, &camera_from_input, Some(&depth), &mask_opts)?;
        let image = RgbImage::new(rgb.width, rgb.height, rgb.data.clone())?;
        let background = table_colour_model(&image, &depth, &est, &masks);
        let t2 = Instant::now();
        let estimate_ms = (t1 - t0).as_secs_f64() * 1e3;
        out.push(EstimateRecord {
            stamp_ns: f.stamp_ns,
            ready_ns: f.stamp_ns + ((args.robot_delay_ms + estimate_ms) * 1e6) as i64,
            objects: est.objects.clone(),
            crops: 0,
            estimate_ms,
            masks_ms: (t2 - t1).as_secs_f64() * 1e3,
            embed_ms: 0.0,
            frame,
            camera_frame: rgb.header.frame_id.clone(),
            masks,
            estimate: Some(est),
            camera: Some(rgb_camera),
            background,
        });
        images.push(image);
    }
    Ok((out, images, log.tf))
}

/// The colour camera and its pose (`base_from_rgb`, in the frame `base_from_depth` maps into):
/// its own camera info and TF when the log has them (depth need not be registered to colour),
/// else the depth camera's when the sizes agree (registered depth).
fn rgb_camera(
    f: &gazepick_core::log::RobotFrame,
    rgb: &gazepick_core::ros2::Image,
    base_from_depth: &DAffine3,
    input: &str,
) -> Result<(gazepick_core::camera::CameraModel, DAffine3)> {
    let same_frame = rgb.header.frame_id == f.frame_id;
    let camera = match f.rgb_camera {
        Some(c) => c,
        None if rgb.width == f.camera.width_px && rgb.height == f.camera.height_px => f.camera,
        None => bail!(
            "{input}: robot colour image {}x{} but depth {}x{} on {}, and no camera info beside the colour topic: cannot map depth into the colour image",
            rgb.width,
            rgb.height,
            f.camera.width_px,
            f.camera.height_px,
            f.topic
        ),
    };
    if camera.width_px != rgb.width || camera.height_px != rgb.height {
        bail!(
            "{input}: robot colour image {}x{} but its camera info says {}x{}",
            rgb.width,
            rgb.height,
            camera.width_px,
            camera.height_px
        );
    }
    let pose = match (f.base_from_rgb, f.base_from_camera) {
        _ if same_frame => *base_from_depth,
        // Both on TF: each camera's own pose.
        (Some(b), Some(_)) => b,
        // No camera info for the colour image: taken as registered to the depth.
        _ if f.rgb_camera.is_none() => *base_from_depth,
        _ => bail!(
            "{input}: no TF from the colour frame {:?} to the base frame (depth frame {:?}): cannot map depth into the colour image",
            rgb.header.frame_id,
            f.frame_id
        ),
    };
    Ok((camera, pose))
}

/// Deliver a robot estimate to the session; answers of waiting triggers go to `answers`.
fn deliver(
    session: &mut Session<'_>,
    rec: &mut EstimateRecord,
    image: &RgbImage,
    waiting: &mut Vec<(TriggerEvent, Vec<CropRecord>, f64)>,
    answers: &mut Vec<AnswerRecord>,
) -> Result<()> {
    let (Some(est), Some(camera)) = (&rec.estimate, &rec.camera) else { return Ok(()) };
    let t0 = Instant::now();
    let crops = robot_crops(image, camera, &rec.masks)?;
    rec.crops = crops.len();
    let got = session.add_estimate(rec.stamp_ns, &est.objects, &crops, rec.background.clone())?;
    rec.embed_ms = t0.elapsed().as_secs_f64() * 1e3;
    for answer in got {
        let Some(i) = waiting.iter().position(|w| w.0.id == answer.trigger.id) else { continue };
        let (trigger, crops, compute_ms) = waiting.remove(i);
        let waited_ms = (rec.ready_ns - trigger.stamp_ns).max(0) as f64 / 1e6;
        answers.push(AnswerRecord { answer, crops, compute_ms: compute_ms + rec.embed_ms, waited_ms });
    }
    Ok(())
}

fn glasses_crops(
    glasses: &GlassesLog,
    stamps: &[i64],
    event: &TriggerEvent,
    opts: &GlassesCropOptions,
) -> Result<(Vec<GlassesCrop>, usize)> {
    let mut crops = Vec::new();
    let mut outside = 0;
    for stamp in trigger_frames(event, stamps, opts) {
        let Some(gaze) = gaze_at_frame(&glasses.gaze, stamp, opts.gaze_window_ms) else { continue };
        let Some(frame) = glasses.frame_at(stamp) else { continue };
        let image = frame.decode(&glasses.image_topic)?;
        if image.width_px != glasses.camera.width_px || image.height_px != glasses.camera.height_px {
            bail!(
                "{}: frame at {stamp} ns is {}x{} px but the scene camera info says {}x{}",
                glasses.image_topic,
                image.width_px,
                image.height_px,
                glasses.camera.width_px,
                glasses.camera.height_px
            );
        }
        match glasses_crop(&image, stamp, gaze, opts.side_px) {
            Ok(c) => crops.push(c),
            Err(gazepick_core::Error::GazeOutside { .. }) => outside += 1,
            Err(e) => return Err(e.into()),
        }
    }
    Ok((crops, outside))
}

/// The glasses side from a recording folder (Pupil Cloud export or native), frames read lazily.
fn glasses_from_dir(dir: &std::path::Path, offset_ms: f64) -> Result<GlassesLog> {
    if !offset_ms.is_finite() || offset_ms.abs() > 1e12 {
        bail!("--glasses-offset-ms {offset_ms}: not a usable offset");
    }
    let (rec, kind) = crate::eval::read_recording(dir)?;
    let rec = rec.shifted((offset_ms * 1e6).round() as i64);
    let camera = rec.camera.with_context(|| {
        format!("{}: no scene camera (scene_camera.json or calibration.bin) in the {kind}", dir.display())
    })?;
    let paths = gazepick_core::pupil::frame_paths(dir).with_context(|| format!("listing {}/frames", dir.display()))?;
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
        rec.world_stamps_ns.iter().zip(paths).map(|(&t, p)| gazepick_core::log::GlassesFrame::file(t, p)).collect();
    Ok(GlassesLog {
        image_topic: format!("{}/frames", dir.display()),
        gaze_topic: format!("{} ({kind})", dir.display()),
        frame_id: String::new(),
        camera,
        frames,
        gaze: rec.gaze,
    })
}

/// Run the method on a log (no printing).
pub fn process(args: &RunArgs) -> Result<(RunReport, Vec<RgbImage>, GlassesLog, Vec<u8>)> {
    let input = args.log.display().to_string();
    let bytes = std::fs::read(&args.log).with_context(|| format!("reading {input}"))?;
    let glasses_opts = GlassesOptions {
        image_topic: args.glasses_topic.clone(),
        gaze_topic: args.gaze_topic.clone(),
        ..Default::default()
    };
    let (mut estimates, images, tf) = robot_estimates(&bytes, args)?;
    let glasses = match &args.glasses {
        None => {
            read_glasses_log(&bytes, &glasses_opts).with_context(|| format!("reading the glasses side of {input}"))?
        }
        Some(dir) => glasses_from_dir(dir, args.glasses_offset_ms)?,
    };
    if glasses.gaze.is_empty() {
        bail!("{input}: {} holds no gaze sample", glasses.gaze_topic);
    }
    let chosen = args.matching.embedder()?;
    let embedder = &chosen.embedder;
    if !chosen.glasses_background {
        estimates.iter_mut().for_each(|e| e.background = None);
    }
    let crop_opts = args.matching.crop_options();
    let mut trigger = DwellTrigger::new(glasses.camera, args.matching.dwell_options())?;
    let mut session = Session::new(embedder.as_ref(), args.matching.identify_options(&chosen), args.matching.variant());
    let stamps = glasses.frame_stamps_ns();
    let mut order: Vec<usize> = (0..estimates.len()).collect();
    order.sort_by_key(|&i| estimates[i].ready_ns);
    let mut next = 0;
    let mut waiting: Vec<(TriggerEvent, Vec<CropRecord>, f64)> = Vec::new();
    let (mut answers, mut skipped) = (Vec::new(), Vec::new());
    let mut oriented = 0u64;
    for s in &glasses.gaze {
        while let Some(&i) = order.get(next).filter(|&&i| estimates[i].ready_ns <= s.stamp_ns) {
            deliver(&mut session, &mut estimates[i], &images[i], &mut waiting, &mut answers)?;
            next += 1;
        }
        let head = (!args.no_head_compensation)
            .then(|| tf.lookup(&args.base_frame, &glasses.frame_id, s.stamp_ns))
            .flatten()
            .map(|t| glam::DQuat::from_mat3(&t.matrix3));
        oriented += u64::from(head.is_some());
        let Some(event) = trigger.push_oriented(s, head) else { continue };
        let t0 = Instant::now();
        let (crops, outside) = glasses_crops(&glasses, &stamps, &event, &crop_opts)?;
        if crops.is_empty() {
            let reason = if outside > 0 {
                format!("the gaze was outside the scene image in all {outside} frames")
            } else {
                "no scene frame during the fixation".to_string()
            };
            skipped.push(SkippedTrigger { trigger: event, reason });
            continue;
        }
        let records: Vec<CropRecord> = crops
            .iter()
            .map(|c| CropRecord { stamp_ns: c.stamp_ns, gaze_px: c.gaze_px, box_px: c.box_px.to_array() })
            .collect();
        let frames_wait = crops.iter().map(|c| c.stamp_ns).max().unwrap_or(event.stamp_ns) - event.stamp_ns;
        match session.add_trigger(event, &crops) {
            Ok(Some(answer)) => answers.push(AnswerRecord {
                answer,
                crops: records,
                compute_ms: t0.elapsed().as_secs_f64() * 1e3,
                waited_ms: frames_wait.max(0) as f64 / 1e6,
            }),
            Ok(None) => waiting.push((event, records, t0.elapsed().as_secs_f64() * 1e3)),
            Err(e) => skipped.push(SkippedTrigger { trigger: event, reason: format!("{e}") }),
        }
    }
    while let Some(&i) = order.get(next) {
        deliver(&mut session, &mut estimates[i], &images[i], &mut waiting, &mut answers)?;
        next += 1;
    }
    for (trigger, _, _) in waiting {
        skipped.push(SkippedTrigger { trigger, reason: "no robot estimate (no usable robot frame in the log)".into() });
    }
    let report = RunReport {
        log: input,
        estimates,
        glasses_topic: glasses.image_topic.clone(),
        gaze_topic: glasses.gaze_topic.clone(),
        glasses_frames: glasses.frames.len(),
        gaze: trigger.stats(),
        head_oriented_samples: oriented,
        embedder: embedder.name().to_string(),
        answers,
        skipped,
    };
    Ok((report, images, glasses, bytes))
}

fn describe(a: &AnswerRecord, frame: &str, t0: i64) -> String {
    let t = &a.answer.trigger;
    let head = format!(
        "trigger {} at {:.3} s (gaze {:.0}, {:.0} px, {} crops):",
        t.id,
        (t.stamp_ns - t0) as f64 * 1e-9,
        t.x_px,
        t.y_px,
        a.answer.glasses_crops
    );
    let latency = format!("latency {:.1} ms compute + {:.1} ms waiting", a.compute_ms, a.waited_ms);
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
    let (report, images, glasses, bytes) = process(args)?;
    if let Some(out) = &args.annotate {
        crate::annotate::write(out, &bytes, &report, &images)
            .with_context(|| format!("writing annotations to {}", out.display()))?;
    }
    let code = exit_code(&report);
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        let t0 = glasses.gaze.first().map_or(0, |g| g.stamp_ns);
        for e in &report.estimates {
            println!(
                "robot frame at {:.3} s: {} objects, {} crops; estimate {:.1} ms, masks {:.1} ms, embeddings {:.1} ms",
                (e.stamp_ns - t0) as f64 * 1e-9,
                e.objects.len(),
                e.crops,
                e.estimate_ms,
                e.masks_ms,
                e.embed_ms
            );
        }
        let frame = report.estimates.first().map_or(args.base_frame.as_str(), |e| e.frame.as_str());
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
                format!("no fixation lasted {} ms", args.matching.dwell_ms)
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
                glasses.camera.width_px,
                glasses.camera.height_px,
            );
        }
        4 => eprintln!("{}: the robot sees no object on the table", report.log),
        _ => {}
    }
    Ok(code)
}

fn exit_code(r: &RunReport) -> i32 {
    if r.answers.is_empty() {
        3
    } else if r.answers.iter().all(|a| a.answer.outcome == Outcome::NoObjects) {
        4
    } else {
        0
    }
}
