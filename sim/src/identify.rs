//! The paper's identification protocol (§6.2.2) on generated scenes, end to end: robot frame ->
//! estimate -> superquadric masks and crops -> embeddings; each object gazed at in turn by a
//! simulated wearer -> dwell trigger on the measured gaze -> glasses crops rendered around the gaze
//! -> identification. Scored against the ground truth: top-1 among the objects on the table with
//! and without the masks, and the paper's Table 4 pair metrics.
//!
//! The trial of an object is scored on the first trigger that fires during the wearer's dwell on
//! it; triggers on room points while walking are counted, not scored (the paper's intention
//! module is external and would not fire there).

use gazepick_core::camera::CameraModel;
use gazepick_core::embed::TableColourModel;
use gazepick_core::embed::{squared_distance, CropView, Embedder, Embedding};
use gazepick_core::estimate::{estimate_scene, EstimateOptions, SceneEstimate};
use gazepick_core::identify::{identify, Identification, IdentifyOptions};
use gazepick_core::localize::{locate_gaze, GazeScene, GlassesPose, LocateOptions};
use gazepick_core::project::{
    depth_in_same_camera, estimate_masks, robot_crops, table_colour_model, MaskOptions, RgbImage,
};
use gazepick_core::rng::SplitMix64;
use gazepick_core::snap::{snap_in_region, Snap};
use gazepick_core::trigger::{
    gaze_at_frame, glasses_crop_box, trigger_frames, DwellOptions, DwellTrigger, GlassesCropOptions, IntentTrigger,
    TriggerEvent,
};
use glam::DVec2;
use serde::Serialize;

use crate::egocam::{EgoOptions, Egocam, Shot};
use crate::error::{Error, Result};
use crate::eval::{matched_estimate, scene_cloud};
use crate::scene::{scene_seed, Scene, World};
use crate::spec::SceneSpec;
use crate::wearer::{plan_trial, SceneRays, Trial};

/// Options of the protocol.
#[derive(Debug, Clone)]
pub struct IdentifyEvalOptions {
    /// The robot stage.
    pub estimate: EstimateOptions,
    /// Masks and crops.
    pub masks: MaskOptions,
    /// The trigger.
    pub dwell: DwellOptions,
    /// Glasses crops per trigger.
    pub crops: GlassesCropOptions,
    /// Identification.
    pub identify: IdentifyOptions,
    /// Trials per object (each from another random standing point).
    pub trials_per_object: u32,
    /// Keep the crops of the first this many scored trials in the report (for inspection).
    pub keep_crops: usize,
    /// Mask the glasses crops' table background with the robot's table colour model.
    pub glasses_background: bool,
    /// Give the trigger the glasses' orientation (head-motion compensation).
    pub head_compensation: bool,
    /// Localise the glasses against the robot's objects in the trigger frame and weigh how far
    /// the gaze is from each object's outline ([`gazepick_core::localize`]); `None`: off.
    pub localize: Option<LocalizeEval>,
}

/// Options of the localisation step of the protocol.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalizeEval {
    /// The step ([`gazepick_core::localize::locate_gaze`]); its crop side is the protocol's.
    pub locate: LocateOptions,
    /// The IMU's gravity error, standard deviation per axis, degrees.
    pub gravity_noise_deg: f64,
}

impl Default for LocalizeEval {
    fn default() -> Self {
        Self { locate: LocateOptions::default(), gravity_noise_deg: 0.5 }
    }
}

/// One robot object as the localisation step saw it.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Candidate {
    /// Estimate id.
    pub id: usize,
    /// Fused distance with the masked robot crop.
    pub masked: f32,
    /// With the plain robot crop.
    pub plain: f32,
    /// Distance from the gaze to its projected outline, px (`None`: not localised or not in view).
    pub gaze_px: Option<f64>,
    /// Distance from the gaze to the centroid of its projected visible part, px.
    pub centre_px: Option<f64>,
    /// Size of that visible part (RMS radius), px.
    pub spread_px: Option<f64>,
}

/// One of the pose search's hypotheses in one trial, against the truth.
#[derive(Debug, Clone, Serialize)]
pub struct AlternativeOutcome {
    /// Its appearance agreement score.
    pub score: f64,
    /// Blobs it explains.
    pub matches: usize,
    /// RMS reprojection error of those, px.
    pub rms_px: f64,
    /// How its objects' outlines cover the frame's objects.
    pub fit: gazepick_core::localize::SilhouetteFit,
    /// Its position error against the true eye position, m.
    pub position_error_m: f64,
    /// Its image-space error ([`reprojection_px`]), px.
    pub reprojection_px: Option<f64>,
    /// Per robot object (as `candidates`), the gaze's distance to its visible part, px.
    pub gaze_px: Vec<Option<f64>>,
}

/// What the localisation step did in one trial.
#[derive(Debug, Clone, Serialize)]
pub struct LocalizeOutcome {
    /// Object blobs found in the trigger frame.
    pub blobs: usize,
    /// The pose, when one was found.
    pub pose: Option<GlassesPose>,
    /// Its position error against the true eye position, m.
    pub position_error_m: Option<f64>,
    /// Its viewing-direction error, degrees.
    pub direction_error_deg: Option<f64>,
    /// Its image-space error ([`reprojection_px`]): how far the objects' centres land from where
    /// the true pose puts them, median over the objects in view, px.
    pub reprojection_px: Option<f64>,
    /// Each robot object's distances.
    pub candidates: Vec<Candidate>,
    /// The answer with the geometric term.
    pub best: Option<usize>,
    /// The pose search's best hypotheses ([`LocateOptions::alternatives`]), best first.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub alternatives: Vec<AlternativeOutcome>,
    /// Wall time of the step (blobs, their embeddings, the pose, the gaze geometry), ms.
    pub compute_ms: f64,
}

