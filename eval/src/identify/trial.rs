//! One scene's robot side and one gaze trial on it, through the shipped pipeline.
//!
//! The robot side is [`robot_estimates`] on the scene's robot frame and [`deliver_estimate`] into
//! sessions made by [`session`]: the one `gazepick run` would make with these options, and, for the
//! figures that compare, one by appearance alone (when localising) and one on the plain crops.
//! A trial is the wearer's gaze through [`DwellTrigger`] (head orientation from the transforms a
//! log carries), the trigger in the dwell through [`answer_trigger`] with the frames rendered on
//! demand, and the same crops answered by the comparison sessions.

use gazepick_core::base::image::{BoxPx, RgbImage};
use gazepick_core::base::rng::SplitMix64;
use gazepick_core::glasses::frames::{FrameCrop, TriggerCrops};
use gazepick_core::glasses::localize::{GlassesPose, Located};
use gazepick_core::glasses::trigger::{DwellTrigger, IntentTrigger, TriggerEvent};
use gazepick_core::io::log::TfBuffer;
use gazepick_core::matching::embed::Embedder;
use gazepick_core::matching::identify::Identification;
use gazepick_core::pipeline::{
    answer_trigger, deliver_estimate, gravity_from_tf, head_orientation, robot_estimates, session, EstimateRecord,
    GlassesInput, RunOptions, TriggerOutcome,
};
use gazepick_core::robot::background::MIN_FOREGROUND;
use gazepick_core::robot::estimate::SceneEstimate;
use gazepick_core::robot::project::robot_crops;
use gazepick_core::session::{Answer, CropVariant, Outcome, Session};
use gazepick_sim::egocam::{EgoOptions, Egocam};
use gazepick_sim::record::GLASSES_FRAME;
use gazepick_sim::scene::{Scene, World};
use gazepick_sim::wearer::{plan_trial_with_offset, trial_seed, SceneRays, Trial};
use gazepick_sim::wearer_spec::WearerSpec;

use super::report::{AlternativeOutcome, Candidate, LocalizeOutcome, Pair, TrialOutcome};
use super::world::{
    glasses_tf, kept_stamps, nearest_object, nearest_pixel, reprojection_px, robot_frame, RenderedIds, SimFrames,
};
use super::IdentifyEvalOptions;
use crate::shape::matched_estimate;
use crate::{Error, Result};

/// The robot side of one scene: the shipped estimate and the sessions that answer its triggers.
pub struct RobotSide<'e> {
    /// The estimate record ([`robot_estimates`]; superquadrics in `base`).
    pub record: EstimateRecord,
    /// The robot colour image it was made from.
    pub image: RgbImage,
    /// The session `gazepick run` makes with the protocol's options.
    pub main: Session<'e>,
    /// By appearance alone on the masked crops, when `main` localises.
    pub appearance: Option<Session<'e>>,
    /// On the plain crops (Table 4 without masks).
    pub plain: Session<'e>,
    /// (object id, masked crop, plain crop); kept only with [`IdentifyEvalOptions::keep_crops`].
    pub crops: Vec<(usize, RgbImage, RgbImage)>,
}

impl std::fmt::Debug for RobotSide<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RobotSide").field("objects", &self.record.objects.len()).finish_non_exhaustive()
    }
}

impl RobotSide<'_> {
    /// The estimate (superquadrics in `base`).
    pub fn estimate(&self) -> Option<&SceneEstimate> {
        self.record.estimate.as_ref()
    }

    /// Ids of the objects that have a crop (the ones matched against), in the session's order.
    pub fn object_ids(&self) -> Vec<usize> {
        self.main.view().map_or_else(Vec::new, |v| v.objects.iter().map(|o| o.id).collect())
    }

    /// The estimate's object matched to ground-truth object `k` (centre within
    /// [`crate::shape::MATCH_RADIUS_M`]) that has a crop.
    pub fn matched(&self, scene: &Scene, k: usize) -> Option<usize> {
        let c = scene.truth.objects.get(k)?.superquadric.center_m;
        let ids = self.object_ids();
        matched_estimate(self.estimate()?, c).map(|e| e.id).filter(|id| ids.contains(id))
    }
}

