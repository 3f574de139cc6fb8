//! The whole method on one log, in log time: the robot side (depth -> superquadrics -> masked
//! crops -> embeddings) and the glasses side (gaze -> dwell trigger -> crops around the gaze ->
//! embeddings) meet in a [`Session`]. A robot estimate counts as ready at its frame's stamp plus
//! the time it took (plus [`RunOptions::robot_delay_ms`]), a trigger at the gaze sample that fired
//! it, so whichever comes first waits for the other, as on the robot.
//!
//! `gazepick run` and the browser demo both call [`run_log`] (or its two halves,
//! [`robot_estimates`] and [`replay`]). Wall-clock timings come from a caller's clock (ms), since
//! `std::time::Instant` does not exist in the browser.

use glam::{DAffine3, DQuat};
use serde::Serialize;

use crate::base::camera::CameraModel;
use crate::base::cloud::cloud_from_depth;
use crate::base::gaze::GazeSample;
use crate::base::image::RgbImage;
use crate::glasses::crop::GlassesCropOptions;
use crate::glasses::frames::{trigger_crops, LogFrames, SceneFrames, TriggerCrops};
use crate::glasses::localize::LocateOptions;
use crate::glasses::trigger::{DwellOptions, DwellTrigger, GazeStats, IntentTrigger, TriggerEvent};
use crate::io::log::{read_glasses_log, read_robot_log, GlassesLog, GlassesOptions, LogOptions, RobotFrame, TfBuffer};
use crate::io::ros2::Image;
use crate::matching::embed::Embedder;
use crate::matching::identify::IdentifyOptions;
use crate::robot::background::table_colour_model;
use crate::robot::background::TableColourModel;
use crate::robot::estimate::{estimate_scene_timed, EstimateOptions, ObjectEstimate, SceneEstimate};
use crate::robot::project::{
    depth_in_camera, depth_in_same_camera, estimate_masks, robot_crops, MaskOptions, ObjectMask,
};
use crate::session::{Answer, CropVariant, Session, TriggerScene};
use crate::{Error, Result};

/// Everything a run needs besides the log and the embedder.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Robot topics and the frame the superquadrics are reported in.
    pub log: LogOptions,
    /// Glasses topics.
    pub glasses: GlassesOptions,
    /// Estimate a robot frame at most this often, s of log time.
    pub robot_period_s: f64,
    /// Extra delay before a robot estimate counts as ready, ms of log time.
    pub robot_delay_ms: f64,
    /// Compensate head motion in the fixation detector with the glasses' pose on /tf.
    pub head_compensation: bool,
    /// The depth-to-superquadric stage.
    pub estimate: EstimateOptions,
    /// Robot crop masks.
    pub masks: MaskOptions,
    /// Which robot crop is embedded.
    pub variant: CropVariant,
    /// The dwell trigger.
    pub dwell: DwellOptions,
    /// The glasses crops around a trigger.
    pub crops: GlassesCropOptions,
    /// Matching.
    pub identify: IdentifyOptions,
    /// Mask the glasses crops' table background with the robot's table colour model (for
    /// embedders that honour masks: the colour-texture baseline; the network sees crops whole).
    pub glasses_background: bool,
    /// Localise the glasses against the robot's objects at each trigger (gravity from the
    /// glasses' orientation on /tf) and add the gaze geometry to the appearance distances
    /// ([`crate::glasses::localize`]); `None`: off.
    pub localize: Option<LocateOptions>,
}

impl RunOptions {
    /// Whether the table colour model is used: to mask the glasses crops' background
    /// (`glasses_background`) or to snap the gaze (`crops.snap`).
    pub fn uses_table_colours(&self) -> bool {
        self.glasses_background || self.crops.snap.enabled()
    }
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            log: LogOptions::default(),
            glasses: GlassesOptions::default(),
            robot_period_s: 2.0,
            robot_delay_ms: 0.0,
            head_compensation: true,
            estimate: EstimateOptions::default(),
            masks: MaskOptions::default(),
            variant: CropVariant::Masked,
            dwell: DwellOptions::default(),
            crops: GlassesCropOptions::default(),
            identify: IdentifyOptions::default(),
            glasses_background: false,
            localize: None,
        }
    }
}

