//! The glasses side met with the robot estimates in log time ([`Replayer`]): gaze samples in
//! stamp order through the dwell trigger, each trigger answered from its glasses crops against
//! the estimate ready at its stamp, or held until the first one is. `gazepick run` drives it
//! message by message ([`super::run_stream`]); the page and [`replay`] with everything in hand.

use super::*;
use crate::glasses::frames::{locate_bound_ns, trigger_crops, LogFrames, SceneFrames, TriggerCrops};
use crate::glasses::trigger::{DwellTrigger, IntentTrigger, TriggerEvent};
use crate::io::log::{GlassesLog, TfBuffer};
use crate::session::TriggerScene;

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
    /// The stamp of the frame the glasses were localised in, when they were.
    pub located_in_ns: Option<i64>,
}

/// Answer trigger `event`: cut its glasses crops ([`trigger_crops`], with the whole localisation frame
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
    // Nothing to take out before the first pick: no copy of the gaze.
    let learned = session.gaze_offset().filter(|o| o.offset_deg() != [0.0, 0.0]);
    let corrected = learned.map(|o| corrected_gaze(o, &camera, glasses.gaze, &event));
    let (gaze, event_for_crops) = match &corrected {
        Some((g, e)) => (g.as_slice(), *e),
        None => (glasses.gaze, event),
    };
    let mut crops = trigger_crops(
        glasses.frames,
        gaze,
        &event_for_crops,
        &opts.crops,
        session.background(),
        opts.localize.map(|l| locate_bound_ns(&event_for_crops, opts.dwell.dwell_ms, l.frame_lead_ms)),
    )?;
    if crops.crops.is_empty() {
        let reason = if crops.outside > 0 {
            format!("the gaze was outside the scene image in all {} frames", crops.outside)
        } else {
            "no scene frame during the fixation".to_string()
        };
        let outcome = TriggerOutcome::Skipped(SkippedTrigger { trigger: event, reason });
        return Ok(Triggered { outcome, crops, located_in_ns: None });
    }
    let records: Vec<CropRecord> = crops
        .crops
        .iter()
        .map(|c| CropRecord { stamp_ns: c.stamp_ns, gaze_px: c.gaze_px, box_px: c.box_px.to_array() })
        .collect();
    let frames_wait = crops.crops.iter().map(|c| c.stamp_ns).max().unwrap_or(event.stamp_ns) - event.stamp_ns;
    let scene = crops.whole.take().and_then(|w| {
        let gravity = (glasses.gravity_at)(w.stamp_ns)?;
        Some(TriggerScene {
            frame: w.image,
            frame_stamp_ns: w.stamp_ns,
            gaze_px: w.gaze_px.to_array(),
            gravity_in_camera: gravity,
            camera,
        })
    });
    let located_in_ns = scene.as_ref().map(|s| s.frame_stamp_ns);
    let outcome = match session.add_trigger_in_scene(event, &crops.crops, scene) {
        Ok(Some(answer)) => TriggerOutcome::Answered(Box::new(AnswerRecord {
            answer,
            crops: records,
            compute_ms: clock() - t0,
            prepared_ms: 0.0,
            waited_ms: frames_wait.max(0) as f64 / 1e6,
        })),
        Ok(None) => TriggerOutcome::Waiting(records, clock() - t0),
        Err(e) => TriggerOutcome::Skipped(SkippedTrigger { trigger: event, reason: format!("{e}") }),
    };
    Ok(Triggered { outcome, crops, located_in_ns })
}

/// The gaze a trigger of the fixation begun at `fixation_start_ns` cuts its crops from, up to
/// `now_ns`: the samples around it with the session's learned offset taken out, as
/// [`answer_trigger`] does.
fn gaze_for_fixation(
    session: &Session<'_>,
    camera: &CameraModel,
    gaze: &[GazeSample],
    fixation_start_ns: i64,
    now_ns: i64,
) -> Vec<GazeSample> {
    let event = TriggerEvent { id: 0, stamp_ns: now_ns, fixation_start_ns, x_px: 0.0, y_px: 0.0 };
    match session.gaze_offset().filter(|o| o.offset_deg() != [0.0, 0.0]) {
        Some(o) => corrected_gaze(o, camera, gaze, &event).0,
        None => {
            let lo = gaze.partition_point(|s| s.stamp_ns < fixation_start_ns - CORRECTED_WINDOW_NS);
            let hi = gaze.partition_point(|s| s.stamp_ns <= now_ns);
            gaze[lo..hi.max(lo)].to_vec()
        }
    }
}