fn clock_ms() -> impl Fn() -> f64 {
    let start = std::time::Instant::now();
    move || start.elapsed().as_secs_f64() * 1e3
}

/// Estimate a generated scene stamped `stamp_ns` as `gazepick run` does its log, and embed its
/// crops into the protocol's sessions.
pub fn robot_side<'e>(
    scene: &Scene,
    embedder: &'e dyn Embedder,
    opts: &IdentifyEvalOptions,
    stamp_ns: i64,
) -> Result<RobotSide<'e>> {
    let frame = robot_frame(scene, stamp_ns)?;
    let input = format!("scene seed {}", scene.truth.seed);
    let clock = clock_ms();
    let (mut records, mut images, _) = robot_estimates(std::slice::from_ref(&frame), &input, &opts.run, &clock)?;
    let (Some(mut record), Some(image)) = (records.pop(), images.pop()) else {
        return Err(Error::Core(gazepick_core::Error::NoCandidates { message: format!("{input}: no robot estimate") }));
    };
    let mut main = session(embedder, &opts.run);
    let mut appearance =
        opts.run.localize.map(|_| session(embedder, &RunOptions { localize: None, ..opts.run.clone() }));
    let plain_opts = RunOptions { localize: None, variant: CropVariant::Plain, ..opts.run.clone() };
    let mut plain = session(embedder, &plain_opts);
    deliver_estimate(&mut main, &mut record, &image, &clock)?;
    for s in appearance.iter_mut().chain(std::iter::once(&mut plain)) {
        deliver_estimate(s, &mut record.clone(), &image, &clock)?;
    }
    let crops = match (&record.camera, opts.keep_crops) {
        (Some(camera), 1..) => {
            robot_crops(&image, camera, &record.masks)?.into_iter().map(|c| (c.id, c.masked, c.plain)).collect()
        }
        _ => Vec::new(),
    };
    Ok(RobotSide { record, image, main, appearance, plain, crops })
}

/// What one gaze trial gave.
#[derive(Debug, Clone)]
pub enum TrialResult {
    /// No standing point showed the target to the wearer.
    NotVisible,
    /// No trigger fired during the dwell.
    NoTrigger {
        /// Triggers outside the dwell.
        off_target: usize,
    },
    /// The trigger's frames gave no glasses crop.
    NoCrop {
        /// Triggers outside the dwell.
        off_target: usize,
    },
    /// Identified.
    Scored(Box<ScoredTrial>),
}

/// A scored trial.
#[derive(Debug, Clone)]
pub struct ScoredTrial {
    /// The outcome (its `scene_index` is 0; the caller sets it).
    pub outcome: TrialOutcome,
    /// Its pairs (one per robot crop).
    pub pairs: Vec<Pair>,
    /// The glasses crops, background masked (only when asked to keep them).
    pub glasses: Vec<RgbImage>,
    /// The wearer's trial.
    pub trial: Trial,
    /// The trigger during the dwell.
    pub trigger: TriggerEvent,
    /// What the shipped session answered.
    pub answer: Answer,
    /// Identification by appearance on the masked crops (`None` without robot crops).
    pub masked: Option<Identification>,
    /// Triggers outside the dwell.
    pub off_target: usize,
}

/// What a gaze trial happens in.
#[derive(Debug, Clone, Copy)]
pub struct TrialContext<'a> {
    /// The scene.
    pub scene: &'a Scene,
    /// Its stamp (the robot frame's; the trial starts there), ns.
    pub stamp_ns: i64,
    /// Its ray caster (for the wearer's truth).
    pub rays: &'a SceneRays,
    /// The glasses' scene camera.
    pub egocam: &'a Egocam,
    /// The wearer.
    pub wearer: &'a WearerSpec,
    /// In a session: the wearer's calibration offset for every pick, `[right, up]` degrees
    /// (`None`: each trial draws its own).
    pub session_offset_deg: Option<[f64; 2]>,
}

