//! The asynchronous join of the two halves (paper §3): robot estimates and gaze triggers arrive
//! in any order, and a [`Session`] answers as soon as it has both.
//!
//! - An estimate that lands first waits: its robot crops are embedded once and cached, and every
//!   later trigger embeds only its glasses crops and is answered at once.
//! - A trigger that fires first waits: its glasses crops are embedded and kept, and it is answered
//!   when the next estimate lands.
//!
//! A newer estimate replaces the older one (the table may have changed). The session has no clock:
//! callers measure latency around its calls.
//!
//! With an estimate comes, optionally, the robot's table colour model
//! ([`TableColourModel`]): glasses crops are embedded with the table-coloured pixels masked out,
//! as the robot crops are masked by the superquadrics. Waiting triggers therefore keep their crops
//! and are embedded when the estimate lands.

use serde::Serialize;

use crate::base::camera::CameraModel;
use crate::base::image::{BoxPx, RgbImage};
use crate::glasses::calibration::{GazeOffset, OffsetState};
use crate::glasses::crop::GlassesCrop;
use crate::glasses::localize::{locate_in_blobs, FrameBlobs, GazeScene, LocateOptions, Located};
use crate::glasses::trigger::TriggerEvent;
use crate::matching::confidence::{committed_models, ConfidenceMode, ConfidenceModel};
use crate::matching::embed::{CropView, Embedder, Embedding};
use crate::matching::identify::{identify_with_prior, Identification, IdentifyOptions};
use crate::robot::background::TableColourModel;
use crate::robot::background::MIN_FOREGROUND;
use crate::robot::estimate::ObjectEstimate;
use crate::robot::project::RobotCrop;
use crate::robot::superquadric::Superquadric;
use crate::{Error, Result};

/// Which robot crop is embedded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CropVariant {
    /// With the superquadric-based black masks (paper §4.3).
    Masked,
    /// The direct crop of the box.
    Plain,
}

/// One object of the robot's current view.
#[derive(Debug, Clone, Serialize)]
pub struct RobotObject {
    /// Id in the estimate.
    pub id: usize,
    /// Its superquadric (shape and pose, the estimate's input frame).
    pub superquadric: Superquadric,
    /// Yaw about the table normal, rad.
    pub yaw_rad: f64,
    /// Crop box in the robot image.
    pub crop_box_px: BoxPx,
    /// The cached embedding of its crop.
    #[serde(skip)]
    pub embedding: Embedding,
}

/// The robot's view: an estimate's objects with their embeddings.
#[derive(Debug, Clone, Serialize)]
pub struct RobotView {
    /// Stamp of the robot frame, ns.
    pub stamp_ns: i64,
    /// Objects that have a crop.
    pub objects: Vec<RobotObject>,
}

/// What an answer says.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Outcome {
    /// The ranking, and the chosen object unless unsure.
    Identified(Identification),
    /// The robot sees no object on the table.
    NoObjects,
}

/// What the robot should do with an answer.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Action {
    /// Act on it: grasp object `id`.
    Pick {
        /// The object.
        id: usize,
    },
    /// Not sure enough: ask the wearer which of these it is (best first).
    Ask {
        /// The best two candidates (one when only one object is on the table).
        candidates: Vec<usize>,
    },
    /// Nothing to pick: the robot sees no object.
    Nothing,
}

/// The answer to one trigger.
#[derive(Debug, Clone, Serialize)]
pub struct Answer {
    /// The trigger.
    pub trigger: TriggerEvent,
    /// Glasses crops it used.
    pub glasses_crops: usize,
    /// Stamp of the robot frame it was matched with, ns.
    pub estimate_stamp_ns: i64,
    /// Whether the trigger waited for the estimate (it came first).
    pub waited_for_estimate: bool,
    /// The outcome.
    pub outcome: Outcome,
    /// The chosen object (shape and pose), when sure.
    pub object: Option<RobotObject>,
    /// The calibrated probability that the best candidate is the gazed object
    /// ([`crate::matching::confidence`]); `None` without a model for this embedder and mode (then
    /// the action follows the margin rule: pick when sure).
    pub probability: Option<f64>,
    /// Pick or ask.
    pub action: Action,
    /// The features the probability came from ([`crate::matching::confidence::FEATURES`]).
    pub features: Option<[f64; 6]>,
    /// The learned gaze offset taken out of this trigger's gaze before its crops were cut
    /// ([`Session::with_gaze_offset`]; `None`: not learning).
    pub gaze_offset: Option<OffsetState>,
    /// Whether this answer (a pick with the glasses localised) updated the offset.
    pub offset_learned: bool,
    /// The glasses localised against the robot's objects ([`Session::with_localize`]), when the
    /// trigger came with its frame.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub localized: Option<Located>,
    /// What it took from the work done on its frames ahead ([`Session::prepare_crops`],
    /// [`Session::prepare_blobs`]).
    pub reused: Reused,
}

