//! The browser demo's state: one log (robot side estimated once, the glasses frames kept), the
//! robot view embedded once per embedder, and the visitor's pointer as gaze.
//!
//! Everything is computed by `gazepick-core` exactly as `gazepick run` computes it
//! ([`gazepick_core::pipeline`]); this module keeps the pieces between calls and turns them into
//! pixels and JSON for the page. It is plain Rust (no wasm-bindgen types), so native tests can
//! drive it; `lib.rs` exports it.

mod load;
mod pixels;

use gazepick_core::base::cloud::DepthImage;
use gazepick_core::base::gaze::GazeSample;
use gazepick_core::base::image::RgbImage;
use gazepick_core::glasses::frames::{trigger_crops, StillFrame};
use gazepick_core::glasses::trigger::{DwellTrigger, IntentTrigger, TriggerEvent};
use gazepick_core::io::log::{GlassesLog, TfBuffer};
use gazepick_core::matching::choice::EmbedderKind;
use gazepick_core::matching::embed::{ColourTexture, Embedder};
use gazepick_core::matching::onnx::OnnxEmbedder;
use gazepick_core::pipeline::{replay, EstimateRecord, ReplayInput, RunOptions, RunReport};
use gazepick_core::robot::background::TableColourModel;
use gazepick_core::robot::project::RobotCrop;
use gazepick_core::session::{RobotView, Session};
use gazepick_core::{Error, Result};

use crate::page::{empty_report, palette, rgba, GazeAnswer, Summary};

/// The embedders the page offers (the fused one needs two networks' worth of work per crop and
/// is left to the CLI).
pub const PAGE_EMBEDDERS: [EmbedderKind; 2] = [EmbedderKind::Network, EmbedderKind::ColourTexture];

/// Robot frames a log's page load fuses at most (when its robot camera moved).
pub const PAGE_VIEWS: usize = 8;

/// The robot frames fused are at least this far apart, s of log time.
pub const PAGE_VIEW_PERIOD_S: f64 = 0.5;

/// The wearer's side of a loaded log: the glasses frames and the one shown.
struct Wearer {
    log: GlassesLog,
    frame: usize,
    image: RgbImage,
}

/// A loaded input.
struct Loaded {
    name: String,
    estimate: EstimateRecord,
    image: RgbImage,
    depth: DepthImage,
    crops: Vec<RobotCrop>,
    views: [Option<RobotView>; 2],
    background: Option<TableColourModel>,
    wearer: Option<Wearer>,
    tf: TfBuffer,
    base_frame: String,
    summary: Summary,
}

/// The demo.
pub struct Demo {
    network: Option<OnnxEmbedder>,
    baseline: ColourTexture,
    which: EmbedderKind,
    options: RunOptions,
    loaded: Option<Loaded>,
    trigger: Option<DwellTrigger>,
    clock: Box<dyn Fn() -> f64>,
    defer_replay: bool,
}

impl std::fmt::Debug for Demo {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Demo")
            .field("which", &self.which)
            .field("network", &self.network.is_some())
            .field("loaded", &self.loaded.as_ref().map(|l| l.name.clone()))
            .finish()
    }
}

fn no_log() -> Error {
    Error::NoCandidates { message: "no log loaded: drop an MCAP log, a ROS 1 bag or a PCD on the page".into() }
}

fn no_wearer(name: &str) -> Error {
    Error::Run {
        input: name.to_string(),
        message: "no wearer's view in this input (robot side only): click an object on the robot's view".into(),
    }
}

impl Demo {
    /// A demo matching with `network` (`None`: the baseline only); `clock` gives ms.
    pub fn new(network: Option<OnnxEmbedder>, clock: Box<dyn Fn() -> f64>) -> Self {
        let which = if network.is_some() { EmbedderKind::Network } else { EmbedderKind::ColourTexture };
        // The table colours are learnt at load whatever the embedder (the baseline needs them);
        // each embedder then uses them by its own rule (`options_for`).
        let mut options = RunOptions { glasses_background: true, ..RunOptions::default() };
        // One estimate per log: the demo shows one robot view.
        options.robot_period_s = f64::MAX;
        let baseline = ColourTexture::default();
        Self { network, baseline, which, options, loaded: None, trigger: None, clock, defer_replay: false }
    }