/// The first trigger during the dwell, and how many fired outside it. With head compensation, the
/// trigger gets the scene camera's orientation at each sample from `tf` (as `gazepick run` from
/// the log's `/tf`).
pub fn dwell_trigger(
    trial: &Trial,
    tf: &gazepick_core::io::log::TfBuffer,
    opts: &RunOptions,
) -> Result<(Option<TriggerEvent>, usize)> {
    let mut trigger = DwellTrigger::new(trial.camera, opts.dwell)?;
    let (mut on, mut off) = (None, 0);
    for s in &trial.samples {
        let head = head_orientation(tf, opts, GLASSES_FRAME, s.stamp_ns);
        if let Some(e) = trigger.push_oriented(s, head) {
            if on.is_none() && e.stamp_ns >= trial.dwell_ns[0] && e.stamp_ns <= trial.dwell_ns[1] {
                on = Some(e);
            } else {
                off += 1;
            }
        }
    }
    Ok((on, off))
}

fn identification(a: &Answer) -> Option<&Identification> {
    match &a.outcome {
        Outcome::Identified(i) => Some(i),
        Outcome::NoObjects => None,
    }
}

fn distance_of(id: Option<&Identification>, object: usize) -> f32 {
    id.and_then(|i| i.ranking.iter().find(|c| c.id == object)).map_or(f32::INFINITY, |c| c.distance)
}

fn answered(
    session: &mut Session<'_>,
    event: TriggerEvent,
    crops: &[gazepick_core::glasses::crop::GlassesCrop],
) -> Result<Answer> {
    session.add_trigger(event, crops)?.ok_or_else(|| {
        Error::Core(gazepick_core::Error::NoCandidates { message: "the robot estimate was not delivered".into() })
    })
}