/// One robot estimate of the run.
#[derive(Debug, Clone, Serialize)]
pub struct EstimateRecord {
    /// Robot frame stamp, ns.
    pub stamp_ns: i64,
    /// When it counted as ready (log time), ns.
    pub ready_ns: i64,
    /// Objects found: id, superquadric (shape and pose in `frame`), yaw, fit residual.
    pub objects: Vec<ObjectEstimate>,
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
    /// The estimate (planes, clusters, fits).
    #[serde(skip)]
    pub estimate: Option<SceneEstimate>,
    /// The colour camera the masks are in.
    #[serde(skip)]
    pub camera: Option<CameraModel>,
    /// `camera_from_frame`: maps the superquadrics' frame into the colour camera.
    #[serde(skip)]
    pub camera_from_frame: DAffine3,
    /// The table colour model (when the glasses crops get it).
    #[serde(skip)]
    pub background: Option<TableColourModel>,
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

/// Everything a run found.
#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    /// The log (as named by the caller).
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
    pub gaze: GazeStats,
    /// Gaze samples the trigger got the glasses' orientation for (head-motion compensation, from
    /// the scene camera's pose on /tf).
    pub head_oriented_samples: u64,
    /// Embedder.
    pub embedder: String,
    /// Answers in the order given.
    pub answers: Vec<AnswerRecord>,
    /// Triggers without an answer.
    pub skipped: Vec<SkippedTrigger>,
    /// Things the run worked around (a missing TF: superquadrics in the camera frame).
    pub warnings: Vec<String>,
}

/// A whole run: the report, the robot colour images of its estimates, the glasses side.
#[derive(Debug)]
pub struct Run {
    /// The report.
    pub report: RunReport,
    /// The robot colour image of each estimate.
    pub images: Vec<RgbImage>,
    /// The glasses side that was replayed.
    pub glasses: GlassesLog,
}

fn context(what: String) -> impl FnOnce(Error) -> Error {
    move |e| Error::Context { what, inner: Box::new(e) }
}

fn run_error(input: &str, message: String) -> Error {
    Error::Run { input: input.to_string(), message }
}

