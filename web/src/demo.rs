//! The browser demo's state: one log (robot side estimated once, the glasses frames kept), the
//! robot view embedded once per embedder, and the visitor's pointer as gaze.
//!
//! Everything is computed by `gazepick-core` exactly as `gazepick run` computes it
//! ([`gazepick_core::pipeline`]); this module keeps the pieces between calls and turns them into
//! pixels and JSON for the page. It is plain Rust (no wasm-bindgen types), so native tests can
//! drive it; `lib.rs` exports it.

use gazepick_core::base::cloud::DepthImage;
use gazepick_core::base::gaze::GazeSample;
use gazepick_core::base::image::RgbImage;
use gazepick_core::glasses::crop::snapped_glasses_crop;
use gazepick_core::glasses::trigger::{DwellTrigger, IntentTrigger, TriggerEvent};
use gazepick_core::io::log::{read_glasses_log, read_robot_log, GlassesLog, RobotFrame, TfBuffer};
use gazepick_core::io::mcapread::{for_each_message, MAX_RECORD_BYTES};
use gazepick_core::matching::embed::{ColourTexture, Embedder};
use gazepick_core::matching::onnx::OnnxEmbedder;
use gazepick_core::pipeline::{replay, robot_estimates, EstimateRecord, ReplayInput, RunOptions, RunReport};
use gazepick_core::robot::background::TableColourModel;
use gazepick_core::robot::project::{robot_crops, silhouette_outline, RobotCrop};
use gazepick_core::session::{Answer, RobotView, Session};
use gazepick_core::{Error, Result};
use glam::{DVec2, DVec3};
use serde::Serialize;
use serde_json::Value;

/// An estimate farther than this from an object's true centre is not that object, m (the
/// evaluation's rule too).
pub use gazepick_sim::layout::MATCH_RADIUS_M;

/// Which embedder matches crops.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Which {
    /// The Siamese network (the committed model).
    Network,
    /// The colour-texture baseline.
    Baseline,
}

impl Which {
    /// From the page's name.
    pub fn parse(name: &str) -> Result<Self> {
        match name {
            "network" | "onnx" => Ok(Self::Network),
            "baseline" | "colour-texture" => Ok(Self::Baseline),
            other => Err(Error::BadOption {
                name: "embedder",
                value: other.to_string(),
                message: "known: network, baseline",
            }),
        }
    }
}

/// What was loaded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Input {
    /// An MCAP log with both sides: robot RGB-D and the glasses' scene video with gaze.
    Log,
    /// An MCAP log with the robot side only: the visitor picks objects on the robot view.
    RobotLog,
    /// An organized PCD point cloud: the robot side only.
    Cloud,
}

/// A robot object as the page draws it.
#[derive(Debug, Clone, Serialize)]
pub struct ObjectView {
    /// Id in the estimate.
    pub id: usize,
    /// Superquadric outline in the robot image, px.
    pub outline: Vec<[f32; 2]>,
    /// Box of the projected superquadric `[u0, v0, u1, v1)`.
    pub box_px: [u32; 4],
    /// Crop box.
    pub crop_box_px: [u32; 4],
    /// Centre in `frame`, m.
    pub center_m: [f64; 3],
    /// Semi-axes, m.
    pub size_m: [f64; 3],
    /// Shape exponents.
    pub shape: [f64; 2],
    /// Yaw about the table normal, degrees.
    pub yaw_deg: f64,
    /// Visible share of the silhouette (at most 1).
    pub visible: f64,
}

/// The ground truth a generated log carries (`/gazepick/ground_truth`, `/gazepick/trial`).
#[derive(Debug, Clone, Serialize)]
pub struct Truth {
    /// Target object name.
    pub target_name: String,
    /// Target index in the layout (instance id `target + 1`).
    pub target: usize,
    /// The estimated object nearest the target's true centre (within [`MATCH_RADIUS_M`]).
    pub expected_object: Option<usize>,
    /// A glasses frame in the middle of the wearer's dwell on the target.
    pub frame: usize,
    /// Where the wearer's true (un-offset) gaze hit the target in that frame, px.
    pub pixel: Option<[f64; 2]>,
    /// Every object: name and estimated id (if found).
    pub objects: Vec<(String, Option<usize>)>,
    /// The settled-pose fingerprint of the scene.
    pub pose_hash: String,
}