impl Answer {
    /// The chosen object id, when identified and sure.
    pub fn chosen(&self) -> Option<usize> {
        match &self.outcome {
            Outcome::Identified(i) => i.chosen(),
            Outcome::NoObjects => None,
        }
    }
}

#[derive(Debug, Clone)]
struct Pending {
    trigger: TriggerEvent,
    crops: Vec<GlassesCrop>,
    scene: Option<TriggerScene>,
    applied: Option<OffsetState>,
}

/// The whole glasses frame at a trigger, with what localising the glasses needs
/// ([`crate::glasses::localize::locate_gaze`]).
#[derive(Debug, Clone)]
pub struct TriggerScene {
    /// The scene-camera frame the glasses are localised in (the fixation's, at or before the
    /// trigger: [`crate::glasses::frames::locate_frame`]).
    pub frame: RgbImage,
    /// Its stamp, ns.
    pub frame_stamp_ns: i64,
    /// The gaze in it, px.
    pub gaze_px: [f64; 2],
    /// Gravity in the scene camera's frame, unit, down (the IMU; or the rotation of a tracked
    /// head pose: `camera_from_base * -z`).
    pub gravity_in_camera: glam::DVec3,
    /// The scene camera.
    pub camera: CameraModel,
}

/// The join of robot estimates and gaze triggers.
pub struct Session<'e> {
    embedder: &'e dyn Embedder,
    options: IdentifyOptions,
    variant: CropVariant,
    view: Option<RobotView>,
    background: Option<TableColourModel>,
    pending: Vec<Pending>,
    locate: Option<LocateOptions>,
    /// `None`: the committed model for the embedder and mode; `Some(None)`: none.
    confidence: Option<Option<ConfidenceModel>>,
    pick_threshold: Option<f64>,
    offset: Option<GazeOffset>,
    prepared: Prepared,
}

mod judge;
mod prepared;

pub use prepared::Reused;
use prepared::{Key, Prepared};

impl std::fmt::Debug for Session<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Session")
            .field("embedder", &self.embedder.name())
            .field("options", &self.options)
            .field("variant", &self.variant)
            .field("view", &self.view.as_ref().map(|v| (v.stamp_ns, v.objects.len())))
            .field("pending", &self.pending.len())
            .finish()
    }
}

impl<'e> Session<'e> {
    /// A session matching with `embedder`, robot crops of `variant`.
    pub fn new(embedder: &'e dyn Embedder, options: IdentifyOptions, variant: CropVariant) -> Self {
        Self {
            embedder,
            options,
            variant,
            view: None,
            background: None,
            pending: Vec::new(),
            locate: None,
            confidence: None,
            pick_threshold: None,
            offset: None,
            prepared: Prepared::default(),
        }
    }

    /// A session that starts from a robot view (and table colour model) kept from an earlier one
    /// with the same embedder, so the robot crops are not embedded again (the browser demo keeps
    /// one view per embedder and answers each pointer dwell with a fresh session).
    pub fn resume(
        embedder: &'e dyn Embedder,
        options: IdentifyOptions,
        variant: CropVariant,
        view: RobotView,
        background: Option<TableColourModel>,
    ) -> Self {
        Self { view: Some(view), background, ..Self::new(embedder, options, variant) }
    }

    /// Answer with this confidence model (`None`: no probability; pick when sure) instead of the
    /// committed one for the embedder and mode ([`committed_models`]).
    pub fn with_confidence(mut self, model: Option<ConfidenceModel>) -> Self {
        self.confidence = Some(model);
        self
    }

    /// Learn the wearer's gaze offset from the sure picks (with the glasses localised), starting
    /// from `offset` (its prior), and take it out of later triggers' gaze
    /// ([`crate::glasses::calibration`]; the pipeline applies it before cutting crops).
    pub fn with_gaze_offset(mut self, offset: GazeOffset) -> Self {
        self.offset = Some(offset);
        self
    }

    /// Forget the learned gaze offset (back to its prior): the next trigger is another wearer's.
    pub fn reset_gaze_offset(&mut self) {
        if let Some(o) = self.offset.as_mut() {
            o.reset();
        }
    }