/// The robot side of a log: one estimate per kept robot frame (one per
/// [`RunOptions::robot_period_s`]), with masks, and the table colour model when
/// `opts.glasses_background`. Also the frames' images, and warnings.
pub fn robot_estimates(
    frames: &[RobotFrame],
    input: &str,
    opts: &RunOptions,
    clock: &dyn Fn() -> f64,
) -> Result<(Vec<EstimateRecord>, Vec<RgbImage>, Vec<String>)> {
    if !(opts.robot_period_s.is_finite() && opts.robot_period_s >= 0.0) {
        return Err(Error::BadOption {
            name: "robot period (s)",
            value: opts.robot_period_s.to_string(),
            message: "must be a number >= 0",
        });
    }
    if !(opts.robot_delay_ms.is_finite() && opts.robot_delay_ms >= 0.0) {
        return Err(Error::BadOption {
            name: "robot delay (ms)",
            value: opts.robot_delay_ms.to_string(),
            message: "must be a number >= 0",
        });
    }
    let base_frame = &opts.log.base_frame;
    let (mut out, mut images, mut warnings) = (Vec::new(), Vec::new(), Vec::new());
    let mut last: Option<i64> = None;
    for f in frames {
        if last.is_some_and(|l| ((f.stamp_ns - l) as f64) < opts.robot_period_s * 1e9) {
            continue;
        }
        last = Some(f.stamp_ns);
        let rgb = f.rgb.as_ref().ok_or_else(|| {
            run_error(
                input,
                format!(
                    "no robot colour image to pair with the depth on {} at {} ns: crops need colour",
                    f.topic, f.stamp_ns
                ),
            )
        })?;
        let (base_from_camera, frame) = match f.base_from_camera {
            Some(t) => (t, base_frame.clone()),
            None => {
                warnings.push(format!(
                    "{input}: no TF from {:?} to {:?} at {} ns; superquadrics are reported in the camera frame",
                    f.frame_id, base_frame, f.stamp_ns
                ));
                (DAffine3::IDENTITY, f.frame_id.clone())
            }
        };
        let t0 = clock();
        let cloud = cloud_from_depth(&f.depth, &f.camera, &base_from_camera)
            .map_err(context(format!("{input}: depth at {} ns on {}", f.stamp_ns, f.topic)))?;
        let est = estimate_scene_timed(&cloud, &opts.estimate, clock)
            .map_err(context(format!("{input}: estimating the robot frame at {} ns on {}", f.stamp_ns, f.topic)))?;
        let t1 = clock();
        let (rgb_camera, base_from_rgb) = rgb_camera(f, rgb, &base_from_camera, input)?;
        let camera_from_input = base_from_rgb.inverse();
        // Registered (the colour image is the depth camera's): pixel for pixel, no reprojection.
        let registered = rgb_camera == f.camera && base_from_rgb == base_from_camera;
        let depth = if registered {
            depth_in_same_camera(&est, &cloud, &rgb_camera)?
        } else {
            depth_in_camera(&est, &cloud, &rgb_camera, &camera_from_input)
        };
        let masks = estimate_masks(&est, &rgb_camera, &camera_from_input, Some(&depth), &opts.masks)?;
        let image = RgbImage::new(rgb.width, rgb.height, rgb.data.clone())?;
        // The table colours mask the glasses crops' background and snap the gaze.
        let background =
            if opts.uses_table_colours() { table_colour_model(&image, &depth, &est, &masks) } else { None };
        let t2 = clock();
        let estimate_ms = t1 - t0;
        out.push(EstimateRecord {
            stamp_ns: f.stamp_ns,
            ready_ns: f.stamp_ns + ((opts.robot_delay_ms + estimate_ms) * 1e6) as i64,
            objects: est.objects.clone(),
            crops: 0,
            estimate_ms,
            masks_ms: t2 - t1,
            embed_ms: 0.0,
            frame,
            camera_frame: rgb.header.frame_id.clone(),
            masks,
            estimate: Some(est),
            camera: Some(rgb_camera),
            camera_from_frame: camera_from_input,
            background,
        });
        images.push(image);
    }
    Ok((out, images, warnings))
}

/// The colour camera and its pose (`base_from_rgb`, in the frame `base_from_depth` maps into):
/// its own camera info and TF when the log has them (depth need not be registered to colour),
/// else the depth camera's when the sizes agree (registered depth).
fn rgb_camera(f: &RobotFrame, rgb: &Image, base_from_depth: &DAffine3, input: &str) -> Result<(CameraModel, DAffine3)> {
    let same_frame = rgb.header.frame_id == f.frame_id;
    let camera = match f.rgb_camera {
        Some(c) => c,
        None if rgb.width == f.camera.width_px && rgb.height == f.camera.height_px => f.camera,
        None => {
            return Err(run_error(
                input,
                format!(
                    "robot colour image {}x{} but depth {}x{} on {}, and no camera info beside the colour topic: cannot map depth into the colour image",
                    rgb.width, rgb.height, f.camera.width_px, f.camera.height_px, f.topic
                ),
            ))
        }
    };
    if camera.width_px != rgb.width || camera.height_px != rgb.height {
        return Err(run_error(
            input,
            format!(
                "robot colour image {}x{} but its camera info says {}x{}",
                rgb.width, rgb.height, camera.width_px, camera.height_px
            ),
        ));
    }
    let pose = match (f.base_from_rgb, f.base_from_camera) {
        _ if same_frame => *base_from_depth,
        // Both on TF: each camera's own pose.
        (Some(b), Some(_)) => b,
        // No camera info for the colour image: taken as registered to the depth.
        _ if f.rgb_camera.is_none() => *base_from_depth,
        _ => {
            return Err(run_error(
                input,
                format!(
                    "no TF from the colour frame {:?} to the base frame (depth frame {:?}): cannot map depth into the colour image",
                    rgb.header.frame_id, f.frame_id
                ),
            ))
        }
    };
    Ok((camera, pose))
}

