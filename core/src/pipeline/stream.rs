//! The whole method on a log read once, as a stream ([`run_stream`]): each message goes to the
//! robot side ([`RobotStream`]) and the glasses side ([`GlassesStream`]); robot frames due are
//! estimated (one per robot period) and handed to the [`Replayer`] with their images; gaze
//! samples [`HOLD_NS`] behind the newest stamp are fed to it, with the scene frames and gaze
//! around them. Scene frames and gaze older than the next sample's fixation could reach are
//! dropped, and each estimate's image once delivered, so memory holds a few seconds of the log
//! whatever its length. A [`RunSink`] sees every message, estimate and answer as they happen
//! (`gazepick run --annotate` writes its copy of the log while reading).

use super::*;
use crate::io::log::{GlassesStream, RobotStream, HOLD_NS};
use crate::io::messages::{stream_messages, Flow, Message, MessageSource};
use crate::pipeline::estimator::{EstimateJob, Estimated};
use crate::pipeline::replay::trigger_data_until;

/// What a run found, and the glasses side's camera and first gaze stamp (for printing).
#[derive(Debug)]
pub struct Run {
    /// The report.
    pub report: RunReport,
    /// The glasses' scene camera.
    pub glasses_camera: CameraModel,
    /// The first gaze sample's stamp, ns.
    pub first_gaze_ns: Option<i64>,
}

/// Sees a run as it happens. Infallible: a sink that writes keeps its first error itself.
pub trait RunSink {
    /// A message of the log, before the run reads it.
    fn message(&mut self, _msg: &Message<'_>) {}
    /// A robot estimate and the colour image it was made on, when made.
    fn estimate(&mut self, _rec: &EstimateRecord, _image: &RgbImage) {}
    /// An answer when given, with the estimate it was answered against.
    fn answer(&mut self, _answer: &AnswerRecord, _estimate: Option<&EstimateRecord>) {}
}

/// The sink that keeps nothing.
impl RunSink for () {}

/// The glasses side: in the log (read as it goes by) or a recording from elsewhere (in hand).
enum Glasses {
    InLog(Box<GlassesStream>),
    External(Box<GlassesLog>),
}

/// Keep this much gaze and scene frames before the next sample due, beyond the dwell: a
/// fixation that fires at a sample began about the dwell before it.
const KEEP_MARGIN_NS: i64 = 2 * HOLD_NS;

/// Wait at most this long past the first glasses message (a scene frame or a gaze sample) for
/// the rest of the glasses topics (camera info, frames, gaze) to show up, before the missing one
/// is an error: the frames seen meanwhile are held.
const CHOOSE_WAIT_NS: i64 = 30_000_000_000;

/// A run fed one message at a time: [`run_stream`] feeds a log's, `gazepick live` what arrives
/// over the network (stamped by its senders, in about their time order: a smaller
/// [`crate::io::log::LogOptions::hold_ns`]).
pub struct LogRun<'e, 'c> {
    input: String,
    opts: RunOptions,
    clock: &'c dyn Fn() -> f64,
    embedder: &'e dyn Embedder,
    robot: RobotStream,
    glasses: Glasses,
    replayer: Replayer<'e>,
    /// Whether the glasses side has begun (its topics chosen, the replay has its camera).
    glasses_begun: bool,
    period: RobotPeriod,
    /// The first and last robot frame stamps seen.
    robot_ns: Option<(i64, i64)>,
    newest_ns: Option<i64>,
    /// Index in the glasses side's gaze of the next sample to feed.
    next_gaze: usize,
    first_gaze_ns: Option<i64>,
    /// Scene frames dropped so far.
    frames_dropped: usize,
    warnings: Vec<String>,
    /// A trigger fired and waiting for the data its answer reads ([`trigger_data_until`]).
    fired: Option<TriggerEvent>,
    /// Robot frames estimated elsewhere ([`LogRun::defer_estimates`]): the newest one due, the
    /// stamp of the one being estimated, and how many due frames a newer one replaced.
    deferred: bool,
    due: Option<EstimateJob>,
    in_flight_ns: Option<i64>,
    superseded: u64,
    /// The robot views fused so far ([`RunOptions::views`]), when estimated here.
    fusion: Option<Fusion>,
}

impl std::fmt::Debug for LogRun<'_, '_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LogRun").field("input", &self.input).field("newest_ns", &self.newest_ns).finish_non_exhaustive()
    }
}