/// What the page shows after a load.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    /// The log's name.
    pub log: String,
    /// What it was.
    pub input: Input,
    /// Robot image size.
    pub robot_px: [u32; 2],
    /// The estimate shown (the log's last).
    pub estimate: EstimateRecord,
    /// Its objects.
    pub objects: Vec<ObjectView>,
    /// Glasses image size (`[0, 0]` without a wearer's side).
    pub glasses_px: [u32; 2],
    /// Glasses frames.
    pub glasses_frames: usize,
    /// The replay of the log's recorded gaze with the current embedder.
    pub replay: RunReport,
    /// Warnings of the robot side (no TF: estimates in the camera frame, ...).
    pub warnings: Vec<String>,
    /// Ground truth, when the log has it.
    pub truth: Option<Truth>,
    /// Load time by step.
    pub timings_ms: LoadTimings,
}

/// How long loading an input took, by step, ms (the page's clock).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct LoadTimings {
    /// Reading the input (robot side, wearer side).
    pub read_ms: f64,
    /// The robot estimate (masks and table colours included).
    pub estimate_ms: f64,
    /// Embedding the robot crops with the current embedder.
    pub embed_ms: f64,
    /// Replaying the recorded gaze through the pipeline.
    pub replay_ms: f64,
}

/// An answer to the visitor's gaze.
#[derive(Debug, Clone, Serialize)]
pub struct GazeAnswer {
    /// The session's answer.
    #[serde(flatten)]
    pub answer: Answer,
    /// Embedder used.
    pub embedder: Which,
    /// Crop, embed and match, ms.
    pub compute_ms: f64,
    /// The glasses crop box.
    pub crop_box_px: [u32; 4],
}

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
    summary: Summary,
}

/// The demo.
pub struct Demo {
    network: Option<OnnxEmbedder>,
    baseline: ColourTexture,
    which: Which,
    options: RunOptions,
    loaded: Option<Loaded>,
    trigger: Option<DwellTrigger>,
    clock: Box<dyn Fn() -> f64>,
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
    Error::NoCandidates { message: "no log loaded: drop an MCAP log or a PCD on the page".into() }
}

fn no_wearer(name: &str) -> Error {
    Error::Run {
        input: name.to_string(),
        message: "no wearer's view in this input (robot side only): click an object on the robot's view".into(),
    }
}

/// The first bytes of an MCAP file.
const MCAP_MAGIC: &[u8] = b"\x89MCAP0\r\n";

impl Demo {
    /// A demo matching with `network` (`None`: the baseline only); `clock` gives ms.
    pub fn new(network: Option<OnnxEmbedder>, clock: Box<dyn Fn() -> f64>) -> Self {
        let which = if network.is_some() { Which::Network } else { Which::Baseline };
        let mut options = RunOptions { glasses_background: true, ..RunOptions::default() };
        // One estimate per log: the demo shows one robot view.
        options.robot_period_s = f64::MAX;
        Self { network, baseline: ColourTexture::default(), which, options, loaded: None, trigger: None, clock }
    }

    fn embedder(&self, which: Which) -> Result<&dyn Embedder> {
        match which {
            Which::Network => self
                .network
                .as_ref()
                .map(|n| n as &dyn Embedder)
                .ok_or_else(|| Error::NoCandidates { message: "no network loaded: only the baseline".into() }),
            Which::Baseline => Ok(&self.baseline),
        }
    }

    fn identify_options(&self, which: Which) -> gazepick_core::matching::identify::IdentifyOptions {
        let mut o = self.options.identify;
        if let (Which::Network, Some(n)) = (which, &self.network) {
            o.max_distance = n.card().threshold;
        }
        o
    }

    /// The dwell trigger's options (the pointer's and a dropped recording's).
    pub fn dwell_options(&self) -> gazepick_core::glasses::trigger::DwellOptions {
        self.options.dwell
    }

    /// The embedder in use.
    pub fn which(&self) -> Which {
        self.which
    }

    /// Switch embedder (the robot view is embedded once per embedder).
    pub fn set_embedder(&mut self, which: Which) -> Result<()> {
        self.embedder(which)?;
        self.which = which;
        if self.loaded.is_some() {
            if self.loaded.as_ref().is_some_and(|l| l.wearer.is_some()) {
                self.ensure_view(which)?;
            }
            let report = self.replay()?;
            if let Some(l) = self.loaded.as_mut() {
                l.summary.replay = report;
            }
        }
        Ok(())
    }