/// A session for `opts`: its crop variant and identification options, and localisation (with the
/// glasses crops' side) when `opts.localize` asks for it. `gazepick run`, the page and the
/// evaluation all start theirs here.
pub fn session<'e>(embedder: &'e dyn Embedder, opts: &RunOptions) -> Session<'e> {
    let session = Session::new(embedder, opts.identify, opts.variant);
    match opts.localize {
        Some(l) => session.with_localize(LocateOptions { crop_side_px: opts.crops.side_px, ..l }),
        None => session,
    }
}

/// Deliver a robot estimate to `session`: cut its crops from `image` (the robot colour image
/// `rec` was estimated on), embed them and answer every waiting trigger. Fills `rec.crops` and
/// `rec.embed_ms`.
pub fn deliver_estimate(
    session: &mut Session<'_>,
    rec: &mut EstimateRecord,
    image: &RgbImage,
    clock: &dyn Fn() -> f64,
) -> Result<Vec<Answer>> {
    let (Some(est), Some(camera)) = (&rec.estimate, &rec.camera) else { return Ok(Vec::new()) };
    let t0 = clock();
    let crops = robot_crops(image, camera, &rec.masks)?;
    rec.crops = crops.len();
    let got = session.add_estimate(rec.stamp_ns, &est.objects, &crops, rec.background.clone())?;
    rec.embed_ms = clock() - t0;
    Ok(got)
}

/// Gravity in a camera's frame (unit, down) from its pose `base_from_camera` (`base` z up).
pub fn gravity_in_camera(base_from_camera: &DAffine3) -> Option<glam::DVec3> {
    (base_from_camera.matrix3.transpose() * glam::DVec3::NEG_Z).try_normalize()
}

/// The glasses' orientation in `base` at `stamp_ns` from TF (`opts.log.base_frame` ->
/// `glasses_frame`), for the trigger's head-motion compensation; `None` when it is off or TF has
/// no pose there.
pub fn head_orientation(tf: &TfBuffer, opts: &RunOptions, glasses_frame: &str, stamp_ns: i64) -> Option<DQuat> {
    opts.head_compensation
        .then(|| tf.lookup(&opts.log.base_frame, glasses_frame, stamp_ns))
        .flatten()
        .map(|t| DQuat::from_mat3(&t.matrix3))
}

/// Gravity in the glasses' scene camera at `stamp_ns` from its pose on TF ([`gravity_in_camera`]).
pub fn gravity_from_tf(tf: &TfBuffer, base_frame: &str, glasses_frame: &str, stamp_ns: i64) -> Option<glam::DVec3> {
    gravity_in_camera(&tf.lookup(base_frame, glasses_frame, stamp_ns)?)
}

/// The glasses side a trigger is answered from.
pub struct GlassesInput<'a> {
    /// The scene frames.
    pub frames: &'a mut dyn SceneFrames,
    /// The gaze samples, by stamp.
    pub gaze: &'a [GazeSample],
    /// Gravity in the scene camera's frame at a stamp (from TF, or an IMU), for localisation.
    pub gravity_at: &'a dyn Fn(i64) -> Option<glam::DVec3>,
}

impl std::fmt::Debug for GlassesInput<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GlassesInput").field("gaze", &self.gaze.len()).finish_non_exhaustive()
    }
}