impl<'e, 'c> LogRun<'e, 'c> {
    /// A run named `input` (in errors and the report), its glasses side in the messages or
    /// `glasses` (a recording from elsewhere).
    pub fn new(
        input: &str,
        glasses: Option<GlassesLog>,
        embedder: &'e dyn Embedder,
        opts: &RunOptions,
        clock: &'c dyn Fn() -> f64,
    ) -> Result<Self> {
        check_robot_options(opts)?;
        let fusion = fusion_for(opts)?;
        let glasses_begun = glasses.is_some();
        let replayer = match &glasses {
            Some(g) => Replayer::new(input, g.camera, embedder, opts)?,
            None => Replayer::without_camera(input, embedder, opts),
        };
        Ok(Self {
            input: input.to_string(),
            opts: opts.clone(),
            clock,
            embedder,
            robot: RobotStream::new(opts.log.clone()),
            glasses: match glasses {
                Some(g) => Glasses::External(Box::new(g)),
                None => Glasses::InLog(Box::new(GlassesStream::new(opts.glasses.clone()))),
            },
            glasses_begun,
            replayer,
            period: RobotPeriod::new(opts.robot_period_s),
            robot_ns: None,
            newest_ns: None,
            next_gaze: 0,
            first_gaze_ns: None,
            frames_dropped: 0,
            warnings: Vec::new(),
            fired: None,
            deferred: false,
            due: None,
            in_flight_ns: None,
            superseded: 0,
            fusion,
        })
    }

    /// Estimate robot frames elsewhere (`gazepick live`'s estimator thread), latest wins: a frame
    /// due waits in a slot of one ([`LogRun::next_job`]) and a newer one replaces it, so a
    /// trigger never waits behind an estimate and the newest frame is the one estimated. With a
    /// fixed [`RunOptions::robot_latency_ms`] gaze waits for an estimate due by its stamp (the
    /// answers of a log run); with the measured time an estimate counts as ready when it comes.
    pub fn defer_estimates(&mut self) {
        self.deferred = true;
    }

    /// The views fused so far ([`RunOptions::views`]), for whoever estimates the frames after
    /// [`LogRun::defer_estimates`]; hand them back with [`LogRun::restore_fusion`] before
    /// [`LogRun::finish`], so that the frame still due then is fused with them.
    pub fn take_fusion(&mut self) -> Option<Fusion> {
        self.fusion.take()
    }

    /// See [`LogRun::take_fusion`].
    pub fn restore_fusion(&mut self, fusion: Option<Fusion>) {
        self.fusion = fusion;
    }

    /// The frame to estimate next, when none is being estimated: hand its [`Estimated`] (or the
    /// error) back to [`LogRun::add_estimated`].
    pub fn next_job(&mut self) -> Option<EstimateJob> {
        if self.in_flight_ns.is_some() {
            return None;
        }
        let job = self.due.take()?;
        self.in_flight_ns = Some(job.stamp_ns());
        Some(job)
    }

    /// Robot frames due that a newer one replaced before they were estimated.
    pub fn superseded(&self) -> u64 {
        self.superseded
    }

    /// An estimate made from [`LogRun::next_job`]'s job: delivered as a log run delivers its own,
    /// then the gaze that waited for it is fed.
    pub fn add_estimated(&mut self, done: Result<Estimated>, sink: &mut dyn RunSink) -> Result<()> {
        self.in_flight_ns = None;
        let mut done = done?;
        if self.opts.robot_latency_ms.is_none() {
            // Ready when it came: the gaze fed already did not have it.
            done.rec.ready_ns = done.rec.ready_ns.max(self.newest_ns.unwrap_or(i64::MIN));
        }
        self.take_estimated(done, sink);
        match self.newest_ns {
            Some(n) => self.advance(Some(n), sink),
            None => Ok(()),
        }
    }

