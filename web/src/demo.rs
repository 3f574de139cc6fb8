//! The browser demo's state: one log (robot side estimated once, the glasses frames kept), the
//! robot view embedded once per embedder, and the visitor's pointer as gaze.
//!
//! Everything is computed by `gazepick-core` exactly as `gazepick run` computes it
//! ([`gazepick_core::pipeline`]); this module keeps the pieces between calls and turns them into
//! pixels and JSON for the page. It is plain Rust (no wasm-bindgen types), so native tests can
//! drive it; `lib.rs` exports it.

use gazepick_core::cloud::DepthImage;
use gazepick_core::embed::{ColourTexture, Embedder, TableColourModel};
use gazepick_core::gaze::GazeSample;
use gazepick_core::log::{read_glasses_log, read_robot_log, GlassesLog, TfBuffer};
use gazepick_core::mcapread::{for_each_message, MAX_RECORD_BYTES};
use gazepick_core::onnx::OnnxEmbedder;
use gazepick_core::pipeline::{replay, robot_estimates, EstimateRecord, RunOptions, RunReport};
use gazepick_core::project::{robot_crops, silhouette_outline, RgbImage, RobotCrop};
use gazepick_core::session::{Answer, RobotView, Session};
use gazepick_core::trigger::{glasses_crop, DwellTrigger, IntentTrigger, TriggerEvent};
use gazepick_core::{Error, Result};
use glam::{DVec2, DVec3};
use serde::Serialize;
use serde_json::Value;

/// An estimate farther than this from an object's true centre is not that object, m (the
/// evaluation's rule, `gazepick_sim::eval::MATCH_RADIUS_M`).
pub const MATCH_RADIUS_M: f64 = 0.05;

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
    /// Visible share of the silhouette.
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
    /// Robot image size.
    pub robot_px: [u32; 2],
    /// The estimate shown (the log's last).
    pub estimate: EstimateRecord,
    /// Its objects.
    pub objects: Vec<ObjectView>,
    /// Glasses image size.
    pub glasses_px: [u32; 2],
    /// Glasses frames.
    pub glasses_frames: usize,
    /// The replay of the log's recorded gaze with the current embedder.
    pub replay: RunReport,
    /// Ground truth, when the log has it.
    pub truth: Option<Truth>,
    /// Load time by step, ms: read, estimate, embed (current embedder), replay.
    pub timings_ms: [f64; 4],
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