/// What a trigger came to.
#[derive(Debug, Clone)]
pub enum TriggerOutcome {
    /// Answered at once (an estimate was there).
    Answered(Box<AnswerRecord>),
    /// Waiting for the first estimate: its crop records and the compute it took so far, ms.
    Waiting(Vec<CropRecord>, f64),
    /// No answer, and why.
    Skipped(SkippedTrigger),
}

/// A trigger's outcome with the crops it was answered from.
#[derive(Debug, Clone)]
pub struct Triggered {
    /// What it came to.
    pub outcome: TriggerOutcome,
    /// Its crops ([`TriggerCrops::whole`] moved into the session's localisation).
    pub crops: TriggerCrops,
}

/// Answer trigger `event`: cut its glasses crops ([`trigger_crops`], with the whole trigger frame
/// when the session localises) and hand them to `session`. Errors only on broken frames; a
/// trigger that cannot be answered is [`TriggerOutcome::Skipped`] with the reason.
pub fn answer_trigger(
    session: &mut Session<'_>,
    glasses: &mut GlassesInput<'_>,
    event: TriggerEvent,
    opts: &RunOptions,
    clock: &dyn Fn() -> f64,
) -> Result<Triggered> {
    let t0 = clock();
    let camera = *glasses.frames.camera();
    let mut crops = trigger_crops(
        glasses.frames,
        glasses.gaze,
        &event,
        &opts.crops,
        session.background(),
        opts.localize.is_some(),
    )?;
    if crops.crops.is_empty() {
        let reason = if crops.outside > 0 {
            format!("the gaze was outside the scene image in all {} frames", crops.outside)
        } else {
            "no scene frame during the fixation".to_string()
        };
        return Ok(Triggered { outcome: TriggerOutcome::Skipped(SkippedTrigger { trigger: event, reason }), crops });
    }
    let records: Vec<CropRecord> = crops
        .crops
        .iter()
        .map(|c| CropRecord { stamp_ns: c.stamp_ns, gaze_px: c.gaze_px, box_px: c.box_px.to_array() })
        .collect();
    let frames_wait = crops.crops.iter().map(|c| c.stamp_ns).max().unwrap_or(event.stamp_ns) - event.stamp_ns;
    let scene = crops.whole.take().and_then(|w| {
        let gravity = (glasses.gravity_at)(w.stamp_ns)?;
        Some(TriggerScene { frame: w.image, gaze_px: w.gaze_px.to_array(), gravity_in_camera: gravity, camera })
    });
    let outcome = match session.add_trigger_in_scene(event, &crops.crops, scene) {
        Ok(Some(answer)) => TriggerOutcome::Answered(Box::new(AnswerRecord {
            answer,
            crops: records,
            compute_ms: clock() - t0,
            waited_ms: frames_wait.max(0) as f64 / 1e6,
        })),
        Ok(None) => TriggerOutcome::Waiting(records, clock() - t0),
        Err(e) => TriggerOutcome::Skipped(SkippedTrigger { trigger: event, reason: format!("{e}") }),
    };
    Ok(Triggered { outcome, crops })
}

/// What [`replay`] replays: the robot estimates (from [`robot_estimates`]) with their images, the
/// glasses side and the log's transforms.
#[derive(Debug)]
pub struct ReplayInput<'a> {
    /// Names the log in errors and the report.
    pub input: &'a str,
    /// The robot estimates.
    pub estimates: Vec<EstimateRecord>,
    /// Their robot colour images, one per estimate.
    pub images: &'a [RgbImage],
    /// The glasses side.
    pub glasses: &'a GlassesLog,
    /// The transforms (the glasses' pose for head compensation and gravity).
    pub tf: &'a TfBuffer,
}

