//! The whole method on one log, in log time: the robot side (depth -> superquadrics -> masked
//! crops -> embeddings) and the glasses side (gaze -> dwell trigger -> crops around the gaze ->
//! embeddings) meet in a [`Session`]. A robot estimate counts as ready at its frame's stamp plus
//! the time it took (or a fixed [`RunOptions::robot_latency_ms`]), plus
//! [`RunOptions::robot_delay_ms`]; a trigger at the gaze sample that fired it, so whichever comes
//! first waits for the other, as on the robot.
//!
//! `gazepick run` calls [`run_stream`] (one pass over the log, memory bounded by a few frames;
//! [`run_log`] on bytes); the browser demo the same stages with everything in hand
//! ([`robot_estimates`], then [`replay`]); both feed one [`Replayer`]. Wall-clock timings come
//! from a caller's clock (ms), since `std::time::Instant` does not exist in the browser.

use glam::{DAffine3, DQuat};
use serde::Serialize;

use crate::base::camera::CameraModel;
use crate::base::cloud::{cloud_from_depth, PointCloud};
use crate::base::gaze::GazeSample;
use crate::base::image::RgbImage;
use crate::glasses::calibration::{GazeOffset, OffsetOptions};
use crate::glasses::crop::GlassesCropOptions;
use crate::glasses::localize::LocateOptions;
use crate::glasses::trigger::{DwellOptions, GazeStats, TriggerEvent};
use crate::io::log::{GlassesLog, GlassesOptions, LogOptions, RobotFrame, TfBuffer};
use crate::io::ros2::Image;
use crate::matching::embed::Embedder;
use crate::matching::identify::IdentifyOptions;
use crate::robot::background::table_colour_model;
use crate::robot::background::TableColourModel;
use crate::robot::estimate::{estimate_scene_timed, EstimateOptions, ObjectEstimate, SceneEstimate};
use crate::robot::fusion::{Fusion, FusionOptions};
use crate::robot::project::{
    depth_in_camera, depth_in_same_camera, estimate_masks, robot_crops, MaskOptions, ObjectMask,
};
use crate::session::{Answer, CropVariant, Session};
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
    /// Count each estimate as taking this long (ms of log time) instead of the time it took:
    /// a replay whose timing, and so whose answers, do not depend on the machine or its load.
    /// `None`: the measured time (as on the robot).
    pub robot_latency_ms: Option<f64>,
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
    /// Pick when the calibrated probability is at least this, instead of the confidence model's
    /// own threshold ([`crate::matching::confidence`]).
    pub pick_threshold: Option<f64>,
    /// Learn the wearer's gaze offset from the sure picks and take it out of later triggers'
    /// gaze ([`crate::glasses::calibration`]; it learns only when the glasses are localised).
    /// `None`: off.
    pub gaze_offset: Option<OffsetOptions>,
    /// The offset's prior, `[right, up]` degrees (a recording's stored offset; zero without).
    pub gaze_offset_prior_deg: [f64; 2],
    /// Mask the glasses crops' table background with the robot's table colour model (for
    /// embedders that honour masks: the colour-texture baseline; the network sees crops whole).
    pub glasses_background: bool,
    /// Localise the glasses against the robot's objects at each trigger (gravity from the
    /// glasses' orientation on /tf) and add the gaze geometry to the appearance distances
    /// ([`crate::glasses::localize`]); `None`: off.
    pub localize: Option<LocateOptions>,
    /// Work on the frames of a fixation in progress ahead of its trigger ([`FramePrep`]): the
    /// same answers, less time from trigger to answer.
    pub prepare_frames: bool,
    /// Fuse the robot frames estimated, the newest this many, into one estimate
    /// ([`crate::robot::fusion`]; each frame through its own TF): a robot that moves refines the
    /// objects it saw before. 1: each frame estimated alone.
    pub views: usize,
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
            robot_latency_ms: None,
            head_compensation: true,
            estimate: EstimateOptions::default(),
            masks: MaskOptions::default(),
            variant: CropVariant::Masked,
            dwell: DwellOptions::default(),
            crops: GlassesCropOptions::default(),
            identify: IdentifyOptions::default(),
            pick_threshold: None,
            gaze_offset: Some(OffsetOptions::default()),
            gaze_offset_prior_deg: [0.0, 0.0],
            glasses_background: false,
            localize: None,
            prepare_frames: true,
            views: 1,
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
    /// Robot views fused into it ([`RunOptions::views`]; 1: this frame alone).
    pub views: usize,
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
    /// Wall time of the glasses side from the trigger on (decode, crop, embed, identify, what was
    /// not prepared ahead), ms.
    pub compute_ms: f64,
    /// Wall time spent ahead on the frames it used, while its fixation's dwell ran
    /// ([`RunOptions::prepare_frames`]), ms: not in `compute_ms`.
    pub prepared_ms: f64,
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
    /// The wearer's gaze offset learned by the end of the log (`None`: not learning).
    pub gaze_offset: Option<crate::glasses::calibration::OffsetState>,
    /// Things the run worked around (a missing TF: superquadrics in the camera frame).
    pub warnings: Vec<String>,
}