/// How far around a trigger's fixation its gaze is corrected by the learned offset, ns: more
/// than the frames before and after it that crops are cut from.
const CORRECTED_WINDOW_NS: i64 = 1_500_000_000;

/// The gaze samples around `event` (its fixation, and [`CORRECTED_WINDOW_NS`] either side) and
/// the event itself with `offset` taken out ([`GazeOffset::correct_px`]); a sample that does not
/// map through the camera keeps its value.
fn corrected_gaze(
    offset: &GazeOffset,
    camera: &CameraModel,
    gaze: &[GazeSample],
    event: &TriggerEvent,
) -> (Vec<GazeSample>, TriggerEvent) {
    let correct = |x: f32, y: f32| {
        offset
            .correct_px(camera, glam::DVec2::new(f64::from(x), f64::from(y)))
            .map_or((x, y), |p| (p.x as f32, p.y as f32))
    };
    let (from, to) = (event.fixation_start_ns - CORRECTED_WINDOW_NS, event.stamp_ns + CORRECTED_WINDOW_NS);
    let lo = gaze.partition_point(|s| s.stamp_ns < from);
    let hi = gaze.partition_point(|s| s.stamp_ns <= to);
    let samples = gaze[lo..hi.max(lo)]
        .iter()
        .map(|s| {
            let (x_px, y_px) = correct(s.x_px, s.y_px);
            GazeSample { x_px, y_px, ..*s }
        })
        .collect();
    let (x_px, y_px) = correct(event.x_px, event.y_px);
    (samples, TriggerEvent { x_px, y_px, ..*event })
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

/// Replay a whole glasses side against robot estimates in hand: a [`Replayer`] given every
/// estimate and then every gaze sample.
pub fn replay(
    replay: ReplayInput<'_>,
    embedder: &dyn Embedder,
    opts: &RunOptions,
    clock: &dyn Fn() -> f64,
) -> Result<RunReport> {
    let ReplayInput { input, estimates, images, glasses, tf } = replay;
    if glasses.gaze.is_empty() {
        return Err(run_error(input, format!("{} holds no gaze sample", glasses.gaze_topic)));
    }
    if images.len() != estimates.len() {
        return Err(Error::NoCandidates {
            message: format!("{} robot images for {} estimates", images.len(), estimates.len()),
        });
    }
    let mut r = Replayer::new(input, glasses.camera, embedder, opts)?;
    for (rec, image) in estimates.into_iter().zip(images) {
        r.add_estimate(rec, image.clone());
    }
    let sink = &mut ();
    for at in 0..glasses.gaze.len() {
        r.gaze(at, glasses, tf, sink, clock)?;
    }
    r.finish(glasses, sink, clock)
}

/// A trigger waiting for the first estimate: the event, its crops, the compute so far (ms).
type Waiting = (TriggerEvent, Vec<CropRecord>, f64);

/// What an estimate is delivered from: its colour image (crops cut and embedded on delivery), or
/// its crops embedded already ([`super::prepare_estimate`]).
enum Delivery {
    Image(RgbImage),
    Prepared(Option<PreparedCrops>),
}

/// The glasses side met with the robot estimates, one gaze sample at a time.
pub struct Replayer<'e> {
    input: String,
    opts: RunOptions,
    session: Session<'e>,
    /// The dwell trigger, once the scene camera is known.
    trigger: Option<DwellTrigger>,
    embedder: String,
    /// Every estimate, in the order given; `estimate` and mask pixels are dropped once delivered.
    estimates: Vec<EstimateRecord>,
    /// The estimates not delivered yet (index, its colour image or crops), by `ready_ns`.
    pending: Vec<(usize, Delivery)>,
    waiting: Vec<Waiting>,
    answers: Vec<AnswerRecord>,
    skipped: Vec<SkippedTrigger>,
    oriented: u64,
    bad_frames: Vec<String>,
    /// The frames of the fixation in progress worked on ahead ([`RunOptions::prepare_frames`]).
    prep: Option<FramePrep>,
}