impl Default for IdentifyEvalOptions {
    fn default() -> Self {
        Self {
            estimate: EstimateOptions::default(),
            masks: MaskOptions::default(),
            dwell: DwellOptions::default(),
            crops: GlassesCropOptions::default(),
            identify: IdentifyOptions::default(),
            trials_per_object: 1,
            keep_crops: 0,
            glasses_background: true,
            head_compensation: true,
            localize: None,
        }
    }
}

/// One scored trial.
#[derive(Debug, Clone, Serialize)]
pub struct TrialOutcome {
    /// Scene index in the run.
    pub scene_index: usize,
    /// Scene seed.
    pub scene_seed: u64,
    /// Trial seed.
    pub trial_seed: u64,
    /// The gazed object's catalog name.
    pub target: String,
    /// Its ground-truth visible fraction in the robot view.
    pub visible_fraction: f64,
    /// Other objects of its look-alike family on the table.
    pub lookalikes: usize,
    /// The estimate's object matched to the target (`None`: the robot missed it).
    pub target_estimate: Option<usize>,
    /// Glasses crops used.
    pub glasses_crops: usize,
    /// Chosen with masks (best candidate, even if unsure).
    pub best_masked: Option<usize>,
    /// Chosen with plain crops.
    pub best_plain: Option<usize>,
    /// Chosen by the mean of the masked and the plain crop's distances.
    pub best_both: Option<usize>,
    /// The catalog name of the object the masked answer is (the ground-truth object whose
    /// estimate it picked; `None` when the pick matches no object), for confusion tables.
    pub picked_masked: Option<String>,
    /// Whether the masked answer was "unsure".
    pub unsure_masked: bool,
    /// Confidence of the masked answer.
    pub confidence_masked: f32,
    /// Trigger delay after the dwell began, ms.
    pub trigger_delay_ms: f64,
    /// What the measured gaze hits in the trigger frame's render: the catalog name of the object
    /// under it (`None`: table or room). A diagnostic of the gaze error, not used to identify.
    pub gaze_hit: Option<String>,
    /// Distance from the measured gaze to the nearest pixel of the target in the trigger frame's
    /// crop, px (0 when on it; `None` when the target is not in the crop).
    pub gaze_to_target_px: Option<f32>,
    /// The object whose pixels in the trigger frame's render are nearest to the measured gaze (the
    /// catalog name; `None`: no object in the rendered region). How often this is the target is
    /// the ceiling of any pick by where the gaze lands alone; a diagnostic, not used to identify.
    pub gaze_nearest: Option<String>,
    /// Whether gaze snapping moved the trigger frame's crop centre.
    pub snapped: bool,
    /// With snapping on, what the trigger frame's crop centre hits (the catalog name; `None`:
    /// table or room).
    pub snap_hit: Option<String>,
    /// The localisation step ([`IdentifyEvalOptions::localize`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub localized: Option<LocalizeOutcome>,
}

/// The crops of one scored trial, for inspection.
#[derive(Debug, Clone)]
pub struct TrialCrops {
    /// Index into [`IdentifyReport::outcomes`].
    pub outcome: usize,
    /// The glasses crops.
    pub glasses: Vec<RgbImage>,
    /// Robot crops: (object id, masked, plain).
    pub robot: Vec<(usize, RgbImage, RgbImage)>,
}

/// A same/different pair (glasses trial vs one robot crop) for the Table 4 metrics.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Pair {
    /// Fused squared distance with masked robot crops.
    pub masked: f32,
    /// With plain robot crops.
    pub plain: f32,
    /// Whether the robot crop shows the gazed object.
    pub same: bool,
}

/// Pair-classification metrics at one threshold (distance `<` threshold means "same").
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct PairMetrics {
    /// The threshold.
    pub threshold: f32,
    /// Accuracy.
    pub accuracy: f64,
    /// Precision.
    pub precision: f64,
    /// Recall.
    pub recall: f64,
    /// F1.
    pub f1: f64,
}

/// Metrics at threshold `t`.
pub fn pair_metrics(pairs: &[(f32, bool)], t: f32) -> PairMetrics {
    let (mut tp, mut fp, mut tn, mut fn_) = (0u64, 0u64, 0u64, 0u64);
    for &(d, same) in pairs {
        match (d < t, same) {
            (true, true) => tp += 1,
            (true, false) => fp += 1,
            (false, false) => tn += 1,
            (false, true) => fn_ += 1,
        }
    }
    let ratio = |a: u64, b: u64| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    let precision = ratio(tp, tp + fp);
    let recall = ratio(tp, tp + fn_);
    let f1 = if precision + recall > 0.0 { 2.0 * precision * recall / (precision + recall) } else { 0.0 };
    PairMetrics { threshold: t, accuracy: ratio(tp + tn, tp + tn + fp + fn_), precision, recall, f1 }
}

/// The threshold in `[0.1, 2]` (steps of 0.005) with the best F1 (ties: the lower threshold).
pub fn best_threshold(pairs: &[(f32, bool)]) -> PairMetrics {
    (0..=380).map(|k| pair_metrics(pairs, 0.1 + 0.005 * k as f32)).fold(PairMetrics::default(), |best, m| {
        if m.f1 > best.f1 {
            m
        } else {
            best
        }
    })
}