    fn take_estimated(&mut self, done: Estimated, sink: &mut dyn RunSink) {
        let Estimated { rec, image, prepared, warning } = done;
        self.warnings.extend(warning);
        sink.estimate(&rec, &image);
        self.replayer.add_prepared(rec, prepared);
    }

    /// With a fixed robot latency, the stamp from which gaze must wait for a frame handed out
    /// or due but not estimated yet.
    fn waits_for_estimate_ns(&self) -> Option<i64> {
        let latency_ms = self.opts.robot_latency_ms?;
        let after_ns = ((self.opts.robot_delay_ms + latency_ms) * 1e6) as i64;
        let due = self.due.as_ref().map(EstimateJob::stamp_ns);
        [self.in_flight_ns, due].into_iter().flatten().min().map(|t| t.saturating_add(after_ns))
    }

    /// Take one message in: what it makes due (estimates, triggers, answers) happens now, seen by
    /// `sink`.
    pub fn push(&mut self, msg: &Message<'_>, sink: &mut dyn RunSink) -> Result<()> {
        let robot = self.robot.push(msg).map_err(context(format!("reading the robot side of {}", self.input)))?;
        let glasses = match &mut self.glasses {
            Glasses::InLog(g) => g.push(msg).map_err(context(format!("reading the glasses side of {}", self.input)))?,
            Glasses::External(_) => None,
        };
        let newest = self.newest_ns.max(robot).max(glasses);
        if newest == self.newest_ns {
            return Ok(());
        }
        self.newest_ns = newest;
        self.advance(newest, sink)
    }

    /// Everything due at `newest_ns` (`None`: the end of the log, everything).
    fn advance(&mut self, newest_ns: Option<i64>, sink: &mut dyn RunSink) -> Result<()> {
        self.robot_side(newest_ns, sink)?;
        if self.glasses_chosen(newest_ns)? {
            return self.gaze_side(newest_ns, sink);
        }
        // Before the glasses side begins, estimates ready before any gaze can be are delivered
        // (what a gaze sample after them would do first), so their images need not wait.
        if let (Some(n), Glasses::InLog(g)) = (newest_ns, &self.glasses) {
            let before_gaze = g.first_gaze_ns().map_or(i64::MAX, |f| f.saturating_sub(1));
            let before_estimate = self.waits_for_estimate_ns().map_or(i64::MAX, |t| t.saturating_sub(1));
            let until = n.saturating_sub(self.opts.log.hold_ns).min(before_gaze).min(before_estimate);
            self.replayer.deliver_until(until, sink, self.clock)?;
        }
        Ok(())
    }

    /// Estimate the robot frames due.
    fn robot_side(&mut self, newest_ns: Option<i64>, sink: &mut dyn RunSink) -> Result<()> {
        let (period, range) = (&mut self.period, &mut self.robot_ns);
        let mut keep = |stamp: i64, _next: Option<i64>| {
            *range = Some(range.map_or((stamp, stamp), |(a, b)| (a.min(stamp), b.max(stamp))));
            period.keep(stamp)
        };
        let read = context(format!("reading the robot side of {}", self.input));
        let frames = match newest_ns {
            Some(n) => self.robot.ready(n, &mut keep).map_err(read)?,
            None => self.robot.finish(&mut keep).map_err(read)?,
        };
        if frames.is_empty() {
            return Ok(());
        }
        // The base frame the log's TF really has (`base_footprint`, the tree's root) from here on.
        let base_frame = self.robot.base_frame();
        self.opts.log.base_frame.clone_from(&base_frame);
        self.replayer.set_base_frame(&base_frame);
        for frame in frames {
            let job = EstimateJob { frame, opts: self.opts.clone(), input: self.input.clone() };
            if self.deferred && newest_ns.is_some() {
                self.superseded += u64::from(self.due.is_some());
                self.due = Some(job);
            } else {
                let done = job.run(self.embedder, self.fusion.as_mut(), self.clock)?;
                self.take_estimated(done, sink);
            }
        }
        Ok(())
    }