impl std::fmt::Debug for Replayer<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Replayer")
            .field("input", &self.input)
            .field("estimates", &self.estimates.len())
            .field("pending", &self.pending.len())
            .field("answers", &self.answers.len())
            .finish_non_exhaustive()
    }
}

impl<'e> Replayer<'e> {
    /// A replay of gaze in `camera`'s pixels (the glasses' scene camera) for the log `input`.
    pub fn new(input: &str, camera: CameraModel, embedder: &'e dyn Embedder, opts: &RunOptions) -> Result<Self> {
        let mut r = Self::without_camera(input, embedder, opts);
        r.set_camera(camera)?;
        Ok(r)
    }

    /// A replay whose scene camera comes later ([`Replayer::set_camera`], before the first gaze
    /// sample): a stream estimates robot frames before it has seen the glasses' camera info.
    pub fn without_camera(input: &str, embedder: &'e dyn Embedder, opts: &RunOptions) -> Self {
        Self {
            input: input.to_string(),
            trigger: None,
            session: session(embedder, opts),
            embedder: embedder.name().to_string(),
            opts: opts.clone(),
            estimates: Vec::new(),
            pending: Vec::new(),
            waiting: Vec::new(),
            answers: Vec::new(),
            skipped: Vec::new(),
            oriented: 0,
            bad_frames: Vec::new(),
            prep: opts.prepare_frames.then(FramePrep::default),
        }
    }

    /// The glasses' scene camera: the dwell trigger's pixels.
    pub fn set_camera(&mut self, camera: CameraModel) -> Result<()> {
        self.trigger = Some(DwellTrigger::new(camera, self.opts.dwell)?);
        Ok(())
    }

    /// The robot frame results are in, from here on (a stream learns it from the log's TF).
    pub fn set_base_frame(&mut self, base_frame: &str) {
        base_frame.clone_into(&mut self.opts.log.base_frame);
    }

    /// Add a robot estimate and the colour image it was made on; delivered to the session when
    /// the gaze reaches its `ready_ns`.
    pub fn add_estimate(&mut self, rec: EstimateRecord, image: RgbImage) {
        self.add_pending(rec, Delivery::Image(image));
    }

    /// [`Replayer::add_estimate`] for an estimate whose crops are embedded already
    /// ([`super::prepare_estimate`]; `None`: it has none).
    pub fn add_prepared(&mut self, rec: EstimateRecord, prepared: Option<PreparedCrops>) {
        self.add_pending(rec, Delivery::Prepared(prepared));
    }

    fn add_pending(&mut self, rec: EstimateRecord, delivery: Delivery) {
        let ready = rec.ready_ns;
        self.estimates.push(rec);
        let at = self.pending.partition_point(|(i, _)| self.estimates[*i].ready_ns <= ready);
        self.pending.insert(at, (self.estimates.len() - 1, delivery));
    }

    /// Deliver the estimates ready by `stamp_ns` (in `ready_ns` order): what a gaze sample at
    /// that stamp would do first. A stream calls it before the glasses side has begun.
    pub fn deliver_until(&mut self, stamp_ns: i64, sink: &mut dyn RunSink, clock: &dyn Fn() -> f64) -> Result<()> {
        while self.pending.first().is_some_and(|(i, _)| self.estimates[*i].ready_ns <= stamp_ns) {
            self.deliver_next(sink, clock)?;
        }
        Ok(())
    }

    /// Deliver the next pending estimate: crops, embeddings, and the triggers waiting for it.
    fn deliver_next(&mut self, sink: &mut dyn RunSink, clock: &dyn Fn() -> f64) -> Result<()> {
        if self.pending.is_empty() {
            return Ok(());
        }
        let (i, delivery) = self.pending.remove(0);
        let rec = &mut self.estimates[i];
        let answers = match delivery {
            Delivery::Image(image) => deliver_estimate(&mut self.session, rec, &image, clock)?,
            Delivery::Prepared(Some(p)) => deliver_prepared(&mut self.session, rec, p)?,
            Delivery::Prepared(None) => Vec::new(),
        };
        for answer in answers {
            let Some(k) = self.waiting.iter().position(|w| w.0.id == answer.trigger.id) else { continue };
            let (trigger, crops, compute_ms) = self.waiting.remove(k);
            let waited_ms = (rec.ready_ns - trigger.stamp_ns).max(0) as f64 / 1e6;
            let a = AnswerRecord { answer, crops, compute_ms: compute_ms + rec.embed_ms, prepared_ms: 0.0, waited_ms };
            sink.answer(&a, Some(rec));
            self.answers.push(a);
        }
        // What the report and the annotations still need: objects and mask boxes. The rest (the
        // scene estimate, mask pixels, cluster indices, the table colour model: ~1 MB an
        // estimate) would grow with the log.
        rec.estimate = None;
        rec.background = None;
        rec.masks.iter_mut().for_each(|m| m.mask = Vec::new());
        rec.objects.iter_mut().for_each(|o| o.indices = Vec::new());
        Ok(())
    }