    /// A demo that will match with the network, which is not loaded yet: inputs load and their
    /// robot side is estimated meanwhile (the page draws its first scene while tract optimises the
    /// model); embedding and answering wait for [`Demo::set_network`]. Loads are deferred
    /// ([`Demo::set_defer_replay`]).
    pub fn awaiting_network(clock: Box<dyn Fn() -> f64>) -> Self {
        let mut demo = Self::new(None, clock);
        demo.which = EmbedderKind::Network;
        demo.defer_replay = true;
        demo
    }

    /// Give the demo its network (the one [`Demo::awaiting_network`] waits for, or a new one):
    /// robot views embedded with the old network are dropped.
    pub fn set_network(&mut self, network: OnnxEmbedder) {
        self.network = Some(network);
        if let Some(l) = self.loaded.as_mut() {
            l.views[Self::slot(EmbedderKind::Network)] = None;
        }
    }

    fn embedder(&self, which: EmbedderKind) -> Result<&dyn Embedder> {
        match which {
            EmbedderKind::Network => {
                self.network.as_ref().map(|n| n as &dyn Embedder).ok_or_else(|| Error::NoCandidates {
                    // Only a demo awaiting its network has the network chosen without one.
                    message: if self.which == EmbedderKind::Network {
                        "the network is still loading: the answer comes once it is".into()
                    } else {
                        "no network loaded: only the baseline".into()
                    },
                })
            }
            EmbedderKind::ColourTexture => Ok(&self.baseline),
            EmbedderKind::Fused => Err(Error::BadOption {
                name: "embedder",
                value: which.name().into(),
                message: "the page offers onnx and colour-texture (fused: the CLI's --embedder fused)",
            }),
        }
    }

    /// The pipeline's options with `which`: its unsure distance and glasses mask rule.
    fn options_for(&self, which: EmbedderKind) -> Result<RunOptions> {
        let mut o = self.options.clone();
        if let Some(l) = &self.loaded {
            o.log.base_frame = l.base_frame.clone();
        }
        o.identify.max_distance = which.max_distance(self.network.as_ref(), 0.0)?;
        o.glasses_background = which.glasses_background();
        Ok(o)
    }

    /// The slot of `which`'s robot view.
    fn slot(which: EmbedderKind) -> usize {
        PAGE_EMBEDDERS.iter().position(|&k| k == which).unwrap_or(0)
    }

    /// The dwell trigger's options (the pointer's and a dropped recording's).
    pub fn dwell_options(&self) -> gazepick_core::glasses::trigger::DwellOptions {
        self.options.dwell
    }

    /// Split stacked clusters, as `gazepick run --split-stacks` does (off by default, as there),
    /// from the next load on: the page loads its input again when the visitor switches it.
    pub fn set_split_stacks(&mut self, on: bool) {
        self.options.estimate.stacks.enabled = on;
    }

    /// Whether stacked clusters are split.
    pub fn split_stacks(&self) -> bool {
        self.options.estimate.stacks.enabled
    }

    /// Loads leave embedding the robot view and replaying the recorded gaze to
    /// [`Demo::replay_recorded`] (the page shows the scene first; off by default).
    pub fn set_defer_replay(&mut self, on: bool) {
        self.defer_replay = on;
    }

    /// Finish a deferred load: embed the robot view when a wearer can gaze at it, then replay the
    /// log's recorded gaze (the CLI's `run`, as a load does without deferral): the summary with
    /// both.
    pub fn replay_recorded(&mut self) -> Result<&Summary> {
        let has_wearer = self.loaded.as_ref().ok_or_else(no_log)?.wearer.is_some();
        let embed_ms = if has_wearer { Some(self.ensure_view(self.which)?) } else { None };
        let t = (self.clock)();
        let report = self.replay()?;
        let replay_ms = (self.clock)() - t;
        let l = self.loaded.as_mut().ok_or_else(no_log)?;
        l.summary.replay = report;
        l.summary.replay_pending = false;
        l.summary.timings_ms.replay_ms = replay_ms;
        if let Some(ms) = embed_ms.filter(|&ms| ms > 0.0) {
            l.summary.timings_ms.embed_ms = ms;
        }
        Ok(&l.summary)
    }