/// Gaze trial `j` at ground-truth object `k`: plan, trigger, answer through the shipped path,
/// score against the truth.
pub fn gaze_trial(
    world: &mut World,
    ctx: &TrialContext<'_>,
    robot: &mut RobotSide<'_>,
    k: usize,
    j: u32,
    opts: &IdentifyEvalOptions,
    keep_crops: bool,
) -> Result<TrialResult> {
    let TrialContext { scene, stamp_ns, rays, egocam, wearer, session_offset_deg } = *ctx;
    let count = scene.truth.objects.len();
    let obj =
        scene.truth.objects.get(k).ok_or(Error::NoSuchObject { scene_seed: scene.truth.seed, index: k, count })?;
    let target_estimate = robot.matched(scene, k);
    let seed = trial_seed(scene.truth.seed, obj.id, j);
    let planned =
        plan_trial_with_offset(&scene.layout, &world.catalog, rays, k, wearer, seed, stamp_ns, session_offset_deg);
    let trial = match planned {
        Ok(t) => t,
        Err(gazepick_sim::Error::TargetNotVisible { .. }) => return Ok(TrialResult::NotVisible),
        Err(e) => return Err(e.into()),
    };
    let tf = glasses_tf(&trial, &kept_stamps(&trial, &opts.frames));
    let (on, off_target) = dwell_trigger(&trial, &tf, &opts.run)?;
    let Some(event) = on else { return Ok(TrialResult::NoTrigger { off_target }) };
    let Some(Answered { answer, crops, compute_ms, rendered, located_in_ns }) =
        answer_in_memory(world, ctx, robot, &Planned { trial: &trial, seed, tf: &tf }, event, opts)?
    else {
        return Ok(TrialResult::NoCrop { off_target });
    };
    let by_appearance = match robot.appearance.as_mut() {
        Some(s) => answered(s, event, &crops.crops)?,
        None => answer.clone(),
    };
    let plain = answered(&mut robot.plain, event, &crops.crops)?;
    let (im, ip) = (identification(&by_appearance), identification(&plain));
    let ids = robot.object_ids();
    let pairs: Vec<Pair> = ids
        .iter()
        .map(|&id| Pair {
            masked: distance_of(im, id),
            plain: distance_of(ip, id),
            same: Some(id) == target_estimate,
            scene_index: 0,
        })
        .collect();
    let best_both = ids
        .iter()
        .zip(&pairs)
        .map(|(&id, p)| (id, (p.masked + p.plain) / 2.0))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|b| b.0);
    let trigger_frame = crops.frames.iter().rev().find(|f| f.stamp_ns <= event.stamp_ns);
    let snapping = opts.run.crops.snap.enabled() && robot.main.background().is_some();
    let truth = trigger_frame.map(|f| gaze_truth(scene, obj.id, f, &rendered, snapping)).unwrap_or_default();
    let localized = match (&opts.run.localize, &answer.localized, located_in_ns) {
        (Some(_), Some(l), Some(stamp_ns)) => {
            // The glasses' pose where they were localised (the fixation's frame before the trigger).
            let truth = trial.head.base_from_glasses(trial.t_of(stamp_ns));
            let best = identification(&answer).map(|i| i.best.id);
            let view = LocalizeView { robot, ids: &ids, pairs: &pairs, camera: &egocam.camera };
            Some(localize_outcome(l, &view, &truth, best, compute_ms))
        }
        _ => None,
    };
    let glasses_images = if keep_crops { kept_glasses(&crops.crops, robot, opts) } else { Vec::new() };
    let outcome = TrialOutcome {
        scene_index: 0,
        scene_seed: scene.truth.seed,
        trial_seed: seed,
        target: obj.name.clone(),
        visible_fraction: obj.visible_fraction,
        lookalikes: scene
            .truth
            .objects
            .iter()
            .filter(|o| o.id != obj.id && o.family.is_some() && o.family == obj.family)
            .count(),
        target_estimate,
        glasses_crops: crops.crops.len(),
        best_masked: im.map(|x| x.best.id),
        best_plain: ip.map(|x| x.best.id),
        best_both,
        picked_masked: im.and_then(|x| {
            (0..count)
                .find(|&q| robot.matched(scene, q) == Some(x.best.id))
                .map(|q| scene.truth.objects[q].name.clone())
        }),
        unsure_masked: im.is_none_or(|x| x.unsure.is_some()),
        confidence_masked: im.map_or(0.0, |x| x.confidence),
        trigger_delay_ms: (event.stamp_ns - trial.dwell_ns[0]) as f64 / 1e6,
        gaze_hit: truth.hit,
        gaze_to_target_px: truth.to_target_px,
        gaze_nearest: truth.nearest,
        snapped: truth.snapped,
        snap_hit: truth.snap_hit,
        localized,
        best: identification(&answer).map(|i| i.best.id),
        probability: answer.probability,
        features: answer.features,
        picked: matches!(answer.action, gazepick_core::session::Action::Pick { .. }),
        pick: 0,
        true_offset_deg: trial.calibration_offset_deg,
        gaze_offset: answer.gaze_offset,
        offset_learned: answer.offset_learned,
    };
    let masked = im.cloned();
    Ok(TrialResult::Scored(Box::new(ScoredTrial {
        outcome,
        pairs,
        glasses: glasses_images,
        trial,
        trigger: event,
        answer,
        masked,
        off_target,
    })))
}

/// A planned trial: the wearer's, its seed, the glasses' poses as a log's `/tf` carries them.
#[derive(Clone, Copy)]
struct Planned<'a> {
    trial: &'a Trial,
    seed: u64,
    tf: &'a TfBuffer,
}