    /// Feed gaze sample `glasses.gaze[at]` (in stamp order): first deliver the estimates ready
    /// by its stamp, then the trigger, and answer a trigger it fires from `glasses`' frames.
    pub fn gaze(
        &mut self,
        at: usize,
        glasses: &GlassesLog,
        tf: &TfBuffer,
        sink: &mut dyn RunSink,
        clock: &dyn Fn() -> f64,
    ) -> Result<()> {
        match self.fire(at, glasses, tf, sink, clock)? {
            Some(event) => self.answer(event, glasses, tf, sink, clock),
            None => Ok(()),
        }
    }

    /// The first half of [`Replayer::gaze`]: deliver the estimates ready by the sample's stamp
    /// and feed it to the trigger; the event when it fires, to [`Replayer::answer`] once the
    /// data it is answered from is in ([`trigger_data_until`]).
    pub fn fire(
        &mut self,
        at: usize,
        glasses: &GlassesLog,
        tf: &TfBuffer,
        sink: &mut dyn RunSink,
        clock: &dyn Fn() -> f64,
    ) -> Result<Option<TriggerEvent>> {
        let Some(s) = glasses.gaze.get(at) else { return Ok(None) };
        self.deliver_until(s.stamp_ns, sink, clock)?;
        let head = head_orientation(tf, &self.opts, &glasses.frame_id, s.stamp_ns);
        self.oriented += u64::from(head.is_some());
        let trigger =
            self.trigger.as_mut().ok_or_else(|| run_error(&self.input, "gaze before the scene camera".into()))?;
        let event = trigger.push_oriented(s, head);
        if let (None, Some(prep), Some(trigger)) = (event, self.prep.as_mut(), self.trigger.as_ref()) {
            let now_ns = s.stamp_ns;
            let gaze_of = |session: &Session<'_>, start_ns: i64| {
                gaze_for_fixation(session, &glasses.camera, &glasses.gaze, start_ns, now_ns)
            };
            prep.advance(now_ns, Upcoming::Ongoing(trigger), &mut self.session, glasses, &gaze_of, &self.opts, clock)?;
        }
        Ok(event)
    }

    /// Between [`Replayer::fire`] and [`Replayer::answer`]: work on `event`'s frames whose gaze
    /// is in by `now_ns` (the newest stamp received), so the answer has less to do.
    pub fn prepare_fired(
        &mut self,
        event: &TriggerEvent,
        glasses: &GlassesLog,
        now_ns: i64,
        clock: &dyn Fn() -> f64,
    ) -> Result<()> {
        let Some(prep) = self.prep.as_mut() else { return Ok(()) };
        let gaze_of = |session: &Session<'_>, start_ns: i64| {
            gaze_for_fixation(session, &glasses.camera, &glasses.gaze, start_ns, now_ns)
        };
        prep.advance(now_ns, Upcoming::Fired(event), &mut self.session, glasses, &gaze_of, &self.opts, clock)
    }

    /// The second half of [`Replayer::gaze`]: answer `event` from `glasses`' frames and gaze.
    pub fn answer(
        &mut self,
        event: TriggerEvent,
        glasses: &GlassesLog,
        tf: &TfBuffer,
        sink: &mut dyn RunSink,
        clock: &dyn Fn() -> f64,
    ) -> Result<()> {
        let base_frame = self.opts.log.base_frame.as_str();
        let mut plain;
        let mut cached;
        let frames: &mut dyn SceneFrames = match self.prep.as_mut() {
            Some(p) => {
                cached = p.frames(glasses);
                &mut cached
            }
            None => {
                plain = LogFrames::new(glasses);
                &mut plain
            }
        };
        let gravity_at = |stamp: i64| gravity_from_tf(tf, base_frame, &glasses.frame_id, stamp);
        let mut input = GlassesInput { frames, gaze: &glasses.gaze, gravity_at: &gravity_at };
        let triggered = answer_trigger(&mut self.session, &mut input, event, &self.opts, clock)?;
        self.bad_frames.extend(triggered.crops.bad_frames.iter().cloned());
        match triggered.outcome {
            TriggerOutcome::Answered(mut a) => {
                if let Some(p) = &self.prep {
                    let mut used: Vec<i64> = a.crops.iter().map(|c| c.stamp_ns).collect();
                    used.extend(triggered.located_in_ns);
                    a.prepared_ms = p.spent_ms(&used);
                }
                let est = self.estimates.iter().find(|e| e.stamp_ns == a.answer.estimate_stamp_ns);
                sink.answer(&a, est);
                self.answers.push(*a);
            }
            TriggerOutcome::Waiting(records, ms) => self.waiting.push((event, records, ms)),
            TriggerOutcome::Skipped(s) => self.skipped.push(s),
        }
        Ok(())
    }

    /// The end of the log: the estimates not delivered yet answer what still waits; the report.
    /// `glasses` names the topics and counts the frames (`frames` of them in all).
    pub fn finish(self, glasses: &GlassesLog, sink: &mut dyn RunSink, clock: &dyn Fn() -> f64) -> Result<RunReport> {
        let frames = glasses.frames.len();
        self.finish_counted(glasses, frames, sink, clock)
    }

    /// [`Replayer::finish`] for a stream that has dropped all but the last of its `frames`
    /// scene frames.
    pub fn finish_counted(
        mut self,
        glasses: &GlassesLog,
        frames: usize,
        sink: &mut dyn RunSink,
        clock: &dyn Fn() -> f64,
    ) -> Result<RunReport> {
        while !self.pending.is_empty() {
            self.deliver_next(sink, clock)?;
        }
        for (trigger, _, _) in std::mem::take(&mut self.waiting) {
            let reason = "no robot estimate (no usable robot frame in the log)".into();
            self.skipped.push(SkippedTrigger { trigger, reason });
        }
        Ok(RunReport {
            log: self.input,
            estimates: self.estimates,
            glasses_topic: glasses.image_topic.clone(),
            gaze_topic: glasses.gaze_topic.clone(),
            glasses_frames: frames,
            gaze: self.trigger.as_ref().map(DwellTrigger::stats).unwrap_or_default(),
            head_oriented_samples: self.oriented,
            embedder: self.embedder,
            answers: self.answers,
            skipped: self.skipped,
            gaze_offset: self.session.gaze_offset().map(GazeOffset::state),
            warnings: bad_frames_warning(&self.bad_frames).into_iter().collect(),
        })
    }
}