    /// The embedder in use.
    pub fn which(&self) -> EmbedderKind {
        self.which
    }

    /// Switch embedder (the robot view is embedded once per embedder).
    pub fn set_embedder(&mut self, which: EmbedderKind) -> Result<()> {
        self.embedder(which)?;
        self.which = which;
        if self.loaded.is_some() {
            if self.loaded.as_ref().is_some_and(|l| l.wearer.is_some()) {
                self.ensure_view(which)?;
            }
            let report = self.replay()?;
            if let Some(l) = self.loaded.as_mut() {
                l.summary.replay = report;
                l.summary.replay_pending = false;
            }
        }
        Ok(())
    }

    fn ensure_view(&mut self, which: EmbedderKind) -> Result<f64> {
        let slot = Self::slot(which);
        let embedder = self.embedder(which)?;
        let l = self.loaded.as_ref().ok_or_else(no_log)?;
        if l.views[slot].is_some() {
            return Ok(0.0);
        }
        let t0 = (self.clock)();
        let opts = self.options_for(which)?;
        let mut session = Session::new(embedder, opts.identify, opts.variant);
        let objects = l.estimate.objects.clone();
        let background = l.background.clone().filter(|_| opts.uses_table_colours());
        session.add_estimate(l.estimate.stamp_ns, &objects, &l.crops, background)?;
        let view = session.view().cloned();
        let ms = (self.clock)() - t0;
        if let Some(l) = self.loaded.as_mut() {
            l.views[slot] = view;
        }
        Ok(ms)
    }

    fn replay(&self) -> Result<RunReport> {
        let l = self.loaded.as_ref().ok_or_else(no_log)?;
        let Some(w) = l.wearer.as_ref().filter(|w| !w.log.gaze.is_empty()) else {
            // Robot side only, or scene frames without recorded gaze: only the visitor's gaze.
            return Ok(empty_report(&l.name));
        };
        let opts = self.options_for(self.which)?;
        let input = ReplayInput {
            input: &l.name,
            estimates: vec![EstimateRecord {
                background: l.estimate.background.clone().filter(|_| opts.uses_table_colours()),
                ..l.estimate.clone()
            }],
            images: std::slice::from_ref(&l.image),
            glasses: &w.log,
            tf: &l.tf,
        };
        replay(input, self.embedder(self.which)?, &opts, self.clock.as_ref())
    }

    /// The robot object at pixel `(u, v)` of the robot view: the one whose visible mask holds
    /// it, else the nearest whose box holds it; `None` off every object.
    pub fn pick(&self, u: f64, v: f64) -> Result<Option<usize>> {
        let l = self.loaded.as_ref().ok_or_else(no_log)?;
        if !(u.is_finite() && v.is_finite()) {
            return Err(Error::BadOption {
                name: "robot pixel",
                value: format!("({u}, {v})"),
                message: "not a number",
            });
        }
        let (uu, vv) = (u.floor(), v.floor());
        if uu < 0.0 || vv < 0.0 || uu >= f64::from(l.image.width_px) || vv >= f64::from(l.image.height_px) {
            return Ok(None);
        }
        let (uu, vv) = (uu as u32, vv as u32);
        let inside = |b: &[u32; 4]| uu >= b[0] && vv >= b[1] && uu < b[2] && vv < b[3];
        if let Some(m) = l.estimate.masks.iter().find(|m| inside(&m.crop_box_px.to_array()) && m.at(uu, vv)) {
            return Ok(Some(m.id));
        }
        let centre = |b: [u32; 4]| {
            let (cu, cv) = (f64::from(b[0] + b[2]) / 2.0, f64::from(b[1] + b[3]) / 2.0);
            (cu - u).hypot(cv - v)
        };
        Ok(l.estimate
            .masks
            .iter()
            .filter(|m| inside(&m.box_px.to_array()))
            .min_by(|a, b| centre(a.box_px.to_array()).total_cmp(&centre(b.box_px.to_array())))
            .map(|m| m.id))
    }