    /// The learned gaze offset, when learning.
    pub fn gaze_offset(&self) -> Option<&GazeOffset> {
        self.offset.as_ref()
    }

    /// Pick when the probability is at least `threshold` instead of the model's threshold.
    pub fn with_pick_threshold(mut self, threshold: Option<f64>) -> Self {
        self.pick_threshold = threshold;
        self
    }

    /// The confidence model answers are scored with.
    pub fn confidence_model(&self) -> Option<&ConfidenceModel> {
        match &self.confidence {
            Some(m) => m.as_ref(),
            None => {
                let mode = if self.locate.is_some() { ConfidenceMode::Localized } else { ConfidenceMode::Appearance };
                committed_models().find(self.embedder.name(), mode)
            }
        }
    }

    /// Localise the glasses at every trigger that brings its frame
    /// ([`Session::add_trigger_in_scene`]) and add the gaze geometry to the appearance distances
    /// ([`crate::glasses::localize`]).
    pub fn with_localize(mut self, opts: LocateOptions) -> Self {
        self.locate = Some(opts);
        self
    }

    /// The table colour model glasses crops are masked with.
    pub fn background(&self) -> Option<&TableColourModel> {
        self.background.as_ref()
    }

    /// The embedder and the robot crop variant it embeds ([`embed_robot_crops`] with these gives
    /// what [`Session::add_estimate`] would).
    pub fn robot_embedding(&self) -> (&'e dyn Embedder, CropVariant) {
        (self.embedder, self.variant)
    }

    /// Triggers waiting for an estimate.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    /// The current robot view, if an estimate has landed.
    pub fn view(&self) -> Option<&RobotView> {
        self.view.as_ref()
    }

    /// A robot estimate landed: embed its crops (`objects` are the estimate's objects, `crops` their
    /// crops from [`crate::robot::project::robot_crops`]; `background` the table colour model from
    /// [`crate::robot::background::table_colour_model`], or `None` to embed glasses crops whole) and answer
    /// every waiting trigger. Objects without a crop are left out of matching.
    pub fn add_estimate(
        &mut self,
        stamp_ns: i64,
        objects: &[ObjectEstimate],
        crops: &[RobotCrop],
        background: Option<TableColourModel>,
    ) -> Result<Vec<Answer>> {
        let embeddings = embed_robot_crops(self.embedder, self.variant, crops)?;
        self.add_estimate_embedded(stamp_ns, objects, crops, embeddings, background)
    }

    /// [`Session::add_estimate`] with the crops already embedded ([`embed_robot_crops`], with
    /// this session's embedder and variant): a live node embeds them off the trigger's thread.
    pub fn add_estimate_embedded(
        &mut self,
        stamp_ns: i64,
        objects: &[ObjectEstimate],
        crops: &[RobotCrop],
        embeddings: Vec<Embedding>,
        background: Option<TableColourModel>,
    ) -> Result<Vec<Answer>> {
        if embeddings.len() != crops.len() {
            return Err(Error::NoCandidates {
                message: format!("{} embeddings for {} robot crops", embeddings.len(), crops.len()),
            });
        }
        let objects = crops
            .iter()
            .zip(embeddings)
            .filter_map(|(c, embedding)| {
                let o = objects.iter().find(|o| o.id == c.id)?;
                Some(RobotObject {
                    id: c.id,
                    superquadric: o.superquadric,
                    yaw_rad: o.yaw_rad,
                    crop_box_px: c.crop_box_px,
                    embedding,
                })
            })
            .collect();
        self.view = Some(RobotView { stamp_ns, objects });
        self.background = background;
        let pending = std::mem::take(&mut self.pending);
        pending
            .into_iter()
            .map(|p| {
                let (e, reused) = self.embed_glasses(&p.trigger, &p.crops)?;
                self.answer_and_learn(p.trigger, e, reused, true, p.scene.as_ref(), p.applied)
            })
            .collect()
    }

    /// The robot estimate whose table colour model is current (`None`: none).
    fn background_ns(&self) -> Option<i64> {
        self.background.as_ref().and(self.view.as_ref()).map(|v| v.stamp_ns)
    }

    /// Embed a glasses crop, masking the table with the current colour model.
    fn embed_crop(&self, c: &GlassesCrop) -> Result<Embedding> {
        let fg = self.background.as_ref().map(|m| m.foreground(&c.image, MIN_FOREGROUND));
        self.embedder.embed(CropView { image: &c.image, mask: fg.as_deref() })
    }