/// Replay the glasses side against the robot estimates, in log time (see the module docs).
pub fn replay(
    replay: ReplayInput<'_>,
    embedder: &dyn Embedder,
    opts: &RunOptions,
    clock: &dyn Fn() -> f64,
) -> Result<RunReport> {
    let ReplayInput { input, mut estimates, images, glasses, tf } = replay;
    if glasses.gaze.is_empty() {
        return Err(run_error(input, format!("{} holds no gaze sample", glasses.gaze_topic)));
    }
    if images.len() != estimates.len() {
        return Err(Error::NoCandidates {
            message: format!("{} robot images for {} estimates", images.len(), estimates.len()),
        });
    }
    let base_frame = opts.log.base_frame.as_str();
    let mut trigger = DwellTrigger::new(glasses.camera, opts.dwell)?;
    let mut session = session(embedder, opts);
    let mut frames = LogFrames::new(glasses);
    let gravity_at = |stamp: i64| gravity_from_tf(tf, base_frame, &glasses.frame_id, stamp);
    let mut input_glasses = GlassesInput { frames: &mut frames, gaze: &glasses.gaze, gravity_at: &gravity_at };
    let mut order: Vec<usize> = (0..estimates.len()).collect();
    order.sort_by_key(|&i| estimates[i].ready_ns);
    let ready_ns: Vec<i64> = estimates.iter().map(|e| e.ready_ns).collect();
    let mut next = 0;
    // Triggers waiting for the first estimate: the event, its crops, the compute so far (ms).
    let mut waiting: Vec<(TriggerEvent, Vec<CropRecord>, f64)> = Vec::new();
    let (mut answers, mut skipped) = (Vec::new(), Vec::new());
    let mut deliver = |session: &mut Session<'_>,
                       i: usize,
                       waiting: &mut Vec<(TriggerEvent, Vec<CropRecord>, f64)>,
                       answers: &mut Vec<AnswerRecord>|
     -> Result<()> {
        let rec = &mut estimates[i];
        let images_i = images.get(i).ok_or_else(|| Error::NoCandidates { message: format!("no robot image {i}") })?;
        for answer in deliver_estimate(session, rec, images_i, clock)? {
            let Some(k) = waiting.iter().position(|w| w.0.id == answer.trigger.id) else { continue };
            let (trigger, crops, compute_ms) = waiting.remove(k);
            let waited_ms = (rec.ready_ns - trigger.stamp_ns).max(0) as f64 / 1e6;
            answers.push(AnswerRecord { answer, crops, compute_ms: compute_ms + rec.embed_ms, waited_ms });
        }
        Ok(())
    };
    let mut oriented = 0u64;
    let mut bad_frames: Vec<String> = Vec::new();
    for s in &glasses.gaze {
        while let Some(&i) = order.get(next).filter(|&&i| ready_ns[i] <= s.stamp_ns) {
            deliver(&mut session, i, &mut waiting, &mut answers)?;
            next += 1;
        }
        let head = head_orientation(tf, opts, &glasses.frame_id, s.stamp_ns);
        oriented += u64::from(head.is_some());
        let Some(event) = trigger.push_oriented(s, head) else { continue };
        let triggered = answer_trigger(&mut session, &mut input_glasses, event, opts, clock)?;
        bad_frames.extend(triggered.crops.bad_frames.iter().cloned());
        match triggered.outcome {
            TriggerOutcome::Answered(a) => answers.push(*a),
            TriggerOutcome::Waiting(records, ms) => waiting.push((event, records, ms)),
            TriggerOutcome::Skipped(s) => skipped.push(s),
        }
    }
    while let Some(&i) = order.get(next) {
        deliver(&mut session, i, &mut waiting, &mut answers)?;
        next += 1;
    }
    for (trigger, _, _) in waiting {
        skipped.push(SkippedTrigger { trigger, reason: "no robot estimate (no usable robot frame in the log)".into() });
    }
    Ok(RunReport {
        log: input.to_string(),
        estimates,
        glasses_topic: glasses.image_topic.clone(),
        gaze_topic: glasses.gaze_topic.clone(),
        glasses_frames: glasses.frames.len(),
        gaze: trigger.stats(),
        head_oriented_samples: oriented,
        embedder: embedder.name().to_string(),
        answers,
        skipped,
        warnings: bad_frames_warning(&bad_frames).into_iter().collect(),
    })
}