/// What the protocol found.
#[derive(Debug, Clone, Default, Serialize)]
pub struct IdentifyReport {
    /// Scenes.
    pub scenes: usize,
    /// Trials planned (objects x trials per object).
    pub planned: usize,
    /// Trials whose target no standing point showed to the wearer.
    pub not_visible: usize,
    /// Trials where no trigger fired during the dwell.
    pub no_trigger: usize,
    /// Trials where the trigger's frames gave no glasses crop (gaze outside the image).
    pub no_crop: usize,
    /// Triggers that fired outside the dwell (room points while walking or after).
    pub off_target_triggers: usize,
    /// Scored trials.
    pub outcomes: Vec<TrialOutcome>,
    /// Pairs for the Table 4 metrics.
    #[serde(skip)]
    pub pairs: Vec<Pair>,
    /// Crops of the first scored trials ([`IdentifyEvalOptions::keep_crops`]).
    #[serde(skip)]
    pub crops: Vec<TrialCrops>,
    /// Seconds in: scene generation, robot side (estimate, masks, robot embeddings), glasses side
    /// (trials, trigger, egocentric renders, glasses embeddings, identification).
    pub seconds: [f64; 3],
}

impl IdentifyReport {
    /// Scored trials.
    pub fn trials(&self) -> usize {
        self.outcomes.len()
    }
    /// Top-1 accuracy with masks over the scored trials.
    pub fn top1(&self) -> f64 {
        self.rate(|o| o.target_estimate.is_some() && o.best_masked == o.target_estimate)
    }
    /// Top-1 accuracy with plain crops.
    pub fn top1_no_mask(&self) -> f64 {
        self.rate(|o| o.target_estimate.is_some() && o.best_plain == o.target_estimate)
    }
    /// Top-1 with the masked and plain crops' distances averaged.
    pub fn top1_both(&self) -> f64 {
        self.rate(|o| o.target_estimate.is_some() && o.best_both == o.target_estimate)
    }
    /// Top-1 with the localisation step's geometric term (`None` when it was off).
    pub fn top1_localized(&self) -> Option<f64> {
        self.outcomes.iter().any(|o| o.localized.is_some()).then(|| {
            self.rate(|o| o.target_estimate.is_some() && o.localized.as_ref().and_then(|l| l.best) == o.target_estimate)
        })
    }
    /// Median wall time of the localisation step per trial, ms (`None` when it was off).
    pub fn localize_ms_median(&self) -> Option<f64> {
        let mut t: Vec<f64> = self.outcomes.iter().filter_map(|o| o.localized.as_ref().map(|l| l.compute_ms)).collect();
        t.sort_by(f64::total_cmp);
        t.get(t.len() / 2).copied()
    }
    /// Median image-space error of the chosen glasses poses ([`LocalizeOutcome::reprojection_px`]),
    /// px (`None` when no pose was found or the step was off).
    pub fn reprojection_px_median(&self) -> Option<f64> {
        let mut r: Vec<f64> =
            self.outcomes.iter().filter_map(|o| o.localized.as_ref().and_then(|l| l.reprojection_px)).collect();
        r.sort_by(f64::total_cmp);
        r.get(r.len() / 2).copied()
    }
    /// [`IdentifyReport::top1_localized`] over the trials whose target is one of `names`.
    pub fn top1_localized_of(&self, names: &[String]) -> Option<f64> {
        let of: Vec<&TrialOutcome> = self.outcomes.iter().filter(|o| names.contains(&o.target)).collect();
        let localized: Vec<&LocalizeOutcome> = of.iter().filter_map(|o| o.localized.as_ref()).collect();
        (!localized.is_empty()).then(|| {
            let right = of
                .iter()
                .filter(|o| {
                    o.target_estimate.is_some() && o.localized.as_ref().and_then(|l| l.best) == o.target_estimate
                })
                .count();
            right as f64 / of.len().max(1) as f64
        })
    }
    /// Share of scored trials whose glasses were localised.
    pub fn localized_share(&self) -> f64 {
        self.rate(|o| o.localized.as_ref().is_some_and(|l| l.pose.is_some()))
    }
    /// Share of scored trials whose measured gaze is nearest to the target in the trigger frame's
    /// render ([`TrialOutcome::gaze_nearest`]): what a pick by the gaze's position alone, with a
    /// perfect view of the scene, would score. Over the rendered region: the whole frame with
    /// localisation on, the crop's surroundings otherwise (then only the objects there compete).
    pub fn gaze_nearest_target(&self) -> f64 {
        self.rate(|o| o.gaze_nearest.as_deref() == Some(o.target.as_str()))
    }
    /// Share of scored trials answered "unsure" (masked).
    pub fn unsure(&self) -> f64 {
        self.rate(|o| o.unsure_masked)
    }
    /// Among the sure answers, the share that is right.
    pub fn sure_precision(&self) -> f64 {
        let sure: Vec<&TrialOutcome> = self.outcomes.iter().filter(|o| !o.unsure_masked).collect();
        let right = sure.iter().filter(|o| o.target_estimate.is_some() && o.best_masked == o.target_estimate).count();
        right as f64 / sure.len().max(1) as f64
    }
    /// Top-1 with masks over the scored trials whose target is one of `names`, and how many.
    pub fn top1_of(&self, names: &[String]) -> (f64, usize) {
        self.top1_where(|o| names.contains(&o.target))
    }
    /// Top-1 (masked) over the trials that `keep`, and how many those are.
    pub fn top1_where(&self, keep: impl Fn(&TrialOutcome) -> bool) -> (f64, usize) {
        let of: Vec<&TrialOutcome> = self.outcomes.iter().filter(|o| keep(o)).collect();
        let right = of.iter().filter(|o| o.target_estimate.is_some() && o.best_masked == o.target_estimate).count();
        (right as f64 / of.len().max(1) as f64, of.len())
    }
    fn rate(&self, f: impl Fn(&TrialOutcome) -> bool) -> f64 {
        self.outcomes.iter().filter(|o| f(o)).count() as f64 / self.outcomes.len().max(1) as f64
    }
    /// Table 4 pair metrics at the best-F1 threshold: (masked, plain).
    pub fn pair_metrics(&self) -> (PairMetrics, PairMetrics) {
        let m: Vec<(f32, bool)> = self.pairs.iter().map(|p| (p.masked, p.same)).collect();
        let p: Vec<(f32, bool)> = self.pairs.iter().map(|p| (p.plain, p.same)).collect();
        (best_threshold(&m), best_threshold(&p))
    }
}