    /// Embed glasses crops (those prepared already taken as they are), masking the table with
    /// the current colour model; how many were prepared. Errors when none can be embedded.
    fn embed_glasses(&self, trigger: &TriggerEvent, crops: &[GlassesCrop]) -> Result<(Vec<Embedding>, usize)> {
        let mut embeddings = Vec::with_capacity(crops.len());
        let mut last_error = None;
        let mut reused = 0;
        let background_ns = self.background_ns();
        for c in crops {
            if let Some(e) = self.prepared.crop(&Key::crop(c.stamp_ns, c.box_px, background_ns)) {
                embeddings.push(e.clone());
                reused += 1;
                continue;
            }
            match self.embed_crop(c) {
                Ok(e) => embeddings.push(e),
                Err(e) => last_error = Some(e),
            }
        }
        if embeddings.is_empty() {
            return Err(last_error.unwrap_or_else(|| Error::NoCandidates {
                message: format!("trigger {} at {} ns has no glasses crop", trigger.id, trigger.stamp_ns),
            }));
        }
        Ok((embeddings, reused))
    }

    /// Embed glasses crops ahead of a trigger that may use them (a fixation's frames while its
    /// dwell runs); a trigger that cuts the same crops under the same table colour model takes
    /// them as they are. How many were embedded (not kept already). Errors when the embedder
    /// fails.
    pub fn prepare_crops(&mut self, crops: &[GlassesCrop]) -> Result<usize> {
        let background_ns = self.background_ns();
        let mut embedded = 0;
        for c in crops {
            let key = Key::crop(c.stamp_ns, c.box_px, background_ns);
            if self.prepared.crop(&key).is_none() {
                let e = self.embed_crop(c)?;
                self.prepared.add_crop(key, e);
                embedded += 1;
            }
        }
        Ok(embedded)
    }

    /// Whether [`Session::prepare_blobs`] would do anything for the frame stamped `stamp_ns`:
    /// the session localises and has not found that frame's blobs under the current colour model.
    pub fn wants_blobs(&self, stamp_ns: i64) -> bool {
        self.locate.is_some() && self.prepared.blobs(&Key::blobs(stamp_ns, self.background_ns())).is_none()
    }

    /// Find and embed the blobs of the frame stamped `stamp_ns` ahead of a trigger that localises
    /// in it ([`FrameBlobs::of`]); true when it did (the session localises and had not).
    pub fn prepare_blobs(&mut self, stamp_ns: i64, frame: &RgbImage) -> Result<bool> {
        let Some(opts) = self.locate.filter(|_| self.wants_blobs(stamp_ns)) else { return Ok(false) };
        let blobs = FrameBlobs::of(frame, self.embedder, self.background.as_ref(), &opts)?;
        self.prepared.set_blobs(Key::blobs(stamp_ns, self.background_ns()), blobs);
        Ok(true)
    }

    /// A trigger fired with its glasses crops: answered now when an estimate exists, else kept
    /// (`Ok(None)`) until one lands. Errors when no crop can be embedded (checked at once, also for
    /// a trigger that has to wait).
    pub fn add_trigger(&mut self, trigger: TriggerEvent, crops: &[GlassesCrop]) -> Result<Option<Answer>> {
        self.add_trigger_in_scene(trigger, crops, None)
    }

    /// [`Session::add_trigger`] with the trigger's whole frame, for localising the glasses when
    /// the session does ([`Session::with_localize`]; ignored otherwise). A waiting trigger keeps
    /// its frame until the estimate lands.
    pub fn add_trigger_in_scene(
        &mut self,
        trigger: TriggerEvent,
        crops: &[GlassesCrop],
        scene: Option<TriggerScene>,
    ) -> Result<Option<Answer>> {
        let scene = scene.filter(|_| self.locate.is_some());
        if self.view.is_none() {
            if crops.iter().all(|c| c.image.width_px == 0 || c.image.height_px == 0) {
                return Err(crops.first().map_or_else(
                    || Error::NoCandidates {
                        message: format!("trigger {} at {} ns has no glasses crop", trigger.id, trigger.stamp_ns),
                    },
                    |c| Error::EmptyCrop { what: "glasses crop", width: c.image.width_px, height: c.image.height_px },
                ));
            }
            let applied = self.offset.as_ref().map(GazeOffset::state);
            self.pending.push(Pending { trigger, crops: crops.to_vec(), scene, applied });
            return Ok(None);
        }
        let (embeddings, reused) = self.embed_glasses(&trigger, crops)?;
        let applied = self.offset.as_ref().map(GazeOffset::state);
        self.answer_and_learn(trigger, embeddings, reused, false, scene.as_ref(), applied).map(Some)
    }