    fn ensure_view(&mut self, which: Which) -> Result<f64> {
        let slot = which as usize;
        let embedder = self.embedder(which)?;
        let l = self.loaded.as_ref().ok_or_else(no_log)?;
        if l.views[slot].is_some() {
            return Ok(0.0);
        }
        let t0 = (self.clock)();
        let mut session = Session::new(embedder, self.identify_options(which), self.options.variant);
        let objects = l.estimate.objects.clone();
        session.add_estimate(l.estimate.stamp_ns, &objects, &l.crops, l.background.clone())?;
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
        let opts = RunOptions { identify: self.identify_options(self.which), ..self.options.clone() };
        let input = ReplayInput {
            input: &l.name,
            estimates: vec![l.estimate.clone()],
            images: std::slice::from_ref(&l.image),
            glasses: &w.log,
            tf: &l.tf,
        };
        replay(input, self.embedder(self.which)?, &opts, self.clock.as_ref())
    }

    /// Load a dropped file: an MCAP log (robot side, with or without the wearer's) or an
    /// organized PCD, by its first bytes. The old input stays loaded when the new one fails.
    pub fn load(&mut self, bytes: &[u8], name: &str) -> Result<&Summary> {
        if bytes.starts_with(MCAP_MAGIC) {
            return self.load_log(bytes, name);
        }
        let head = String::from_utf8_lossy(&bytes[..bytes.len().min(512)]);
        if head.lines().any(|l| l.starts_with("# .PCD") || l.starts_with("VERSION") || l.starts_with("FIELDS")) {
            return self.load_pcd(bytes, name);
        }
        let shown: String = bytes.iter().take(8).map(|b| format!("{b:02x} ")).collect();
        Err(Error::Run {
            input: name.to_string(),
            message: format!(
                "neither an MCAP log (it starts with {shown}, not 89 4d 43 41 50 30 0d 0a) nor a PCD (no `# .PCD`, `VERSION` or `FIELDS` line); a Pupil Labs recording goes in as its files together"
            ),
        })
    }

    /// Load an MCAP log (robot depth + colour; glasses frames + gaze when it has them).
    pub fn load_log(&mut self, bytes: &[u8], name: &str) -> Result<&Summary> {
        let clock = &self.clock;
        let t0 = clock();
        let ctx = |what: &str| {
            let what = format!("{name}: {what}");
            move |e: Error| Error::Context { what, inner: Box::new(e) }
        };
        let robot = read_robot_log(bytes, &self.options.log).map_err(ctx("reading the robot side"))?;
        // The glasses reader's own rule: an image topic with `glasses` in its name (or the named one).
        let has_glasses = self.options.glasses.image_topic.is_some()
            || robot.topics.iter().any(|t| t.topic.contains("glasses") && t.schema.contains("Image"));
        let glasses = if has_glasses {
            let g = read_glasses_log(bytes, &self.options.glasses).map_err(ctx("reading the glasses side"))?;
            if g.frames.is_empty() {
                return Err(Error::Run { input: name.into(), message: "no glasses scene frame in the log".into() });
            }
            Some(g)
        } else {
            None
        };
        let t1 = clock();
        let input = if glasses.is_some() { Input::Log } else { Input::RobotLog };
        self.install(name, input, &robot.frames, robot.tf, glasses, Some(bytes), t1 - t0)
    }

    /// Load an organized PCD (robot side only; see [`RobotFrame::from_organized_cloud`]).
    pub fn load_pcd(&mut self, bytes: &[u8], name: &str) -> Result<&Summary> {
        let t0 = (self.clock)();
        let cloud = gazepick_core::io::pcd::read_pcd(bytes)
            .map_err(|e| Error::Context { what: format!("{name}: reading the PCD"), inner: Box::new(e) })?;
        let frame = RobotFrame::from_organized_cloud(&cloud, name)?;
        let t1 = (self.clock)();
        self.install(name, Input::Cloud, std::slice::from_ref(&frame), TfBuffer::default(), None, None, t1 - t0)
    }