/// One warning for the glasses frames that did not decode (counted, the first named), if any.
fn bad_frames_warning(bad: &[String]) -> Option<String> {
    let mut distinct: Vec<&String> = bad.iter().collect();
    distinct.sort();
    distinct.dedup();
    let first = distinct.first()?;
    Some(format!("{} glasses frame(s) did not decode and were skipped, e.g. {first}", distinct.len()))
}

/// The transforms TF left out (not rigid), as warnings: the first few named, the rest counted.
pub fn tf_warnings(tf: &TfBuffer, input: &str) -> Vec<String> {
    let (first, count) = tf.rejected();
    let mut out: Vec<String> = first.iter().map(|w| format!("{input}: {w}")).collect();
    if count > first.len() {
        out.push(format!("{input}: {} more transforms were left out", count - first.len()));
    }
    out
}

/// A glasses recording from elsewhere must share the robot log's clock: its gaze must overlap
/// the robot frames' time range (within a minute), else no trigger can meet an estimate and
/// every answer would be a guess across clocks. The error names both ranges and the offset flag.
fn check_overlap(frames: &[RobotFrame], glasses: &GlassesLog, input: &str) -> Result<()> {
    let (Some(r0), Some(r1)) = (frames.iter().map(|f| f.stamp_ns).min(), frames.iter().map(|f| f.stamp_ns).max())
    else {
        return Ok(());
    };
    let (Some(g0), Some(g1)) = (glasses.gaze.first().map(|g| g.stamp_ns), glasses.gaze.last().map(|g| g.stamp_ns))
    else {
        return Ok(());
    };
    const SLACK_NS: i64 = 60_000_000_000;
    if g1.saturating_add(SLACK_NS) < r0 || g0.saturating_sub(SLACK_NS) > r1 {
        let s = |ns: i64| ns as f64 * 1e-9;
        return Err(run_error(
            input,
            format!(
                "the glasses recording's gaze ({:.3}..{:.3} s) and the log's robot frames ({:.3}..{:.3} s) do not overlap: the clocks differ by {:.1} s; align them with --glasses-offset-ms",
                s(g0),
                s(g1),
                s(r0),
                s(r1),
                s(r0) - s(g0)
            ),
        ));
    }
    Ok(())
}

/// The whole method on an MCAP log named `input`: its robot side, and its glasses side unless
/// `glasses` brings one from elsewhere (a Pupil Labs recording).
pub fn run_log(
    bytes: &[u8],
    input: &str,
    glasses: Option<GlassesLog>,
    embedder: &dyn Embedder,
    opts: &RunOptions,
    clock: &dyn Fn() -> f64,
) -> Result<Run> {
    let log = read_robot_log(bytes, &opts.log).map_err(context(format!("reading the robot side of {input}")))?;
    // The base frame the log's TF really has (`base_footprint`, the tree's root) from here on.
    let opts =
        &RunOptions { log: LogOptions { base_frame: log.base_frame.clone(), ..opts.log.clone() }, ..opts.clone() };
    let (estimates, images, mut warnings) = robot_estimates(&log.frames, input, opts, clock)?;
    warnings.extend(tf_warnings(&log.tf, input));
    let glasses = match glasses {
        Some(g) => {
            check_overlap(&log.frames, &g, input)?;
            g
        }
        None => {
            read_glasses_log(bytes, &opts.glasses).map_err(context(format!("reading the glasses side of {input}")))?
        }
    };
    let replayed = ReplayInput { input, estimates, images: &images, glasses: &glasses, tf: &log.tf };
    let mut report = replay(replayed, embedder, opts, clock)?;
    report.warnings.splice(0..0, warnings);
    Ok(Run { report, images, glasses })
}