    /// Answer, then learn the gaze offset from the answer when it is a pick (`applied`: the
    /// offset that was taken out of the trigger's gaze).
    fn answer_and_learn(
        &mut self,
        trigger: TriggerEvent,
        glasses: Vec<Embedding>,
        reused_crops: usize,
        waited: bool,
        scene: Option<&TriggerScene>,
        applied: Option<OffsetState>,
    ) -> Result<Answer> {
        let mut answer = self.answer(trigger, glasses, waited, scene)?;
        answer.gaze_offset = applied;
        answer.reused.crops = reused_crops;
        if let (Some(offset), Some(sc), Some(applied)) = (self.offset.as_mut(), scene, applied) {
            if let Some(raw) = judge::pick_residual_deg(&answer, self.view.as_ref(), sc, applied.offset_deg) {
                answer.offset_learned = offset.learn(raw);
            }
        }
        Ok(answer)
    }

    fn answer(
        &self,
        trigger: TriggerEvent,
        glasses: Vec<Embedding>,
        waited: bool,
        scene: Option<&TriggerScene>,
    ) -> Result<Answer> {
        let view = self.view.as_ref().ok_or_else(|| Error::NoCandidates { message: "no robot estimate yet".into() })?;
        let robot: Vec<(usize, Embedding)> = view.objects.iter().map(|o| (o.id, o.embedding.clone())).collect();
        let mut reused = Reused::default();
        let localized = match (self.locate.as_ref(), scene) {
            (Some(opts), Some(sc)) if !robot.is_empty() => {
                let objects: Vec<_> = view.objects.iter().map(|o| (o.superquadric, &o.embedding)).collect();
                let g = GazeScene {
                    frame: &sc.frame,
                    gaze_px: glam::DVec2::from(sc.gaze_px),
                    gravity_in_camera: sc.gravity_in_camera,
                    camera: &sc.camera,
                };
                let key = Key::blobs(sc.frame_stamp_ns, self.background_ns());
                let prepared = self.prepared.blobs(&key);
                reused.blobs = prepared.is_some();
                let computed;
                let blobs = match prepared {
                    Some(b) => b,
                    None => {
                        computed = FrameBlobs::of(&sc.frame, self.embedder, self.background.as_ref(), opts)?;
                        &computed
                    }
                };
                Some(locate_in_blobs(blobs, &g, &objects, opts))
            }
            _ => None,
        };
        let prior: Vec<f32> = match (&localized, self.locate.as_ref()) {
            (Some(l), Some(opts)) if l.pose.is_some() => l.gaze.iter().map(|g| opts.penalty(g.as_ref())).collect(),
            _ => Vec::new(),
        };
        let (outcome, object) = if robot.is_empty() {
            (Outcome::NoObjects, None)
        } else {
            let id = identify_with_prior(&glasses, &robot, &prior, &self.options)?;
            let object = id.chosen().and_then(|c| view.objects.iter().find(|o| o.id == c)).cloned();
            (Outcome::Identified(id), object)
        };
        let (probability, action, features) = match &outcome {
            Outcome::Identified(id) => self.judge(id, view, &prior, localized.as_ref()),
            Outcome::NoObjects => (None, Action::Nothing, None),
        };
        Ok(Answer {
            trigger,
            glasses_crops: glasses.len(),
            estimate_stamp_ns: view.stamp_ns,
            waited_for_estimate: waited,
            outcome,
            object,
            probability,
            action,
            features,
            gaze_offset: None,
            offset_learned: false,
            localized,
            reused,
        })
    }
}

/// Embed a robot estimate's crops as a session with `variant` does: the masked crop with its mask,
/// or the plain crop whole.
pub fn embed_robot_crops(embedder: &dyn Embedder, variant: CropVariant, crops: &[RobotCrop]) -> Result<Vec<Embedding>> {
    let views: Vec<CropView<'_>> = crops
        .iter()
        .map(|c| match variant {
            CropVariant::Masked => CropView { image: &c.masked, mask: Some(&c.mask) },
            CropVariant::Plain => CropView::whole(&c.plain),
        })
        .collect();
    embedder.embed_all(&views)
}

#[cfg(test)]
mod tests;