    /// Whether the glasses side is ready to be fed: its topics chosen (once the first gaze is
    /// due and they have shown up) and the replay started. Errors on a missing topic at the end
    /// or [`CHOOSE_WAIT_NS`] after the first gaze.
    fn glasses_chosen(&mut self, newest_ns: Option<i64>) -> Result<bool> {
        if self.glasses_begun {
            return Ok(true);
        }
        let Glasses::InLog(g) = &mut self.glasses else { return Ok(true) };
        let first = g.first_stamp_ns();
        let hold = self.opts.log.hold_ns;
        let due = |wait: i64| match (newest_ns, first) {
            (None, _) => true,
            (Some(n), Some(f)) => f.saturating_add(hold + wait) <= n,
            (Some(_), None) => false,
        };
        let ready = due(0) && g.can_choose();
        if !ready && !due(CHOOSE_WAIT_NS) {
            return Ok(false);
        }
        g.choose().map_err(context(format!("reading the glasses side of {}", self.input)))?;
        let log = g.log().ok_or_else(|| run_error(&self.input, "the glasses topics were not chosen".into()))?;
        self.replayer.set_camera(log.camera)?;
        self.glasses_begun = true;
        Ok(true)
    }

    /// Feed the gaze samples due, then drop what no later sample can need.
    fn gaze_side(&mut self, newest_ns: Option<i64>, sink: &mut dyn RunSink) -> Result<()> {
        let waits_for_estimate = self.waits_for_estimate_ns().filter(|_| newest_ns.is_some());
        let (replayer, tf) = (&mut self.replayer, self.robot.tf());
        let streamed = matches!(self.glasses, Glasses::InLog(_));
        let log = match &mut self.glasses {
            Glasses::InLog(g) => match g.log() {
                Some(l) => l,
                None => return Ok(()),
            },
            Glasses::External(l) => &mut **l,
        };
        self.first_gaze_ns = self.first_gaze_ns.or(log.gaze.first().map(|g| g.stamp_ns));
        let hold = self.opts.log.gaze_hold_ns;
        // Whether the data an answer reads is in: stamped at least a hold (and 1 ns) before the
        // newest.
        let has_data = |event: &TriggerEvent, log: &GlassesLog| match newest_ns {
            None => true,
            Some(n) => trigger_data_until(event, &log.frame_stamps_ns(), &self.opts.crops)
                .is_some_and(|until| until.saturating_add(hold.max(1)) <= n),
        };
        loop {
            if let Some(event) = self.fired {
                if !has_data(&event, log) {
                    if let Some(n) = newest_ns {
                        replayer.prepare_fired(&event, log, n, self.clock)?;
                    }
                    break;
                }
                self.fired = None;
                replayer.answer(event, log, tf, sink, self.clock)?;
            }
            let Some(s) = log.gaze.get(self.next_gaze) else { break };
            if newest_ns.is_some_and(|n| s.stamp_ns.saturating_add(hold) > n) {
                break;
            }
            // The glasses' pose at the sample (head compensation) must interpolate, not
            // extrapolate: a short hold waits for the transform after it, up to a log's hold.
            let waits_for_tf = self.opts.head_compensation && !tf.covers(&log.frame_id, s.stamp_ns);
            if waits_for_tf && newest_ns.is_some_and(|n| s.stamp_ns.saturating_add(HOLD_NS) > n) {
                break;
            }
            if waits_for_estimate.is_some_and(|t| s.stamp_ns >= t) {
                break;
            }
            self.fired = replayer.fire(self.next_gaze, log, tf, sink, self.clock)?;
            self.next_gaze += 1;
        }
        // A stream keeps a window: the next sample's fixation and the frames and gaze around it.
        if let (true, Some(n)) = (streamed, newest_ns) {
            let next = log.gaze.get(self.next_gaze).map_or(n.saturating_sub(hold), |s| s.stamp_ns);
            let next = self.fired.map_or(next, |e| e.stamp_ns.min(next));
            let keep_ns = (self.opts.dwell.dwell_ms * 1e6) as i64 + KEEP_MARGIN_NS;
            let cutoff = next.saturating_sub(keep_ns);
            let (frames, gaze) = (log.frames.len(), log.gaze.len());
            log.drop_before(cutoff, cutoff);
            self.frames_dropped += frames - log.frames.len();
            self.next_gaze -= gaze - log.gaze.len();
        }
        Ok(())
    }