    /// The last load's summary.
    pub fn summary(&self) -> Result<&Summary> {
        Ok(&self.loaded.as_ref().ok_or_else(no_log)?.summary)
    }

    /// Show glasses frame `k` (the wearer's view the pointer gazes on).
    pub fn show_frame(&mut self, k: usize) -> Result<()> {
        let l = self.loaded.as_mut().ok_or_else(no_log)?;
        let w = l.wearer.as_mut().ok_or_else(|| no_wearer(&l.name))?;
        let f = w.log.frames.get(k).ok_or_else(|| Error::BadOption {
            name: "glasses frame",
            value: k.to_string(),
            message: "past the last frame",
        })?;
        w.image = f.decode(&w.log.image_topic)?;
        w.frame = k;
        Ok(())
    }

    /// The glasses frame shown (0 without a wearer's side).
    pub fn frame(&self) -> Result<usize> {
        Ok(self.loaded.as_ref().ok_or_else(no_log)?.wearer.as_ref().map_or(0, |w| w.frame))
    }

    /// Gaze at `(x, y)` px of the shown glasses frame now: crop, embed, match.
    pub fn gaze_at(&mut self, x: f64, y: f64) -> Result<GazeAnswer> {
        let event = TriggerEvent { id: 0, stamp_ns: 0, fixation_start_ns: 0, x_px: x as f32, y_px: y as f32 };
        self.answer(event)
    }

    /// A pointer sample at `t_ms` (page clock) on the shown glasses frame; an answer when the
    /// dwell trigger fires (the fixation detector of the glasses, on pointer samples).
    pub fn pointer(&mut self, t_ms: f64, x: f64, y: f64) -> Result<Option<GazeAnswer>> {
        let trigger = match (&self.loaded, self.trigger.as_mut()) {
            (None, _) => return Err(no_log()),
            (Some(l), None) => return Err(no_wearer(&l.name)),
            (Some(_), Some(t)) => t,
        };
        let sample = GazeSample { stamp_ns: (t_ms * 1e6) as i64, x_px: x as f32, y_px: y as f32, worn: true };
        match trigger.push(&sample) {
            Some(event) => self.answer(event).map(Some),
            None => Ok(None),
        }
    }

    /// Answer `event` on the shown frame: its crops cut by the pipeline's [`trigger_crops`] (the
    /// shown frame is the only one, the event's gaze the only sample), embedded and matched.
    fn answer(&mut self, event: TriggerEvent) -> Result<GazeAnswer> {
        let which = self.which;
        let t0 = (self.clock)();
        self.ensure_view(which)?;
        let opts = self.options_for(which)?;
        let l = self.loaded.as_ref().ok_or_else(no_log)?;
        let w = l.wearer.as_ref().ok_or_else(|| no_wearer(&l.name))?;
        let view = l.views[Self::slot(which)].clone().ok_or_else(no_log)?;
        let background = l.background.clone().filter(|_| opts.uses_table_colours());
        let stamp_ns = w.log.frames[w.frame].stamp_ns;
        let mut still = StillFrame::new(w.log.camera, stamp_ns, &w.image);
        let at_frame = TriggerEvent { stamp_ns, fixation_start_ns: stamp_ns, ..event };
        let gaze = [GazeSample { stamp_ns, x_px: event.x_px, y_px: event.y_px, worn: true }];
        let crops = trigger_crops(&mut still, &gaze, &at_frame, &opts.crops, background.as_ref(), None)?;
        let Some(first) = crops.crops.first() else {
            let (cw, ch) = (w.log.camera.width_px, w.log.camera.height_px);
            return Err(Error::Run {
                input: l.name.clone(),
                message: format!("the gaze ({}, {}) px is outside the {cw}x{ch} scene image", event.x_px, event.y_px),
            });
        };
        let crop_box_px = first.box_px.to_array();
        let mut session = Session::resume(self.embedder(which)?, opts.identify, opts.variant, view, background);
        let answer = session.add_trigger(event, &crops.crops)?.ok_or_else(no_log)?;
        Ok(GazeAnswer { answer, embedder: which, compute_ms: (self.clock)() - t0, crop_box_px })
    }
}