mod estimator;
mod prepare;
mod replay;
mod stream;

pub use estimator::{deliver_prepared, prepare_estimate, EstimateJob, Estimated, PreparedCrops};
pub use prepare::{CachedFrames, FramePrep, Upcoming};
pub use replay::{
    answer_trigger, replay, trigger_data_until, GlassesInput, ReplayInput, Replayer, TriggerOutcome, Triggered,
};
pub use stream::{run_log, run_stream, LogRun, Run, RunSink};

fn context(what: String) -> impl FnOnce(Error) -> Error {
    move |e| Error::Context { what, inner: Box::new(e) }
}

fn run_error(input: &str, message: String) -> Error {
    Error::Run { input: input.to_string(), message }
}

/// The robot side of frames in hand: one estimate ([`estimate_frame`]) per kept robot frame (one
/// per [`RunOptions::robot_period_s`], [`RobotPeriod`]). Also the frames' images, and warnings.
pub fn robot_estimates(
    frames: &[RobotFrame],
    input: &str,
    opts: &RunOptions,
    clock: &dyn Fn() -> f64,
) -> Result<(Vec<EstimateRecord>, Vec<RgbImage>, Vec<String>)> {
    check_robot_options(opts)?;
    let (mut out, mut images, mut warnings) = (Vec::new(), Vec::new(), Vec::new());
    let mut period = RobotPeriod::new(opts.robot_period_s);
    let mut fusion = fusion_for(opts)?;
    for f in frames {
        if !period.keep(f.stamp_ns) {
            continue;
        }
        let (rec, image, warning) = estimate_frame(f, input, opts, fusion.as_mut(), clock)?;
        warnings.extend(warning);
        out.push(rec);
        images.push(image);
    }
    Ok((out, images, warnings))
}

/// Check the robot period, delay and latency, the pick threshold and the gaze offset's options
/// of `opts`.
fn check_robot_options(opts: &RunOptions) -> Result<()> {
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
    if let Some(t) = opts.pick_threshold.filter(|t| !(0.0..=1.0).contains(t)) {
        return Err(Error::BadOption {
            name: "pick threshold",
            value: t.to_string(),
            message: "must be a probability in [0, 1]",
        });
    }
    if let Some(o) = &opts.gaze_offset {
        o.check()?;
    }
    if let Some(v) = opts.gaze_offset_prior_deg.iter().find(|v| !(v.is_finite() && v.abs() <= 20.0)) {
        return Err(Error::BadOption {
            name: "gaze offset prior (deg)",
            value: v.to_string(),
            message: "must be finite, at most 20 degrees",
        });
    }
    if let Some(ms) = opts.robot_latency_ms.filter(|ms| !(ms.is_finite() && *ms >= 0.0)) {
        return Err(Error::BadOption {
            name: "robot latency (ms)",
            value: ms.to_string(),
            message: "must be a number >= 0",
        });
    }
    if !(1..=MAX_VIEWS).contains(&opts.views) {
        return Err(Error::BadOption {
            name: "views",
            value: opts.views.to_string(),
            message: "must be 1-64 (1: each robot frame alone)",
        });
    }
    Ok(())
}