    /// The end of the messages: everything still waiting is done; the report.
    pub fn finish(mut self, sink: &mut dyn RunSink) -> Result<Run> {
        // What is due and not estimated elsewhere is estimated here (deferred: fused with the
        // views the estimator held when they were given back, [`LogRun::restore_fusion`]).
        if let Some(job) = self.due.take() {
            let done = job.run(self.embedder, self.fusion.as_mut(), self.clock)?;
            self.take_estimated(done, sink);
        }
        self.in_flight_ns = None;
        self.advance(None, sink)?;
        if let Glasses::External(g) = &self.glasses {
            check_overlap(self.robot_ns, g, &self.input)?;
        }
        let log = match &mut self.glasses {
            Glasses::InLog(g) => g.log().map(|l| &*l),
            Glasses::External(l) => Some(&**l),
        }
        .ok_or_else(|| run_error(&self.input, "no glasses side".into()))?;
        if self.first_gaze_ns.is_none() {
            return Err(run_error(&self.input, format!("{} holds no gaze sample", log.gaze_topic)));
        }
        let replayer = self.replayer;
        let frames = self.frames_dropped + log.frames.len();
        let glasses_camera = log.camera;
        let mut report = replayer.finish_counted(log, frames, sink, self.clock)?;
        let mut warnings = self.warnings;
        warnings.extend(tf_warnings(self.robot.tf(), &self.input));
        report.warnings.splice(0..0, warnings);
        Ok(Run { report, glasses_camera, first_gaze_ns: self.first_gaze_ns })
    }
}

/// The whole method on the log read from `source` (named `input`; MCAP, a ROS 1 bag or a
/// rosbag2 bag, [`crate::io::messages`]), in one pass: its robot
/// side, and its glasses side unless `glasses` brings one from elsewhere (a Pupil Labs
/// recording, which must share the log's clock). `sink` sees the run as it goes.
pub fn run_stream(
    source: impl MessageSource,
    input: &str,
    glasses: Option<GlassesLog>,
    embedder: &dyn Embedder,
    opts: &RunOptions,
    clock: &dyn Fn() -> f64,
    sink: &mut dyn RunSink,
) -> Result<Run> {
    let mut run = LogRun::new(input, glasses, embedder, opts, clock)?;
    let limit = opts.log.record_length_limit.max(opts.glasses.record_length_limit);
    stream_messages(source, limit, |msg| {
        sink.message(&msg);
        run.push(&msg, sink)?;
        Ok(Flow::Go)
    })
    .map_err(|e| match e {
        // The run's own errors say which side and log already.
        e @ Error::Context { .. } => e,
        e => Error::Context { what: format!("reading {input}"), inner: Box::new(e) },
    })?;
    run.finish(sink)
}

/// [`run_stream`] on a log's bytes, keeping nothing aside.
pub fn run_log(
    bytes: &[u8],
    input: &str,
    glasses: Option<GlassesLog>,
    embedder: &dyn Embedder,
    opts: &RunOptions,
    clock: &dyn Fn() -> f64,
) -> Result<Run> {
    run_stream(bytes, input, glasses, embedder, opts, clock, &mut ())
}

/// A glasses recording from elsewhere must share the robot log's clock: its gaze must overlap
/// the robot frames' time range (within a minute), else no trigger can meet an estimate and
/// every answer would be a guess across clocks. The error names both ranges and the offset flag.
fn check_overlap(robot_ns: Option<(i64, i64)>, glasses: &GlassesLog, input: &str) -> Result<()> {
    let Some((r0, r1)) = robot_ns else { return Ok(()) };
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