/// The robot side of one scene: estimate and embeddings of both crop variants.
#[derive(Debug, Clone)]
pub struct RobotSide {
    /// The estimate (superquadrics in `base`).
    pub estimate: SceneEstimate,
    /// (object id, masked embedding, plain embedding)
    pub objects: Vec<(usize, Embedding, Embedding)>,
    /// (object id, masked crop, plain crop); kept only with [`IdentifyEvalOptions::keep_crops`].
    pub crops: Vec<(usize, RgbImage, RgbImage)>,
    /// Table-vs-object colours, for the glasses crops' background and gaze snapping.
    pub background: Option<TableColourModel>,
}

impl RobotSide {
    /// The estimate's object matched to ground-truth object `k` (centre within
    /// [`crate::eval::MATCH_RADIUS_M`]) that has a crop.
    pub fn matched(&self, scene: &Scene, k: usize) -> Option<usize> {
        let c = scene.truth.objects.get(k)?.superquadric.center_m;
        matched_estimate(&self.estimate, c).map(|e| e.id).filter(|id| self.objects.iter().any(|o| o.0 == *id))
    }
}

/// Estimate a generated scene and embed its crops.
pub fn robot_side(scene: &Scene, embedder: &dyn Embedder, opts: &IdentifyEvalOptions) -> Result<RobotSide> {
    let cloud = scene_cloud(scene)?;
    let estimate = estimate_scene(&cloud, &opts.estimate)?;
    let camera = &scene.layout.camera;
    let camera_from_base = scene.layout.base_from_camera.inverse();
    let depth = depth_in_same_camera(&estimate, &cloud, camera)?;
    let masks = estimate_masks(&estimate, camera, &camera_from_base, Some(&depth), &opts.masks)?;
    let rgb = RgbImage::new(scene.frame.width_px, scene.frame.height_px, scene.rgb.clone())?;
    let background = if opts.glasses_background || opts.crops.snap.enabled() || opts.localize.is_some() {
        table_colour_model(&rgb, &depth, &estimate, &masks)
    } else {
        None
    };
    let crops = robot_crops(&rgb, camera, &masks)?;
    let views: Vec<CropView<'_>> = crops
        .iter()
        .flat_map(|c| [CropView { image: &c.masked, mask: Some(&c.mask) }, CropView::whole(&c.plain)])
        .collect();
    let e = embedder.embed_all(&views)?;
    let objects =
        crops.iter().zip(e.chunks_exact(2)).map(|(c, pair)| (c.id, pair[0].clone(), pair[1].clone())).collect();
    let crops =
        if opts.keep_crops > 0 { crops.into_iter().map(|c| (c.id, c.masked, c.plain)).collect() } else { Vec::new() };
    Ok(RobotSide { estimate, objects, crops, background })
}

/// The first trigger during the dwell, and how many fired outside it. With `head`, the trigger
/// gets the scene camera's orientation at each sample (what the glasses' IMU gives).
pub fn dwell_trigger(trial: &Trial, opts: &DwellOptions, head: bool) -> Result<(Option<TriggerEvent>, usize)> {
    let mut trigger = DwellTrigger::new(trial.camera, *opts)?;
    let (mut on, mut off) = (None, 0);
    for s in &trial.samples {
        let q = head.then(|| glam::DQuat::from_mat3(&trial.head.base_from_glasses(trial.t_of(s.stamp_ns)).matrix3));
        if let Some(e) = trigger.push_oriented(s, q) {
            if on.is_none() && e.stamp_ns >= trial.dwell_ns[0] && e.stamp_ns <= trial.dwell_ns[1] {
                on = Some(e);
            } else {
                off += 1;
            }
        }
    }
    Ok((on, off))
}

/// The seeds of scenes `0..count` of a run from `seed` (scene `i` has `scene_seed(seed, i)`).
pub fn scene_seeds(seed: u64, count: usize) -> Vec<u64> {
    (0..count as u64).map(|i| scene_seed(seed, i)).collect()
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
    /// Identification with masked robot crops (`None` without robot crops).
    pub masked: Option<Identification>,
    /// Triggers outside the dwell.
    pub off_target: usize,
}

/// What a gaze trial happens in.
#[derive(Debug, Clone, Copy)]
pub struct TrialContext<'a> {
    /// The scene.
    pub scene: &'a Scene,
    /// Its ray caster (for the wearer's truth).
    pub rays: &'a SceneRays,
    /// The robot side of it.
    pub robot: &'a RobotSide,
    /// The glasses' scene camera.
    pub egocam: &'a Egocam,
    /// The wearer.
    pub wearer: &'a crate::wearer::WearerSpec,
}