/// A trigger answered through the shipped path.
struct Answered {
    answer: Answer,
    crops: TriggerCrops,
    /// Wall time of answering, less the rendering, ms.
    compute_ms: f64,
    /// The renders' instance ids.
    rendered: Vec<RenderedIds>,
    /// The stamp of the frame the glasses were localised in.
    located_in_ns: Option<i64>,
}

/// Answer `event` of `trial` with the main session, the glasses frames rendered on demand and
/// gravity from `tf` turned by the IMU's error. `None` when the trigger's frames gave no crop.
fn answer_in_memory(
    world: &mut World,
    ctx: &TrialContext<'_>,
    robot: &mut RobotSide<'_>,
    planned: &Planned<'_>,
    event: TriggerEvent,
    opts: &IdentifyEvalOptions,
) -> Result<Option<Answered>> {
    let Planned { trial, seed, tf } = *planned;
    let wearer = ctx.wearer;
    let ego = EgoOptions { max_subframes: wearer.max_subframes, rgb_noise: wearer.rgb_noise, ..EgoOptions::default() };
    let mut frames = SimFrames::new(world, ctx.egocam, ctx.scene, trial, seed, opts.frames, ego);
    // The IMU: gravity from the pose on TF, turned by a small random rotation.
    let mut rng = SplitMix64::new(seed ^ 0x6a7);
    let noise = glam::DVec3::new(rng.normal(), rng.normal(), rng.normal()) * opts.gravity_noise_deg.to_radians();
    let imu = glam::DMat3::from_axis_angle(noise.try_normalize().unwrap_or(glam::DVec3::X), noise.length());
    let base_frame = opts.run.log.base_frame.as_str();
    let gravity_at = |stamp: i64| {
        let g = gravity_from_tf(tf, base_frame, GLASSES_FRAME, stamp)?;
        Some(if opts.gravity_noise_deg == 0.0 { g } else { imu * g })
    };
    let clock = clock_ms();
    let t0 = clock();
    let mut input = GlassesInput { frames: &mut frames, gaze: &trial.samples, gravity_at: &gravity_at };
    let triggered = answer_trigger(&mut robot.main, &mut input, event, &opts.run, &clock);
    let compute_ms = clock() - t0 - frames.render_ms;
    if let Some(e) = frames.error.take() {
        return Err(e.into());
    }
    let rendered = std::mem::take(&mut frames.rendered);
    let triggered = triggered?;
    let (crops, located_in_ns) = (triggered.crops, triggered.located_in_ns);
    let unanswered = |message: String| Error::Core(gazepick_core::Error::NoCandidates { message });
    match triggered.outcome {
        TriggerOutcome::Answered(a) => {
            Ok(Some(Answered { answer: a.answer, crops, compute_ms, rendered, located_in_ns }))
        }
        TriggerOutcome::Skipped(_) if crops.crops.is_empty() => Ok(None),
        TriggerOutcome::Skipped(s) => Err(unanswered(s.reason)),
        TriggerOutcome::Waiting(..) => Err(unanswered("trigger left waiting for an estimate".into())),
    }
}

/// What the gaze was on at the trigger frame, read off its render.
#[derive(Debug, Default)]
struct GazeTruth {
    hit: Option<String>,
    to_target_px: Option<f32>,
    nearest: Option<String>,
    snapped: bool,
    snap_hit: Option<String>,
}

fn gaze_truth(scene: &Scene, target_id: u32, f: &FrameCrop, rendered: &[RenderedIds], snapping: bool) -> GazeTruth {
    let Some(r) = rendered.iter().rev().find(|r| r.stamp_ns == f.stamp_ns).map(|r| &r.frame) else {
        return GazeTruth::default();
    };
    let name_of = |id: Option<u32>| scene.truth.objects.iter().find(|o| Some(o.id) == id).map(|o| o.name.clone());
    let truth_ids: Vec<u32> = scene.truth.objects.iter().map(|o| o.id).collect();
    GazeTruth {
        hit: name_of(r.id_at(f.gaze_px.x, f.gaze_px.y)),
        to_target_px: nearest_pixel(r, target_id, f.gaze_px),
        nearest: name_of(nearest_object(r, f.gaze_px, &truth_ids)),
        snapped: matches!(f.snap, gazepick_core::glasses::snap::Snap::Moved { .. }),
        snap_hit: snapping.then(|| f.snap.point(f.gaze_px)).and_then(|p| name_of(r.id_at(p.x, p.y))),
    }
}