/// The most robot views [`RunOptions::views`] fuses (each held is a depth frame's cloud).
pub const MAX_VIEWS: usize = 64;

/// The fusion [`RunOptions::views`] asks for: `None` for frames estimated alone.
pub fn fusion_for(opts: &RunOptions) -> Result<Option<Fusion>> {
    if opts.views <= 1 {
        return Ok(None);
    }
    let fusion_opts = FusionOptions { estimate: opts.estimate.clone(), max_views: opts.views, ..Default::default() };
    Fusion::new(fusion_opts).map(Some)
}

/// Which robot frames are estimated: the first, then each at least the period after the last
/// one kept (in log order).
#[derive(Debug, Clone, Copy)]
pub struct RobotPeriod {
    period_ns: f64,
    last_ns: Option<i64>,
}

impl RobotPeriod {
    /// One frame per `period_s` seconds of log time.
    pub fn new(period_s: f64) -> Self {
        Self { period_ns: period_s * 1e9, last_ns: None }
    }

    /// Whether the frame stamped `stamp_ns` is estimated (and then the new last one).
    pub fn keep(&mut self, stamp_ns: i64) -> bool {
        if self.last_ns.is_some_and(|l| ((stamp_ns - l) as f64) < self.period_ns) {
            return false;
        }
        self.last_ns = Some(stamp_ns);
        true
    }
}

/// One robot frame estimated: superquadrics in the base frame (the camera frame without TF, with
/// a warning), masks in the colour image, the table colour model when `opts` uses it; the
/// record, the colour image and the warning. With `fusion` ([`fusion_for`]) the frame is folded
/// into the views before it and the estimate is the fused one, cut in this frame's image; a
/// frame without TF is estimated alone, never fused with a wrong pose.
pub fn estimate_frame(
    f: &RobotFrame,
    input: &str,
    opts: &RunOptions,
    fusion: Option<&mut Fusion>,
    clock: &dyn Fn() -> f64,
) -> Result<(EstimateRecord, RgbImage, Option<String>)> {
    let base_frame = &opts.log.base_frame;
    let rgb = f.rgb.as_ref().ok_or_else(|| {
        run_error(
            input,
            format!(
                "no robot colour image to pair with the depth on {} at {} ns: crops need colour",
                f.topic, f.stamp_ns
            ),
        )
    })?;
    let fused = if fusion.is_some() { ", estimated alone (not fused with the other views)" } else { "" };
    let (base_from_camera, frame, mut warning) = match f.base_from_camera {
        Some(t) => (t, base_frame.clone(), None),
        None => (
            DAffine3::IDENTITY,
            f.frame_id.clone(),
            Some(format!(
                "{input}: no TF from {:?} to {:?} at {} ns{fused}; superquadrics are reported in the camera frame",
                f.frame_id, base_frame, f.stamp_ns
            )),
        ),
    };
    let t0 = clock();
    let cloud = cloud_from_depth(&f.depth, &f.camera, &base_from_camera)
        .map_err(context(format!("{input}: depth at {} ns on {}", f.stamp_ns, f.topic)))?;
    let fusion = fusion.filter(|_| f.base_from_camera.is_some());
    let (est, cloud, views) = estimate_cloud(f, cloud, input, opts, fusion, &mut warning, clock)?;
    let cloud = &*cloud;
    let t1 = clock();
    let (rgb_camera, base_from_rgb) = rgb_camera(f, rgb, &base_from_camera, input)?;
    let camera_from_input = base_from_rgb.inverse();
    // Registered (the colour image is the depth camera's): pixel for pixel, no reprojection.
    let registered = rgb_camera == f.camera && base_from_rgb == base_from_camera;
    let depth = if registered {
        depth_in_same_camera(&est, cloud, &rgb_camera)?
    } else {
        depth_in_camera(&est, cloud, &rgb_camera, &camera_from_input)
    };
    let masks = estimate_masks(&est, &rgb_camera, &camera_from_input, Some(&depth), &opts.masks)?;
    let image = RgbImage::new(rgb.width, rgb.height, rgb.data.clone())?;
    // The table colours mask the glasses crops' background and snap the gaze.
    let background = if opts.uses_table_colours() { table_colour_model(&image, &depth, &est, &masks) } else { None };
    let t2 = clock();
    let estimate_ms = t1 - t0;
    let rec = EstimateRecord {
        stamp_ns: f.stamp_ns,
        ready_ns: f.stamp_ns + ((opts.robot_delay_ms + opts.robot_latency_ms.unwrap_or(estimate_ms)) * 1e6) as i64,
        objects: est.objects.clone(),
        crops: 0,
        estimate_ms,
        masks_ms: t2 - t1,
        embed_ms: 0.0,
        frame,
        camera_frame: rgb.header.frame_id.clone(),
        masks,
        views,
        estimate: Some(est),
        camera: Some(rgb_camera),
        camera_from_frame: camera_from_input,
        background,
    };
    Ok((rec, image, warning))
}