/// Gaze trial `j` at ground-truth object `k`: plan, trigger, render the trigger's glasses crops,
/// identify against the robot side.
pub fn gaze_trial(
    world: &mut World,
    ctx: &TrialContext<'_>,
    k: usize,
    j: u32,
    embedder: &dyn Embedder,
    opts: &IdentifyEvalOptions,
    keep_crops: bool,
) -> Result<TrialResult> {
    let TrialContext { scene, rays, robot, egocam, wearer: spec_wearer } = *ctx;
    let Some(obj) = scene.truth.objects.get(k) else {
        return Err(Error::ImpossibleSpec { spec: "trial".into(), reason: format!("no object {k} in the scene") });
    };
    let target_estimate = robot.matched(scene, k);
    let ego_options = EgoOptions {
        max_subframes: spec_wearer.max_subframes,
        rgb_noise: spec_wearer.rgb_noise,
        ..EgoOptions::default()
    };
    let trial_seed =
        SplitMix64::new(scene.truth.seed ^ (u64::from(obj.id) << 32) ^ (u64::from(j) << 48) ^ 0x1d).next_u64();
    let trial = match plan_trial(&scene.layout, &world.catalog, rays, k, spec_wearer, trial_seed, 1_000_000_000) {
        Ok(t) => t,
        Err(Error::TargetNotVisible { .. }) => return Ok(TrialResult::NotVisible),
        Err(e) => return Err(e),
    };
    let (on, off_target) = dwell_trigger(&trial, &opts.dwell, opts.head_compensation)?;
    let Some(event) = on else { return Ok(TrialResult::NoTrigger { off_target }) };
    let mut glasses: Vec<Embedding> = Vec::new();
    let mut glasses_images = Vec::new();
    let (mut gaze_hit, mut gaze_to_target_px, mut snapped, mut snap_hit) = (None, None, false, None);
    let mut gaze_nearest = None;
    let frames = trigger_frames(&event, &trial.frame_stamps_ns, &opts.crops);
    let trigger_stamp = frames.iter().copied().filter(|&s| s <= event.stamp_ns).max();
    // The whole trigger frame and its gaze, for the localisation step.
    let mut whole: Option<(i64, DVec2, RgbImage)> = None;
    for stamp in frames {
        let Some(gaze) = gaze_at_frame(&trial.samples, stamp, opts.crops.gaze_window_ms) else { continue };
        let (w, h) = (egocam.camera.width_px, egocam.camera.height_px);
        // With snapping, a region wide enough for any snapped crop is rendered and the crop cut
        // from it around the snapped point.
        let snap = opts.crops.snap.enabled().then_some(robot.background.as_ref()).flatten();
        let reach = snap.map_or(0, |_| opts.crops.snap.reach_px());
        let Ok(wide) = glasses_crop_box(w, h, gaze, opts.crops.side_px + 2 * reach) else { continue };
        let full = opts.localize.is_some() && robot.background.is_some() && Some(stamp) == trigger_stamp;
        let shot = Shot {
            layout: &scene.layout,
            trial: &trial,
            stamp_ns: stamp,
            region: if full { None } else { Some(wide.to_array()) },
            noise_seed: trial_seed ^ stamp as u64,
        };
        let mut f = egocam.render(world, &shot, &ego_options)?;
        let mut wide_img = RgbImage::new(f.width_px, f.height_px, std::mem::take(&mut f.rgb))?;
        if full {
            let frame = std::mem::replace(&mut wide_img, RgbImage::new(0, 0, Vec::new())?);
            wide_img = frame.cut(wide, |_, _| true);
            whole = Some((stamp, gaze, frame));
        }
        let origin = [wide.u0, wide.v0];
        let name_at = |p: glam::DVec2| {
            let hit = f.id_at(p.x, p.y);
            scene.truth.objects.iter().find(|o| Some(o.id) == hit).map(|o| o.name.clone())
        };
        let s = snap.map_or(Snap::Kept, |m| snap_in_region(&wide_img, origin, gaze, m, &opts.crops.snap));
        let centre = s.point(gaze);
        if stamp <= event.stamp_ns {
            // The last frame at or before the trigger is the trigger frame.
            gaze_hit = name_at(gaze);
            gaze_to_target_px = nearest_pixel(&f, obj.id, gaze);
            let ids: Vec<u32> = scene.truth.objects.iter().map(|o| o.id).collect();
            gaze_nearest = nearest_object(&f, gaze, &ids)
                .and_then(|id| scene.truth.objects.iter().find(|o| o.id == id))
                .map(|o| o.name.clone());
            snapped = matches!(s, Snap::Moved { .. });
            snap_hit = snap.and_then(|_| name_at(centre));
        }
        let b = glasses_crop_box(w, h, centre, opts.crops.side_px)?;
        let img = wide_img.cut(relative_box(b, wide), |_, _| true);
        let fg = robot
            .background
            .as_ref()
            .filter(|_| opts.glasses_background)
            .map(|m| m.foreground(&img, gazepick_core::session::MIN_FOREGROUND));
        glasses.push(embedder.embed(CropView { image: &img, mask: fg.as_deref() })?);
        // The tighter crop is cut from this one (it lies inside it: both are centred on the same
        // point and shifted into the frame the same way).
        for side in opts.crops.sides_px().skip(1) {
            let zoomed = img.cut(relative_box(glasses_crop_box(w, h, centre, side)?, b), |_, _| true);
            let zfg = robot
                .background
                .as_ref()
                .filter(|_| opts.glasses_background)
                .map(|m| m.foreground(&zoomed, gazepick_core::session::MIN_FOREGROUND));
            glasses.push(embedder.embed(CropView { image: &zoomed, mask: zfg.as_deref() })?);
        }
        if keep_crops {
            let whole = gazepick_core::project::BoxPx { u0: 0, v0: 0, u1: img.width_px, v1: img.height_px };
            glasses_images.push(match &fg {
                Some(fg) => img.cut(whole, |u, v| fg.get((v * img.width_px + u) as usize).copied().unwrap_or(true)),
                None => img,
            });
        }
    }
    if glasses.is_empty() {
        return Ok(TrialResult::NoCrop { off_target });
    }
    let masked: Vec<(usize, Embedding)> = robot.objects.iter().map(|o| (o.0, o.1.clone())).collect();
    let plain: Vec<(usize, Embedding)> = robot.objects.iter().map(|o| (o.0, o.2.clone())).collect();
    let fused = |r: &Embedding| glasses.iter().map(|g| squared_distance(g, r)).sum::<f32>() / glasses.len() as f32;
    let localized = match (opts.localize.as_ref(), whole.as_ref(), robot.background.as_ref()) {
        (Some(lo), Some((stamp, gaze, frame)), Some(model)) => {
            let appearance: Vec<(f32, f32)> = robot.objects.iter().map(|o| (fused(&o.1), fused(&o.2))).collect();
            let ctx = LocalizeContext { robot, egocam, trial: &trial, model, trial_seed };
            Some(localize_trial(&ctx, lo, *stamp, *gaze, frame, &appearance, embedder, opts)?)
        }
        _ => None,
    };
    let best_both = robot
        .objects
        .iter()
        .map(|o| (o.0, (fused(&o.1) + fused(&o.2)) / 2.0))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .map(|b| b.0);
    let (im, ip) = if masked.is_empty() {
        (None, None)
    } else {
        (Some(identify(&glasses, &masked, &opts.identify)?), Some(identify(&glasses, &plain, &opts.identify)?))
    };
    let pairs = robot
        .objects
        .iter()
        .map(|o| Pair { masked: fused(&o.1), plain: fused(&o.2), same: Some(o.0) == target_estimate })
        .collect();
    let outcome = TrialOutcome {
        scene_index: 0,
        scene_seed: scene.truth.seed,
        trial_seed,
        target: obj.name.clone(),
        visible_fraction: obj.visible_fraction,
        lookalikes: scene
            .truth
            .objects
            .iter()
            .filter(|o| o.id != obj.id && o.family.is_some() && o.family == obj.family)
            .count(),
        target_estimate,
        glasses_crops: glasses.len(),
        best_masked: im.as_ref().map(|x| x.best.id),
        best_plain: ip.as_ref().map(|x| x.best.id),
        best_both,
        picked_masked: im.as_ref().and_then(|x| {
            (0..scene.truth.objects.len())
                .find(|&q| robot.matched(scene, q) == Some(x.best.id))
                .map(|q| scene.truth.objects[q].name.clone())
        }),
        unsure_masked: im.as_ref().is_none_or(|x| x.unsure.is_some()),
        confidence_masked: im.as_ref().map_or(0.0, |x| x.confidence),
        trigger_delay_ms: (event.stamp_ns - trial.dwell_ns[0]) as f64 / 1e6,
        gaze_hit,
        gaze_to_target_px,
        gaze_nearest,
        snapped,
        snap_hit,
        localized,
    };
    Ok(TrialResult::Scored(Box::new(ScoredTrial {
        outcome,
        pairs,
        glasses: glasses_images,
        trial,
        trigger: event,
        masked: im,
        off_target,
    })))
}