    /// Estimate the robot side, crop, embed and replay; keep the old input on any error.
    #[allow(clippy::too_many_arguments)]
    fn install(
        &mut self,
        name: &str,
        input: Input,
        frames: &[RobotFrame],
        tf: TfBuffer,
        glasses: Option<GlassesLog>,
        log_bytes: Option<&[u8]>,
        read_ms: f64,
    ) -> Result<&Summary> {
        let clock = &self.clock;
        let t1 = clock();
        let (mut estimates, mut images, warnings) = robot_estimates(frames, name, &self.options, clock.as_ref())?;
        let (Some(estimate), Some(image)) = (estimates.pop(), images.pop()) else {
            return Err(Error::Run { input: name.into(), message: "no robot depth frame in the log".into() });
        };
        let depth =
            frames.iter().find(|f| f.stamp_ns == estimate.stamp_ns).map(|f| f.depth.clone()).ok_or_else(|| {
                Error::Run { input: name.into(), message: "the estimate's depth frame is gone".into() }
            })?;
        let camera = estimate.camera.ok_or_else(|| Error::Run { input: name.into(), message: "no camera".into() })?;
        let crops = robot_crops(&image, &camera, &estimate.masks)?;
        let t2 = clock();
        let objects = object_views(&estimate, &camera);
        let (wearer, truth, trigger) = match glasses {
            Some(g) => {
                let truth = log_bytes.and_then(|b| read_truth(b, &estimate, &g));
                let frame = truth.as_ref().map_or(0, |t| t.frame);
                let image = g.frames[frame].decode(&g.image_topic)?;
                let trigger = DwellTrigger::new(g.camera, self.options.dwell)?;
                (Some(Wearer { log: g, frame, image }), truth, Some(trigger))
            }
            None => (None, None, None),
        };
        let background = estimate.background.clone();
        let summary = Summary {
            log: name.to_string(),
            input,
            robot_px: [image.width_px, image.height_px],
            estimate: estimate.clone(),
            objects,
            glasses_px: wearer.as_ref().map_or([0, 0], |w| [w.log.camera.width_px, w.log.camera.height_px]),
            glasses_frames: wearer.as_ref().map_or(0, |w| w.log.frames.len()),
            replay: empty_report(name),
            warnings,
            truth,
            timings_ms: LoadTimings { read_ms, estimate_ms: t2 - t1, ..LoadTimings::default() },
        };
        let old = self.loaded.replace(Loaded {
            name: name.to_string(),
            estimate,
            image,
            depth,
            crops,
            views: [None, None],
            background,
            wearer,
            tf,
            summary,
        });
        let rest = (|| -> Result<[f64; 2]> {
            // The robot view is embedded now only when a wearer can gaze at it.
            let has_wearer = self.loaded.as_ref().is_some_and(|l| l.wearer.is_some());
            let embed_ms = if has_wearer { self.ensure_view(self.which)? } else { 0.0 };
            let t = (self.clock)();
            let report = self.replay()?;
            let replay_ms = (self.clock)() - t;
            if let Some(l) = self.loaded.as_mut() {
                l.summary.replay = report;
            }
            Ok([embed_ms, replay_ms])
        })();
        match rest {
            Ok([e, r]) => {
                self.trigger = trigger;
                let l = self.loaded.as_mut().ok_or_else(no_log)?;
                l.summary.timings_ms.embed_ms = e;
                l.summary.timings_ms.replay_ms = r;
                Ok(&l.summary)
            }
            Err(e) => {
                self.loaded = old;
                Err(e)
            }
        }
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

    fn answer(&mut self, event: TriggerEvent) -> Result<GazeAnswer> {
        let which = self.which;
        let t0 = (self.clock)();
        self.ensure_view(which)?;
        let l = self.loaded.as_ref().ok_or_else(no_log)?;
        let w = l.wearer.as_ref().ok_or_else(|| no_wearer(&l.name))?;
        let view = l.views[which as usize].clone().ok_or_else(no_log)?;
        let gaze = DVec2::new(f64::from(event.x_px), f64::from(event.y_px));
        let crops = self
            .options
            .crops
            .sides_px()
            .map(|side| {
                let stamp = w.log.frames[w.frame].stamp_ns;
                snapped_glasses_crop(&w.image, stamp, gaze, side, l.background.as_ref(), &self.options.crops.snap)
                    .map(|(c, _)| c)
            })
            .collect::<Result<Vec<_>>>()?;
        let mut session = Session::resume(
            self.embedder(which)?,
            self.identify_options(which),
            self.options.variant,
            view,
            l.background.clone(),
        );
        let crop_box_px = crops[0].box_px.to_array();
        let answer = session.add_trigger(event, &crops)?.ok_or_else(no_log)?;
        Ok(GazeAnswer { answer, embedder: which, compute_ms: (self.clock)() - t0, crop_box_px })
    }

    /// The robot colour image as RGBA, with the visible masks tinted when `masks`.
    pub fn robot_rgba(&self, masks: bool) -> Result<Vec<u8>> {
        let l = self.loaded.as_ref().ok_or_else(no_log)?;
        let mut out = rgba(&l.image);
        if masks {
            let w = l.image.width_px;
            for (k, m) in l.estimate.masks.iter().enumerate() {
                let c = palette(k);
                let b = m.crop_box_px;
                for v in b.v0..b.v1 {
                    for u in b.u0..b.u1 {
                        if m.at(u, v) {
                            let i = 4 * (v * w + u) as usize;
                            for (ch, &cc) in c.iter().enumerate() {
                                out[i + ch] = ((u16::from(out[i + ch]) + u16::from(cc)) / 2) as u8;
                            }
                        }
                    }
                }
            }
        }
        Ok(out)
    }

    /// The robot depth as RGBA (near warm, far cool, no return black), and its size.
    pub fn depth_rgba(&self) -> Result<(u32, u32, Vec<u8>)> {
        let d = &self.loaded.as_ref().ok_or_else(no_log)?.depth;
        let n = d.width_px as usize * d.height_px as usize;
        let z: Vec<Option<f32>> = (0..n).map(|i| d.depth_m(i)).collect();
        let lo = z.iter().flatten().copied().fold(f32::INFINITY, f32::min);
        let hi = z.iter().flatten().copied().fold(0.0f32, f32::max);
        let span = (hi - lo).max(1e-3);
        let mut out = Vec::with_capacity(n * 4);
        for z in z {
            match z {
                Some(z) => {
                    let t = (z - lo) / span;
                    let mid = 1.0 - (2.0 * t - 1.0).abs();
                    out.extend([(255.0 * (1.0 - t)) as u8, (255.0 * mid) as u8, (255.0 * t) as u8, 255]);
                }
                None => out.extend([0, 0, 0, 255]),
            }
        }
        Ok((d.width_px, d.height_px, out))
    }

    /// The shown glasses frame as RGBA.
    pub fn glasses_rgba(&self) -> Result<Vec<u8>> {
        let l = self.loaded.as_ref().ok_or_else(no_log)?;
        Ok(rgba(&l.wearer.as_ref().ok_or_else(|| no_wearer(&l.name))?.image))
    }

    /// Robot crop `i` (in mask order) as (width, height, RGBA), masked or plain.
    pub fn crop_rgba(&self, i: usize, masked: bool) -> Result<(u32, u32, Vec<u8>)> {
        let l = self.loaded.as_ref().ok_or_else(no_log)?;
        let c = l.crops.get(i).ok_or_else(|| Error::BadOption {
            name: "crop",
            value: i.to_string(),
            message: "no such robot crop",
        })?;
        let img = if masked { &c.masked } else { &c.plain };
        Ok((img.width_px, img.height_px, rgba(img)))
    }

    /// Ids of the robot crops, in order.
    pub fn crop_ids(&self) -> Result<Vec<usize>> {
        Ok(self.loaded.as_ref().ok_or_else(no_log)?.crops.iter().map(|c| c.id).collect())
    }
}

/// A glasses recording on its own (no robot side), as the page shows it: the gaze trace, the
/// core's triggers on it, and how the core's fixations agree with the device's.
#[derive(Debug, Clone, Serialize)]
pub struct RecordingSummary {
    /// `neon-native` (the device's own files) or `pupil-cloud` (a Pupil Cloud CSV export).
    pub source: &'static str,
    /// Files read.
    pub files: Vec<String>,
    /// Gaze samples.
    pub samples: usize,
    /// First to last gaze sample, s.
    pub duration_s: f64,
    /// Share of samples with the glasses worn and a finite gaze point.
    pub valid_share: f64,
    /// The scene camera's size, px.
    pub camera_px: [u32; 2],
    /// What the core's dwell trigger fires on the recorded gaze (as in `gazepick run`).
    pub triggers: Vec<TriggerEvent>,
    /// The core's I-VT fixations against the device's (`None`: the recording has none).
    pub fixations: Option<gazepick_core::glasses::fixations::FixationAgreement>,
    /// The gaze trace for drawing: `[t s, x px, y px]`, at most [`TRACE_POINTS`] (evenly
    /// subsampled), invalid samples left out.
    pub trace: Vec<[f32; 3]>,
}

/// Most points of [`RecordingSummary::trace`].
pub const TRACE_POINTS: usize = 2000;

/// Read a glasses recording dropped as its files (`name -> bytes`): a Pupil Cloud export when
/// `gaze.csv` is among them, else Neon's native format; run the core's dwell trigger and fixation
/// detector on it. The scene camera comes from the recording (Neon's `calibration.bin`, the
/// export's `scene_camera.json`); without one there is nothing to measure angles with.
pub fn recording_summary(
    files: &std::collections::BTreeMap<String, &[u8]>,
    dwell: gazepick_core::glasses::trigger::DwellOptions,
) -> Result<RecordingSummary> {
    use gazepick_core::glasses::fixations::{detect_fixations, fixation_agreement, FixationOptions};
    let (source, rec, read) = if let Some(gaze_csv) = files.get("gaze.csv") {
        let get = |n: &str| files.get(n).copied();
        let export = gazepick_core::io::pupil::CloudExport {
            gaze_csv,
            world_timestamps_csv: get("world_timestamps.csv"),
            fixations_csv: get("fixations.csv"),
            blinks_csv: get("blinks.csv"),
            scene_camera_json: get("scene_camera.json"),
            size_px: None,
        };
        let read = ["gaze.csv", "world_timestamps.csv", "fixations.csv", "blinks.csv", "scene_camera.json"]
            .iter()
            .filter(|n| files.contains_key(**n))
            .map(|n| n.to_string())
            .collect();
        ("pupil-cloud", gazepick_core::io::pupil::read_cloud_export(&export)?, read)
    } else {
        let native = gazepick_core::io::neon::read_native(files)?;
        ("neon-native", native.recording, native.files_read)
    };
    let camera = rec.camera.ok_or_else(|| Error::Run {
        input: source.to_string(),
        message: "no scene camera in the recording (Neon: calibration.bin; Pupil Cloud: scene_camera.json)".into(),
    })?;
    let mut trigger = DwellTrigger::new(camera, dwell)?;
    let triggers: Vec<TriggerEvent> = rec.gaze.iter().filter_map(|g| trigger.push(g)).collect();
    let fixations = (!rec.fixations.is_empty()).then(|| {
        fixation_agreement(&rec.fixations, &detect_fixations(&rec.gaze, &camera, &FixationOptions::default()))
    });
    let valid: Vec<&GazeSample> =
        rec.gaze.iter().filter(|g| g.worn && g.x_px.is_finite() && g.y_px.is_finite()).collect();
    let t0 = rec.gaze.first().map_or(0, |g| g.stamp_ns);
    let step = valid.len().div_ceil(TRACE_POINTS).max(1);
    let trace =
        valid.iter().step_by(step).map(|g| [((g.stamp_ns - t0) as f64 * 1e-9) as f32, g.x_px, g.y_px]).collect();
    Ok(RecordingSummary {
        source,
        files: read,
        samples: rec.gaze.len(),
        duration_s: rec.gaze.last().map_or(0.0, |g| (g.stamp_ns - t0) as f64 * 1e-9),
        valid_share: valid.len() as f64 / rec.gaze.len().max(1) as f64,
        camera_px: [camera.width_px, camera.height_px],
        triggers,
        fixations,
        trace,
    })
}

fn empty_report(name: &str) -> RunReport {
    RunReport {
        log: name.to_string(),
        estimates: Vec::new(),
        glasses_topic: String::new(),
        gaze_topic: String::new(),
        glasses_frames: 0,
        gaze: Default::default(),
        head_oriented_samples: 0,
        embedder: String::new(),
        answers: Vec::new(),
        skipped: Vec::new(),
        warnings: Vec::new(),
    }
}

/// A colour per object.
pub fn palette(k: usize) -> [u8; 3] {
    use gazepick_core::robot::project::PALETTE;
    PALETTE[k % PALETTE.len()]
}

fn rgba(img: &RgbImage) -> Vec<u8> {
    img.data.chunks_exact(3).flat_map(|p| [p[0], p[1], p[2], 255]).collect()
}

fn object_views(e: &EstimateRecord, camera: &gazepick_core::base::camera::CameraModel) -> Vec<ObjectView> {
    e.objects
        .iter()
        .map(|o| {
            let sq = &o.superquadric;
            let m = e.masks.iter().find(|m| m.id == o.id);
            ObjectView {
                id: o.id,
                outline: silhouette_outline(sq, camera, &e.camera_from_frame, 16)
                    .iter()
                    .map(|p| [p.x as f32, p.y as f32])
                    .collect(),
                box_px: m.map_or([0; 4], |m| m.box_px.to_array()),
                crop_box_px: m.map_or([0; 4], |m| m.crop_box_px.to_array()),
                center_m: sq.center_m.to_array(),
                size_m: sq.size_m,
                shape: sq.shape,
                yaw_deg: o.yaw_rad.to_degrees(),
                // Capped: on real clouds the visible mask can overflow a fit smaller than the points.
                visible: m.map_or(0.0, |m| (f64::from(m.visible_px) / f64::from(m.silhouette_px.max(1))).min(1.0)),
            }
        })
        .collect()
}

/// The truth of a generated log, if it has `/gazepick/ground_truth` and `/gazepick/trial`. A log
/// without them (a real recording) has none; a malformed one is ignored too (truth is only shown).
fn read_truth(bytes: &[u8], estimate: &EstimateRecord, glasses: &GlassesLog) -> Option<Truth> {
    let (mut scene, mut trial): (Option<Value>, Option<Value>) = (None, None);
    for_each_message(bytes, MAX_RECORD_BYTES, |m| {
        match m.channel.topic.as_str() {
            "/gazepick/ground_truth" => scene = serde_json::from_slice(m.data).ok(),
            "/gazepick/trial" => trial = serde_json::from_slice(m.data).ok(),
            _ => {}
        }
        Ok(())
    })
    .ok()?;
    let (scene, trial) = (scene?, trial?);
    let objects: Vec<(String, DVec3)> = scene["objects"]
        .as_array()?
        .iter()
        .filter_map(|o| {
            let c = o["superquadric"]["center_m"].as_array()?;
            let c: Vec<f64> = c.iter().filter_map(Value::as_f64).collect();
            Some((o["name"].as_str()?.to_string(), DVec3::new(*c.first()?, *c.get(1)?, *c.get(2)?)))
        })
        .collect();
    let found = |c: DVec3| {
        estimate
            .objects
            .iter()
            .map(|o| (o.id, o.superquadric.center_m.distance(c)))
            .filter(|&(_, d)| d <= MATCH_RADIUS_M)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(id, _)| id)
    };
    let target = usize::try_from(trial["target"].as_u64()?).ok()?;
    let dwell: Vec<i64> = trial["dwell_ns"].as_array()?.iter().filter_map(Value::as_i64).collect();
    let mid = (*dwell.first()? + *dwell.get(1)?) / 2;
    let stamps = glasses.frame_stamps_ns();
    let frame = (0..stamps.len()).min_by_key(|&k| (stamps[k] - mid).abs())?;
    // The true gaze pixel on the target at the sample nearest that frame.
    let truth = trial["truth"].as_array()?;
    let id = target as u64 + 1;
    let pixel = glasses
        .gaze
        .iter()
        .zip(truth)
        .filter(|(_, t)| t["id"].as_u64() == Some(id) && !t["blink"].as_bool().unwrap_or(false))
        .min_by_key(|(s, _)| (s.stamp_ns - stamps[frame]).abs())
        .and_then(|(_, t)| {
            let p = t["pixel"].as_array()?;
            Some([p.first()?.as_f64()?, p.get(1)?.as_f64()?])
        });
    Some(Truth {
        target_name: trial["target_name"].as_str()?.to_string(),
        target,
        expected_object: found(objects.get(target)?.1),
        frame,
        pixel,
        objects: objects.iter().map(|(n, c)| (n.clone(), found(*c))).collect(),
        pose_hash: scene["pose_hash"].as_str().unwrap_or_default().to_string(),
    })
}
