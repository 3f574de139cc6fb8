//! What the page is given: the JSON shapes of a load, an answer and the objects (each field's
//! meaning in its doc), and the truth a generated log carries. `www/gazepick.d.ts` declares the
//! same shapes for the page's scripts; a test checks the two agree.

use gazepick_core::base::image::RgbImage;
use gazepick_core::io::log::GlassesLog;
use gazepick_core::io::messages::{for_each_message, MAX_RECORD_BYTES};
use gazepick_core::matching::choice::EmbedderKind;
use gazepick_core::pipeline::{EstimateRecord, RunReport};
use gazepick_core::robot::project::silhouette_outline;
use gazepick_core::session::Answer;
use glam::DVec3;
use serde::Serialize;
use serde_json::Value;

/// An estimate farther than this from an object's true centre is not that object, m (the
/// evaluation's rule too).
pub use gazepick_sim::layout::MATCH_RADIUS_M;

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
    /// A scene generated and rendered in the page: the robot side only, with its truth.
    Generated,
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

/// What fusing a moving robot's views changed ([`gazepick_core::robot::fusion`]).
#[derive(Debug, Clone, Serialize)]
pub struct Refinement {
    /// Views fused into the estimate shown.
    pub views: usize,
    /// The first view's stamp and the last's, ns.
    pub stamps_ns: [i64; 2],
    /// Per object of the estimate shown: how far its centre moved from the first view's own
    /// estimate of it (the nearest within [`MATCH_RADIUS_M`]), mm; `None`: the first view did
    /// not find it.
    pub moved_mm: Vec<Option<f64>>,
    /// With ground truth: the true objects found by both, and their mean centre error in the
    /// first view alone and fused, mm.
    pub truth: Option<RefinedTruth>,
}

/// [`Refinement::truth`].
#[derive(Debug, Clone, Copy, Serialize)]
pub struct RefinedTruth {
    /// True objects found within [`MATCH_RADIUS_M`] by the first view and by the fused estimate.
    pub objects: usize,
    /// Their mean centre error in the first view alone, mm.
    pub first_view_mm: f64,
    /// And fused, mm.
    pub fused_mm: f64,
}

/// What fusing changed: the fused estimate `fused` against `first` (the first view alone),
/// with the true centres when the log has them.
pub(crate) fn refinement(first: &EstimateRecord, fused: &EstimateRecord, truth: Option<&[DVec3]>) -> Refinement {
    let nearest = |est: &EstimateRecord, c: DVec3| {
        est.objects
            .iter()
            .map(|o| o.superquadric.center_m.distance(c))
            .filter(|&d| d <= MATCH_RADIUS_M)
            .reduce(f64::min)
    };
    let moved_mm = fused.objects.iter().map(|o| nearest(first, o.superquadric.center_m).map(|d| d * 1e3)).collect();
    let truth = truth.map(|centres| {
        let both: Vec<(f64, f64)> =
            centres.iter().filter_map(|&c| Some((nearest(first, c)?, nearest(fused, c)?))).collect();
        let n = both.len().max(1) as f64;
        RefinedTruth {
            objects: both.len(),
            first_view_mm: both.iter().map(|b| b.0).sum::<f64>() / n * 1e3,
            fused_mm: both.iter().map(|b| b.1).sum::<f64>() / n * 1e3,
        }
    });
    Refinement { views: fused.views, stamps_ns: [first.stamp_ns, fused.stamp_ns], moved_mm, truth }
}

/// The last JSON message on `topic` of the log `bytes` (`None`: none, or not JSON).
fn json_message(bytes: &[u8], topic: &str) -> Option<Value> {
    let mut found = None;
    for_each_message(bytes, MAX_RECORD_BYTES, |m| {
        if m.channel.topic == topic {
            found = serde_json::from_slice(m.data).ok();
        }
        Ok(())
    })
    .ok()?;
    found
}

/// The true object centres of a generated log (its `/gazepick/ground_truth`), with their names,
/// and the scene's settled-pose fingerprint.
pub(crate) fn truth_centres(bytes: &[u8]) -> Option<(Vec<(String, DVec3)>, String)> {
    let scene = json_message(bytes, "/gazepick/ground_truth")?;
    let objects = scene["objects"]
        .as_array()?
        .iter()
        .map(|o| {
            let c = o["superquadric"]["center_m"].as_array()?;
            let c: Vec<f64> = c.iter().filter_map(Value::as_f64).collect();
            Some((o["name"].as_str()?.to_string(), DVec3::new(*c.first()?, *c.get(1)?, *c.get(2)?)))
        })
        .collect::<Option<Vec<_>>>()?;
    Some((objects, scene["pose_hash"].as_str().unwrap_or_default().to_string()))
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
    /// The load is deferred ([`crate::demo::Demo::set_defer_replay`]): the robot view is not
    /// embedded yet and `replay` is empty until [`crate::demo::Demo::replay_recorded`].
    pub replay_pending: bool,
    /// Warnings of the robot side (no TF: estimates in the camera frame, ...).
    pub warnings: Vec<String>,
    /// Ground truth, when the log has it.
    pub truth: Option<Truth>,
    /// The robot views fused into the estimate shown (a log whose robot camera moved), against
    /// the first view alone; `None` for one view.
    pub refinement: Option<Refinement>,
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
    pub embedder: EmbedderKind,
    /// Crop, embed and match, ms.
    pub compute_ms: f64,
    /// The glasses crop box.
    pub crop_box_px: [u32; 4],
}

/// The report of a replay that had nothing to replay.
pub(crate) fn empty_report(name: &str) -> RunReport {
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
        gaze_offset: None,
        warnings: Vec::new(),
    }
}

/// A colour per object.
pub fn palette(k: usize) -> [u8; 3] {
    use gazepick_core::robot::project::PALETTE;
    PALETTE[k % PALETTE.len()]
}

/// `img` as RGBA (opaque).
pub(crate) fn rgba(img: &RgbImage) -> Vec<u8> {
    img.data.chunks_exact(3).flat_map(|p| [p[0], p[1], p[2], 255]).collect()
}

/// The page's view of each estimated object: outline, boxes, shape and pose, visible share.
pub(crate) fn object_views(e: &EstimateRecord, camera: &gazepick_core::base::camera::CameraModel) -> Vec<ObjectView> {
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
pub(crate) fn read_truth(bytes: &[u8], estimate: &EstimateRecord, glasses: &GlassesLog) -> Option<Truth> {
    let ((objects, pose_hash), trial) = (truth_centres(bytes)?, json_message(bytes, "/gazepick/trial")?);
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
        pose_hash,
    })
}