/// What the localisation step of one trial works with.
struct LocalizeContext<'a> {
    robot: &'a RobotSide,
    egocam: &'a Egocam,
    trial: &'a Trial,
    model: &'a TableColourModel,
    trial_seed: u64,
}

/// The localisation step of one trial: blobs of the whole trigger frame, each embedded like a
/// glasses crop centred on it and compared with the robot's masked crops; the glasses' pose from
/// those matches and the IMU's gravity (the true head orientation turned by the IMU's error);
/// the gaze's distance to every object's outline; the answer with the geometric term.
#[allow(clippy::too_many_arguments)]
fn localize_trial(
    ctx: &LocalizeContext<'_>,
    lo: &LocalizeEval,
    stamp: i64,
    gaze: DVec2,
    frame: &RgbImage,
    appearance: &[(f32, f32)],
    embedder: &dyn Embedder,
    opts: &IdentifyEvalOptions,
) -> Result<LocalizeOutcome> {
    let LocalizeContext { robot, egocam, trial, model, trial_seed } = *ctx;
    let truth = trial.head.base_from_glasses(trial.t_of(stamp));
    // The IMU: gravity from the true orientation, turned by a small random rotation.
    let mut rng = SplitMix64::new(trial_seed ^ 0x6a7);
    let noise = glam::DVec3::new(rng.normal(), rng.normal(), rng.normal()) * lo.gravity_noise_deg.to_radians();
    let imu = glam::DMat3::from_axis_angle(noise.try_normalize().unwrap_or(glam::DVec3::X), noise.length());
    let gravity = imu * (truth.matrix3.transpose() * glam::DVec3::NEG_Z);
    let objects: Vec<(gazepick_core::superquadric::Superquadric, &Embedding)> = robot
        .objects
        .iter()
        .filter_map(|o| robot.estimate.objects.iter().find(|e| e.id == o.0).map(|e| (e.superquadric, &o.1)))
        .collect();
    let scene = GazeScene { frame, gaze_px: gaze, gravity_in_camera: gravity, camera: &egocam.camera };
    let locate = LocateOptions { crop_side_px: opts.crops.side_px, ..lo.locate };
    let mask = opts.glasses_background.then_some(model);
    let t0 = std::time::Instant::now();
    let located = if objects.len() == robot.objects.len() {
        locate_gaze(&scene, &objects, embedder, mask, &locate)?
    } else {
        gazepick_core::localize::Located {
            blobs: 0,
            pose: None,
            gaze: vec![None; robot.objects.len()],
            alternatives: Vec::new(),
        }
    };
    let compute_ms = t0.elapsed().as_secs_f64() * 1e3;
    let pose = located.pose.clone();
    let candidates: Vec<Candidate> = robot
        .objects
        .iter()
        .zip(appearance)
        .enumerate()
        .map(|(k, (o, &(masked, plain)))| {
            let g = located.gaze.get(k).copied().flatten();
            Candidate {
                id: o.0,
                masked,
                plain,
                gaze_px: g.map(|g| g.distance_px),
                centre_px: g.map(|g| g.centre_distance_px),
                spread_px: g.map(|g| g.spread_px),
            }
        })
        .collect();
    let best = if pose.is_some() {
        candidates
            .iter()
            .zip(&located.gaze)
            .map(|(c, g)| (c.id, c.masked + locate.penalty(g.as_ref())))
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|b| b.0)
    } else {
        candidates.iter().min_by(|a, b| a.masked.total_cmp(&b.masked)).map(|c| c.id)
    };
    let centres: Vec<glam::DVec3> = objects.iter().map(|o| o.0.center_m).collect();
    let reprojection = |p: &GlassesPose| reprojection_px(&p.base_from_camera, &truth, &centres, &egocam.camera);
    let (position_error_m, direction_error_deg) = match &pose {
        Some(p) => {
            let f = (p.base_from_camera.matrix3 * glam::DVec3::Z).dot(truth.matrix3 * glam::DVec3::Z);
            (
                Some(p.base_from_camera.translation.distance(truth.translation)),
                Some(f.clamp(-1.0, 1.0).acos().to_degrees()),
            )
        }
        None => (None, None),
    };
    let alternatives = located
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
    Ok(LocalizeOutcome {
        alternatives,
        blobs: located.blobs,
        reprojection_px: pose.as_ref().and_then(reprojection),
        pose,
        position_error_m,
        direction_error_deg,
        candidates,
        best,
        compute_ms,
    })
}