/// The newest stamp that an answer to `event` reads, given the scene frames in hand
/// (`frame_stamps_ns`, ascending): the gaze around its last frame
/// ([`GlassesCropOptions::gaze_window_ms`], up to a window past the trigger) and the frames after
/// it that `crops.frames_after` waits for; `None` while those frames have not all come. A live
/// node answers as soon as the data up to it is in, and so as a log run does.
pub fn trigger_data_until(event: &TriggerEvent, frame_stamps_ns: &[i64], crops: &GlassesCropOptions) -> Option<i64> {
    let after = frame_stamps_ns.len() - frame_stamps_ns.partition_point(|&t| t <= event.stamp_ns);
    if after < crops.frames_after {
        return None;
    }
    let window_ns = (crops.gaze_window_ms * 1e6) as i64;
    let last = crate::glasses::crop::trigger_frames(event, frame_stamps_ns, crops).into_iter().max();
    Some(last.map_or(event.stamp_ns, |f| f.saturating_add(window_ns)).max(event.stamp_ns))
}

/// One warning for the glasses frames that did not decode (counted, the first named), if any.
fn bad_frames_warning(bad: &[String]) -> Option<String> {
    let mut distinct: Vec<&String> = bad.iter().collect();
    distinct.sort();
    distinct.dedup();
    let first = distinct.first()?;
    Some(format!("{} glasses frame(s) did not decode and were skipped, e.g. {first}", distinct.len()))
}