/// A loaded log.
struct Loaded {
    name: String,
    estimate: EstimateRecord,
    image: RgbImage,
    depth: DepthImage,
    crops: Vec<RobotCrop>,
    views: [Option<RobotView>; 2],
    background: Option<TableColourModel>,
    glasses: GlassesLog,
    tf: TfBuffer,
    frame: usize,
    frame_image: RgbImage,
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
    Error::NoCandidates { message: "no log loaded: drop an MCAP log on the page".into() }
}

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

    fn identify_options(&self, which: Which) -> gazepick_core::identify::IdentifyOptions {
        let mut o = self.options.identify;
        if let (Which::Network, Some(n)) = (which, &self.network) {
            o.max_distance = n.card().threshold;
        }
        o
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
            self.ensure_view(which)?;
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
        if l.glasses.gaze.is_empty() {
            // A log with scene frames but no recorded gaze: only the visitor's gaze.
            return Ok(empty_report(&l.name));
        }
        let opts = RunOptions { identify: self.identify_options(self.which), ..self.options.clone() };
        replay(
            &l.name,
            vec![l.estimate.clone()],
            std::slice::from_ref(&l.image),
            &l.glasses,
            &l.tf,
            self.embedder(self.which)?,
            &opts,
            self.clock.as_ref(),
        )
    }

    /// Load an MCAP log (robot depth + colour, glasses frames + gaze), replacing the last one.
    /// The old log stays loaded when the new one fails.
    pub fn load(&mut self, bytes: &[u8], name: &str) -> Result<&Summary> {
        let clock = &self.clock;
        let t0 = clock();
        let ctx = |what: &str| {
            let what = format!("{name}: {what}");
            move |e: Error| Error::Context { what, inner: Box::new(e) }
        };
        let robot = read_robot_log(bytes, &self.options.log).map_err(ctx("reading the robot side"))?;
        let glasses = read_glasses_log(bytes, &self.options.glasses).map_err(ctx("reading the glasses side"))?;
        if glasses.frames.is_empty() {
            return Err(Error::Run { input: name.into(), message: "no glasses scene frame in the log".into() });
        }
        let t1 = clock();
        let (mut estimates, mut images, _) = robot_estimates(&robot.frames, name, &self.options, clock.as_ref())?;
        let (Some(estimate), Some(image)) = (estimates.pop(), images.pop()) else {
            return Err(Error::Run { input: name.into(), message: "no robot depth frame in the log".into() });
        };
        let depth =
            robot.frames.iter().find(|f| f.stamp_ns == estimate.stamp_ns).map(|f| f.depth.clone()).ok_or_else(
                || Error::Run { input: name.into(), message: "the estimate's depth frame is gone".into() },
            )?;
        let camera = estimate.camera.ok_or_else(|| Error::Run { input: name.into(), message: "no camera".into() })?;
        let crops = robot_crops(&image, &camera, &estimate.masks)?;
        let t2 = clock();
        let objects = object_views(&estimate, &camera);
        let truth = read_truth(bytes, &estimate, &glasses);
        let frame = truth.as_ref().map_or(0, |t| t.frame);
        let frame_image = glasses.frames[frame].decode(&glasses.image_topic)?;
        let background = estimate.background.clone();
        let summary = Summary {
            log: name.to_string(),
            robot_px: [image.width_px, image.height_px],
            estimate: estimate.clone(),
            objects,
            glasses_px: [glasses.camera.width_px, glasses.camera.height_px],
            glasses_frames: glasses.frames.len(),
            replay: empty_report(name),
            truth,
            timings_ms: [t1 - t0, t2 - t1, 0.0, 0.0],
        };
        let trigger = DwellTrigger::new(glasses.camera, self.options.dwell)?;
        let old = self.loaded.replace(Loaded {
            name: name.to_string(),
            estimate,
            image,
            depth,
            crops,
            views: [None, None],
            background,
            glasses,
            tf: robot.tf,
            frame,
            frame_image,
            summary,
        });
        let rest = (|| -> Result<[f64; 2]> {
            let embed_ms = self.ensure_view(self.which)?;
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
                self.trigger = Some(trigger);
                let l = self.loaded.as_mut().ok_or_else(no_log)?;
                l.summary.timings_ms[2] = e;
                l.summary.timings_ms[3] = r;
                Ok(&l.summary)
            }
            Err(e) => {
                self.loaded = old;
                Err(e)
            }
        }
    }

    /// The last load's summary.
    pub fn summary(&self) -> Result<&Summary> {
        Ok(&self.loaded.as_ref().ok_or_else(no_log)?.summary)
    }

    /// Show glasses frame `k` (the wearer's view the pointer gazes on).
    pub fn show_frame(&mut self, k: usize) -> Result<()> {
        let l = self.loaded.as_mut().ok_or_else(no_log)?;
        let f = l.glasses.frames.get(k).ok_or_else(|| Error::BadOption {
            name: "glasses frame",
            value: k.to_string(),
            message: "past the last frame",
        })?;
        l.frame_image = f.decode(&l.glasses.image_topic)?;
        l.frame = k;
        Ok(())
    }

    /// The frame shown.
    pub fn frame(&self) -> Result<usize> {
        Ok(self.loaded.as_ref().ok_or_else(no_log)?.frame)
    }

    /// Gaze at `(x, y)` px of the shown glasses frame now: crop, embed, match.
    pub fn gaze_at(&mut self, x: f64, y: f64) -> Result<GazeAnswer> {
        let event = TriggerEvent { id: 0, stamp_ns: 0, fixation_start_ns: 0, x_px: x as f32, y_px: y as f32 };
        self.answer(event)
    }

    /// A pointer sample at `t_ms` (page clock) on the shown glasses frame; an answer when the
    /// dwell trigger fires (the fixation detector of the glasses, on pointer samples).
    pub fn pointer(&mut self, t_ms: f64, x: f64, y: f64) -> Result<Option<GazeAnswer>> {
        let trigger = self.trigger.as_mut().ok_or_else(no_log)?;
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
        let view = l.views[which as usize].clone().ok_or_else(no_log)?;
        let crop = glasses_crop(
            &l.frame_image,
            l.glasses.frames[l.frame].stamp_ns,
            DVec2::new(f64::from(event.x_px), f64::from(event.y_px)),
            self.options.crops.side_px,
        )?;
        let mut session = Session::resume(
            self.embedder(which)?,
            self.identify_options(which),
            self.options.variant,
            view,
            l.background.clone(),
        );
        let crop_box_px = crop.box_px.to_array();
        let answer = session.add_trigger(event, &[crop])?.ok_or_else(no_log)?;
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
        Ok(rgba(&self.loaded.as_ref().ok_or_else(no_log)?.frame_image))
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
    const P: [[u8; 3]; 8] = [
        [230, 25, 75],
        [60, 180, 75],
        [255, 225, 25],
        [0, 130, 200],
        [245, 130, 48],
        [145, 30, 180],
        [70, 240, 240],
        [240, 50, 230],
    ];
    P[k % P.len()]
}

fn rgba(img: &RgbImage) -> Vec<u8> {
    img.data.chunks_exact(3).flat_map(|p| [p[0], p[1], p[2], 255]).collect()
}

fn object_views(e: &EstimateRecord, camera: &gazepick_core::camera::CameraModel) -> Vec<ObjectView> {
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
                visible: m.map_or(0.0, |m| f64::from(m.visible_px) / f64::from(m.silhouette_px.max(1))),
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