/// The image-space error of an estimated camera pose `est` against the true one (both
/// `base_from_camera`): each point of `points_base` projected through both, the median distance
/// between the two pixels over the points the true pose puts inside the image, px. `None` when no
/// point is in view under both poses. It is what a pose has to get right for the gaze geometry: a
/// position error along the viewing ray costs little, a small turn costs a lot.
pub fn reprojection_px(
    est: &glam::DAffine3,
    truth: &glam::DAffine3,
    points_base: &[glam::DVec3],
    camera: &CameraModel,
) -> Option<f64> {
    let (est_inv, truth_inv) = (est.inverse(), truth.inverse());
    let mut d: Vec<f64> = points_base
        .iter()
        .filter_map(|&p| {
            let t = camera.project(truth_inv.transform_point3(p)).filter(|t| camera.contains(*t))?;
            let e = camera.project(est_inv.transform_point3(p))?;
            Some(t.distance(e))
        })
        .collect();
    if d.is_empty() {
        return None;
    }
    d.sort_by(f64::total_cmp);
    Some(d[d.len() / 2])
}

/// Box `inner` in the pixel coordinates of box `outer` (both in the full image; clipped at its
/// top-left corner).
fn relative_box(
    inner: gazepick_core::project::BoxPx,
    outer: gazepick_core::project::BoxPx,
) -> gazepick_core::project::BoxPx {
    gazepick_core::project::BoxPx {
        u0: inner.u0.saturating_sub(outer.u0),
        v0: inner.v0.saturating_sub(outer.v0),
        u1: inner.u1.saturating_sub(outer.u0),
        v1: inner.v1.saturating_sub(outer.v0),
    }
}

/// Distance from full-image point `p` to the nearest pixel of renderer id `id` in the frame's
/// region, px (`None` when the id is not in it).
fn nearest_pixel(f: &crate::egocam::EgoFrame, id: u32, p: glam::DVec2) -> Option<f32> {
    let w = f.width_px as usize;
    f.ids
        .iter()
        .enumerate()
        .filter(|(_, &i)| i == id)
        .map(|(k, _)| {
            let u = (k % w) as f64 + f64::from(f.origin_px[0]);
            let v = (k / w) as f64 + f64::from(f.origin_px[1]);
            ((u - p.x).powi(2) + (v - p.y).powi(2)).sqrt() as f32
        })
        .reduce(f32::min)
}

/// The instance id of `objects` with a pixel nearest to `p` in `f`.
fn nearest_object(f: &crate::egocam::EgoFrame, p: glam::DVec2, objects: &[u32]) -> Option<u32> {
    objects
        .iter()
        .filter_map(|&id| nearest_pixel(f, id, p).map(|d| (d, id)))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, id)| id)
}