/// The glasses crops as the matching saw them: the table masked out when the protocol masks it.
fn kept_glasses(
    crops: &[gazepick_core::glasses::crop::GlassesCrop],
    robot: &RobotSide<'_>,
    opts: &IdentifyEvalOptions,
) -> Vec<RgbImage> {
    crops
        .iter()
        .map(|c| {
            let img = &c.image;
            let fg = robot
                .main
                .background()
                .filter(|_| opts.run.glasses_background)
                .map(|m| m.foreground(img, MIN_FOREGROUND));
            let whole = BoxPx { u0: 0, v0: 0, u1: img.width_px, v1: img.height_px };
            match fg {
                Some(fg) => img.cut(whole, |u, v| fg.get((v * img.width_px + u) as usize).copied().unwrap_or(true)),
                None => img.clone(),
            }
        })
        .collect()
}

/// What the localisation outcome is scored with.
struct LocalizeView<'a> {
    robot: &'a RobotSide<'a>,
    ids: &'a [usize],
    pairs: &'a [Pair],
    camera: &'a gazepick_core::base::camera::CameraModel,
}

/// The session's localisation against the truth (`truth`: the glasses' true pose at the trigger
/// frame); `best` is the session's answer (with the gaze's geometry when a pose was found, by
/// appearance otherwise).
fn localize_outcome(
    l: &Located,
    view: &LocalizeView<'_>,
    truth: &glam::DAffine3,
    best: Option<usize>,
    compute_ms: f64,
) -> LocalizeOutcome {
    let centres: Vec<glam::DVec3> =
        view.robot.main.view().map_or_else(Vec::new, |v| v.objects.iter().map(|o| o.superquadric.center_m).collect());
    let reprojection = |p: &GlassesPose| reprojection_px(&p.base_from_camera, truth, &centres, view.camera);
    let candidates = view
        .ids
        .iter()
        .zip(view.pairs)
        .enumerate()
        .map(|(k, (&id, p))| {
            let g = l.gaze.get(k).copied().flatten();
            Candidate {
                id,
                masked: p.masked,
                plain: p.plain,
                gaze_px: g.map(|g| g.distance_px),
                centre_px: g.map(|g| g.centre_distance_px),
                spread_px: g.map(|g| g.spread_px),
            }
        })
        .collect();
    let (position_error_m, direction_error_deg) = match &l.pose {
        Some(p) => {
            let f = (p.base_from_camera.matrix3 * glam::DVec3::Z).dot(truth.matrix3 * glam::DVec3::Z);
            (
                Some(p.base_from_camera.translation.distance(truth.translation)),
                Some(f.clamp(-1.0, 1.0).acos().to_degrees()),
            )
        }
        None => (None, None),
    };
    let alternatives = l
        .alternatives
        .iter()
        .map(|a| AlternativeOutcome {
            score: a.pose.score,
            matches: a.pose.matches.len(),
            rms_px: a.pose.rms_px,
            fit: a.fit,
            position_error_m: a.pose.base_from_camera.translation.distance(truth.translation),
            reprojection_px: reprojection(&a.pose),
            gaze_px: a.gaze.iter().map(|g| g.map(|g| g.distance_px)).collect(),
        })
        .collect();
    LocalizeOutcome {
        alternatives,
        blobs: l.blobs,
        reprojection_px: l.pose.as_ref().and_then(reprojection),
        pose: l.pose.clone(),
        position_error_m,
        direction_error_deg,
        candidates,
        best,
        compute_ms,
    }
}