/// A frame's cloud (in the base frame) estimated: folded into `fusion` and the fused estimate in
/// this view's numbering, or alone. The estimate, the cloud its indices point into, and the
/// views it rests on.
fn estimate_cloud<'f>(
    f: &RobotFrame,
    cloud: PointCloud,
    input: &str,
    opts: &RunOptions,
    fusion: Option<&'f mut Fusion>,
    warning: &mut Option<String>,
    clock: &dyn Fn() -> f64,
) -> Result<(SceneEstimate, std::borrow::Cow<'f, PointCloud>, usize)> {
    let what = || format!("{input}: estimating the robot frame at {} ns on {}", f.stamp_ns, f.topic);
    if let Some(fusion) = fusion {
        fusion.add_view(f.stamp_ns, cloud, clock).map_err(context(what()))?;
        let fusion: &'f Fusion = fusion;
        // Not held: older than every view held (a full window of newer ones).
        if let (Some(est), Some(cloud)) = (fusion.estimate_in(f.stamp_ns), fusion.cloud_in(f.stamp_ns)) {
            return Ok((est, std::borrow::Cow::Borrowed(cloud), fusion.views()));
        }
        let cloud = cloud_from_depth(&f.depth, &f.camera, &f.base_from_camera.unwrap_or(DAffine3::IDENTITY))
            .map_err(context(what()))?;
        warning.get_or_insert(format!(
            "{input}: the robot frame at {} ns is older than the {} views fused: estimated alone",
            f.stamp_ns,
            fusion.views()
        ));
        let est = estimate_scene_timed(&cloud, &opts.estimate, clock).map_err(context(what()))?;
        return Ok((est, std::borrow::Cow::Owned(cloud), 1));
    }
    let est = estimate_scene_timed(&cloud, &opts.estimate, clock).map_err(context(what()))?;
    Ok((est, std::borrow::Cow::Owned(cloud), 1))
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
    let mut session = Session::new(embedder, opts.identify, opts.variant).with_pick_threshold(opts.pick_threshold);
    if let Some(o) = opts.gaze_offset {
        session = session.with_gaze_offset(GazeOffset::new(opts.gaze_offset_prior_deg, o));
    }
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
    let (embedder, variant) = session.robot_embedding();
    match prepare_estimate(rec, image, embedder, variant, clock)? {
        Some(prepared) => deliver_prepared(session, rec, prepared),
        None => Ok(Vec::new()),
    }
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

/// The transforms TF left out (not rigid), as warnings: the first few named, the rest counted.
pub fn tf_warnings(tf: &TfBuffer, input: &str) -> Vec<String> {
    let (first, count) = tf.rejected();
    let mut out: Vec<String> = first.iter().map(|w| format!("{input}: {w}")).collect();
    if count > first.len() {
        out.push(format!("{input}: {} more transforms were left out", count - first.len()));
    }
    out
}