/// Run the protocol on the scenes of `spec` with these seeds ([`scene_seeds`]); `progress(done)`
/// after each scene.
pub fn identify_eval(
    world: &mut World,
    spec: &SceneSpec,
    pool: &[usize],
    seeds: &[u64],
    embedder: &dyn Embedder,
    opts: &IdentifyEvalOptions,
    mut progress: impl FnMut(usize),
) -> Result<IdentifyReport> {
    let mut report = IdentifyReport { scenes: seeds.len(), ..Default::default() };
    let egocam = Egocam::new(spec.wearer.profile.camera());
    for (i, &seed) in seeds.iter().enumerate() {
        let t0 = std::time::Instant::now();
        let scene = world.generate(spec, pool, seed)?;
        let t1 = std::time::Instant::now();
        let robot = robot_side(&scene, embedder, opts)?;
        let t2 = std::time::Instant::now();
        let rays = SceneRays::new(&scene.layout, &world.assets)?;
        for k in 0..scene.truth.objects.len() {
            for j in 0..opts.trials_per_object {
                report.planned += 1;
                let keep = report.crops.len() < opts.keep_crops;
                let ctx =
                    TrialContext { scene: &scene, rays: &rays, robot: &robot, egocam: &egocam, wearer: &spec.wearer };
                let mut t = match gaze_trial(world, &ctx, k, j, embedder, opts, keep)? {
                    TrialResult::NotVisible => {
                        report.not_visible += 1;
                        continue;
                    }
                    TrialResult::NoTrigger { off_target } => {
                        report.no_trigger += 1;
                        report.off_target_triggers += off_target;
                        continue;
                    }
                    TrialResult::NoCrop { off_target } => {
                        report.no_crop += 1;
                        report.off_target_triggers += off_target;
                        continue;
                    }
                    TrialResult::Scored(t) => t,
                };
                report.off_target_triggers += t.off_target;
                t.outcome.scene_index = i;
                report.pairs.extend(t.pairs);
                if keep {
                    report.crops.push(TrialCrops {
                        outcome: report.outcomes.len(),
                        glasses: t.glasses,
                        robot: robot.crops.clone(),
                    });
                }
                report.outcomes.push(t.outcome);
            }
        }
        let t3 = std::time::Instant::now();
        report.seconds[0] += (t1 - t0).as_secs_f64();
        report.seconds[1] += (t2 - t1).as_secs_f64();
        report.seconds[2] += (t3 - t2).as_secs_f64();
        progress(i + 1);
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nearest_object_to_the_gaze_skips_table_and_room() {
        // A 6 x 2 region at (10, 20): object 3 at its left end, the table (0xffff) next to the
        // gaze, object 5 at the right end.
        let ids = vec![3, 0xffff, 0xffff, 0xffff, 0, 5, 3, 0xffff, 0xffff, 0xffff, 0, 5];
        let f = crate::egocam::EgoFrame { origin_px: [10, 20], width_px: 6, height_px: 2, ids, ..Default::default() };
        let objects = [3, 5];
        assert_eq!(nearest_object(&f, glam::DVec2::new(12.0, 20.0), &objects), Some(3));
        assert_eq!(nearest_object(&f, glam::DVec2::new(14.0, 21.0), &objects), Some(5));
        assert_eq!(nearest_object(&f, glam::DVec2::new(14.0, 21.0), &[7]), None);
        assert_eq!(nearest_pixel(&f, 5, glam::DVec2::new(13.0, 21.0)), Some(2.0));
    }

    #[test]
    fn pair_metrics_count_what_they_should() {
        let pairs = [(0.1, true), (0.3, true), (0.2, false), (0.9, false), (1.5, false), (0.8, true)];
        let m = pair_metrics(&pairs, 0.5);
        // tp 2 (0.1, 0.3), fp 1 (0.2), fn 1 (0.8), tn 2.
        assert!((m.precision - 2.0 / 3.0).abs() < 1e-12 && (m.recall - 2.0 / 3.0).abs() < 1e-12);
        assert!((m.accuracy - 4.0 / 6.0).abs() < 1e-12);
        let best = best_threshold(&pairs);
        assert!(best.f1 >= m.f1 && (0.1..=2.0).contains(&best.threshold));
    }

    #[test]
    fn the_image_space_error_is_zero_at_the_truth_and_grows_with_a_turn_more_than_a_slide() {
        use glam::{DAffine3, DVec3};
        let camera = CameraModel::pinhole(640, 480, 500.0, 500.0, 319.5, 239.5).expect("camera");
        // Looking along +x of `base` (optical z = base x, optical x = -base y, optical y = -base z).
        let truth = DAffine3::from_mat3_translation(
            glam::DMat3::from_cols(DVec3::NEG_Y, DVec3::NEG_Z, DVec3::X),
            DVec3::new(0.0, 0.0, 1.5),
        );
        let points = [DVec3::new(1.0, 0.0, 1.5), DVec3::new(1.2, 0.1, 1.4), DVec3::new(0.9, -0.2, 1.5)];
        assert_eq!(reprojection_px(&truth, &truth, &points, &camera), Some(0.0));
        // 5 cm along the viewing ray moves the points a few pixels; a 2 degree turn moves them
        // about 500 * tan(2 deg) = 17.5 px.
        let slide = DAffine3::from_translation(DVec3::new(0.05, 0.0, 0.0)) * truth;
        let turn = DAffine3::from_translation(truth.translation)
            * DAffine3::from_rotation_z(2f64.to_radians())
            * DAffine3::from_translation(-truth.translation)
            * truth;
        let (s, t) = (
            reprojection_px(&slide, &truth, &points, &camera).expect("slide"),
            reprojection_px(&turn, &truth, &points, &camera).expect("turn"),
        );
        assert!(s > 0.0 && s < 6.0, "slide {s}");
        assert!((t - 17.5).abs() < 1.5, "turn {t}");
        // Points the true pose does not see, or behind the camera, are not counted.
        assert_eq!(reprojection_px(&turn, &truth, &[DVec3::new(-1.0, 0.0, 1.5)], &camera), None);
    }
}
