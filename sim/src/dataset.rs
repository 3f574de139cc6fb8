//! The training dataset of the matching network: per object instance, robot crops (plain and with
//! everything but the object blacked out, the paper's §4.3 masks from ground truth) and glasses
//! crops around the measured gaze point while the wearer dwells on it.
//!
//! Splits are by scene (a scene's crops all land in one split, drawn from its seed), and a set of
//! held-out objects never appears in training or validation scenes: they are the "new objects
//! without retraining" of the evaluation. Everything is a function of the spec and the seed.

use gazepick_core::base::rng::SplitMix64;
use serde::Serialize;

use crate::catalog::Catalog;
use crate::egocam::{square_region, EgoOptions, Egocam, Shot};
use crate::error::{Error, Result};
use crate::layout::Layout;
use crate::scene::{ObjectTruth, Scene, World};
use crate::spec::SceneSpec;
use crate::wearer::{plan_trial, SceneRays, Trial};

pub use crate::dataset_spec::DatasetSpec;

/// Which split a scene belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, PartialOrd, Ord)]
#[serde(rename_all = "lowercase")]
pub enum Split {
    /// Training.
    Train,
    /// Validation (early stopping).
    Val,
    /// Test.
    Test,
}

impl Split {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::Val => "val",
            Split::Test => "test",
        }
    }
}

/// The split of the scene with seed `scene_seed`.
pub fn split_of(spec: &DatasetSpec, scene_seed: u64) -> Split {
    let u = SplitMix64::new(scene_seed ^ 0x5851_f42d_4c95_7f2d).next_f64();
    if u < spec.splits[0] {
        Split::Train
    } else if u < spec.splits[0] + spec.splits[1] {
        Split::Val
    } else {
        Split::Test
    }
}

/// The pools of a dataset: training/validation scenes (held-out objects removed) and test scenes
/// (everything). Fails on unknown held-out names and on a training pool too small for the count.
pub fn pools(spec: &SceneSpec, catalog: &Catalog, pool: &[usize], file: &str) -> Result<(Vec<usize>, Vec<usize>)> {
    let mut held = Vec::new();
    for name in &spec.dataset.held_out {
        held.push(catalog.index_of(name).ok_or_else(|| Error::UnknownObject {
            file: format!("{file}: dataset.held_out"),
            name: name.clone(),
            known: catalog.names(),
        })?);
    }
    let train: Vec<usize> = pool.iter().copied().filter(|i| !held.contains(i)).collect();
    if train.len() < spec.objects.count {
        return Err(Error::ImpossibleSpec {
            spec: spec.name.clone(),
            reason: format!(
                "objects.count {} but only {} pool objects are left for training after dataset.held_out {:?}",
                spec.objects.count,
                train.len(),
                spec.dataset.held_out
            ),
        });
    }
    Ok((train, pool.to_vec()))
}

/// Which camera a crop comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum CropCamera {
    /// The robot's Xtion.
    Robot,
    /// The glasses' scene camera.
    Glasses,
}

/// One line of `index.jsonl`.
#[derive(Debug, Clone, Serialize)]
pub struct CropRecord {
    /// PNG file, relative to the dataset folder.
    pub file: String,
    /// Camera.
    pub camera: CropCamera,
    /// `plain` or `masked` (robot), `plain` (glasses).
    pub variant: &'static str,
    /// Catalog name of the object (the class).
    pub object: String,
    /// Look-alike family.
    pub family: Option<String>,
    /// Whether the object is held out of training.
    pub held_out: bool,
    /// Instance id in the scene.
    pub instance_id: u32,
    /// Scene index in the run.
    pub scene_index: usize,
    /// Scene seed.
    pub scene_seed: u64,
    /// Split.
    pub split: Split,
    /// Visible fraction of the object in the robot view.
    pub visible_fraction: f64,
    /// Crop box `[u0, v0, u1, v1)` in the source image, px.
    pub crop_box_px: [u32; 4],
    /// Glasses crops: trial seed.
    pub trial_seed: Option<u64>,
    /// Glasses crops: frame stamp, ns.
    pub stamp_ns: Option<i64>,
    /// Glasses crops: the measured gaze point the crop is centred on (before jitter), px.
    pub gaze_px: Option<[f32; 2]>,
    /// Glasses crops: fraction of the crop's pixels showing the object.
    pub target_fraction: Option<f64>,
    /// Glasses crops: what the un-offset gaze hits (renderer id; the object's id when on target).
    pub gaze_truth_id: Option<u32>,
    /// Glasses crops: sub-frames rendered (motion blur).
    pub subframes: Option<u32>,
}

/// A crop image with its record.
#[derive(Debug, Clone)]
pub struct Crop {
    /// Index record.
    pub record: CropRecord,
    /// Width, px.
    pub width_px: u32,
    /// Height, px.
    pub height_px: u32,
    /// RGB, 8 bits.
    pub rgb: Vec<u8>,
}

/// What happened to the trials of one scene.
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct SceneStats {
    /// Trials planned.
    pub trials: u32,
    /// Trials whose target no standing point showed.
    pub not_visible: u32,
    /// Glasses crops skipped because the measured gaze left the image.
    pub gaze_outside: u32,
}

/// Cut a box out of an RGB image; pixels where `keep` is false become black.
fn cut(rgb: &[u8], width: u32, b: [u32; 4], keep: impl Fn(usize) -> bool) -> Vec<u8> {
    let mut out = Vec::with_capacity(((b[2] - b[0]) * (b[3] - b[1]) * 3) as usize);
    for v in b[1]..b[3] {
        for u in b[0]..b[2] {
            let i = (v * width + u) as usize;
            let px = rgb.get(i * 3..i * 3 + 3).unwrap_or(&[0, 0, 0]);
            out.extend_from_slice(if keep(i) { px } else { &[0, 0, 0] });
        }
    }
    out
}

/// The crops of one generated scene: per object, the robot's (plain and masked) and the glasses'
/// from `trials_per_object` wearer trials looking at it.
pub fn scene_crops(
    world: &mut World,
    egocam: &Egocam,
    spec: &SceneSpec,
    scene: &Scene,
    scene_index: usize,
    split: Split,
    stamp_ns: i64,
) -> Result<(Vec<Crop>, SceneStats)> {
    let ds = &spec.dataset;
    let seed = scene.truth.seed;
    let layout = &scene.layout;
    let rays = SceneRays::new(layout, &world.assets)?;
    let mut crops = Vec::new();
    let mut stats = SceneStats::default();
    let stem = format!("crops/{scene_index:06}");
    for (k, obj) in scene.truth.objects.iter().enumerate() {
        let base = CropRecord {
            file: String::new(),
            camera: CropCamera::Robot,
            variant: "plain",
            object: obj.name.clone(),
            family: obj.family.clone(),
            held_out: ds.held_out.contains(&obj.name),
            instance_id: obj.id,
            scene_index,
            scene_seed: seed,
            split,
            visible_fraction: obj.visible_fraction,
            crop_box_px: [0; 4],
            trial_seed: None,
            stamp_ns: None,
            gaze_px: None,
            target_fraction: None,
            gaze_truth_id: None,
            subframes: None,
        };
        crops.extend(robot_crops(scene, obj, ds.robot_margin_px, &base, &stem));
        for j in 0..ds.trials_per_object {
            let trial_seed = SplitMix64::new(seed ^ (u64::from(obj.id) << 32) ^ u64::from(j)).next_u64();
            stats.trials += 1;
            let trial = match plan_trial(layout, &world.catalog, &rays, k, &spec.wearer, trial_seed, stamp_ns) {
                Ok(t) => t,
                Err(Error::TargetNotVisible { .. }) => {
                    stats.not_visible += 1;
                    continue;
                }
                Err(e) => return Err(e),
            };
            let named = TrialCrops { trial: &trial, index: j, base: &base, stem: &stem };
            crops.extend(glasses_crops(world, egocam, spec, layout, &named, &mut stats)?);
        }
    }
    Ok((crops, stats))
}

/// The robot's crops of `obj`: its unoccluded box (what a projected superquadric gives) plus
/// `margin_px`, plain and masked to its own pixels.
fn robot_crops(scene: &Scene, obj: &ObjectTruth, margin_px: u32, base: &CropRecord, stem: &str) -> Vec<Crop> {
    let (w, h) = (scene.frame.width_px, scene.frame.height_px);
    let Some(b) = obj.unoccluded_bbox_px else { return Vec::new() };
    let m = margin_px;
    let b = [b[0].saturating_sub(m), b[1].saturating_sub(m), (b[2] + m).min(w), (b[3] + m).min(h)];
    if b[2] <= b[0] || b[3] <= b[1] {
        return Vec::new();
    }
    let plain = cut(&scene.rgb, w, b, |_| true);
    let masked = cut(&scene.rgb, w, b, |i| scene.frame.ids.get(i) == Some(&obj.id));
    [("plain", plain), ("masked", masked)]
        .into_iter()
        .map(|(variant, rgb)| Crop {
            record: CropRecord {
                file: format!("{stem}_{:02}_robot_{variant}.png", obj.id),
                camera: CropCamera::Robot,
                variant,
                crop_box_px: b,
                ..base.clone()
            },
            width_px: b[2] - b[0],
            height_px: b[3] - b[1],
            rgb,
        })
        .collect()
}

/// One wearer trial at an object, and how its crops are named.
struct TrialCrops<'a> {
    trial: &'a Trial,
    /// The trial's index at its object.
    index: u32,
    /// The object's record.
    base: &'a CropRecord,
    stem: &'a str,
}

/// The glasses' crops of one trial: `crops_per_trial` frames drawn inside the dwell (after its
/// first 100 ms), each cut around the measured gaze of that frame, jittered.
fn glasses_crops(
    world: &mut World,
    egocam: &Egocam,
    spec: &SceneSpec,
    layout: &Layout,
    named: &TrialCrops<'_>,
    stats: &mut SceneStats,
) -> Result<Vec<Crop>> {
    let (ds, trial, base) = (&spec.dataset, named.trial, named.base);
    let mut rng = SplitMix64::new(trial.seed ^ 0x9e37_79b9_7f4a_7c15);
    let frames: Vec<i64> = (trial.frame_stamps_ns.iter().copied())
        .filter(|&t| t >= trial.dwell_ns[0] + 100_000_000 && t < trial.dwell_ns[1])
        .collect();
    let options = EgoOptions {
        max_subframes: spec.wearer.max_subframes,
        rgb_noise: spec.wearer.rgb_noise,
        ..EgoOptions::default()
    };
    let mut crops = Vec::new();
    for c in 0..ds.crops_per_trial {
        let Some(&stamp) = frames.get(rng.below(frames.len())) else { break };
        // The measured gaze over the frame's interval (what a real trigger module sees).
        let half_ns = (0.5e9 / spec.wearer.fps) as i64;
        let Some(gaze) = mean_gaze(trial, stamp, half_ns) else {
            stats.gaze_outside += 1;
            continue;
        };
        if !egocam.camera.contains(glam::DVec2::new(f64::from(gaze[0]), f64::from(gaze[1]))) {
            stats.gaze_outside += 1;
            continue;
        }
        let (ju, jv) = (rng.uniform(-ds.jitter_px, ds.jitter_px), rng.uniform(-ds.jitter_px, ds.jitter_px));
        let Some(region) =
            square_region(&egocam.camera, f64::from(gaze[0]) + ju, f64::from(gaze[1]) + jv, ds.glasses_crop_px)
        else {
            stats.gaze_outside += 1;
            continue;
        };
        let shot = Shot { layout, trial, stamp_ns: stamp, region: Some(region), noise_seed: trial.seed ^ stamp as u64 };
        let frame = egocam.render(world, &shot, &options)?;
        let on = frame.ids.iter().filter(|&&i| i == base.instance_id).count();
        let record = CropRecord {
            file: format!("{}_{:02}_glasses_{}_{c}.png", named.stem, base.instance_id, named.index),
            camera: CropCamera::Glasses,
            variant: "plain",
            crop_box_px: region,
            trial_seed: Some(trial.seed),
            stamp_ns: Some(stamp),
            gaze_px: Some(gaze),
            target_fraction: Some(on as f64 / frame.ids.len().max(1) as f64),
            gaze_truth_id: trial.sample_at(stamp).and_then(|i| trial.truth.get(i)).map(|t| t.id),
            subframes: Some(frame.subframes),
            ..base.clone()
        };
        crops.push(Crop { record, width_px: frame.width_px, height_px: frame.height_px, rgb: frame.rgb });
    }
    Ok(crops)
}

/// The mean of the finite measured gaze samples within `half_ns` of `stamp_ns`, pixels (`None`
/// without one).
fn mean_gaze(trial: &Trial, stamp_ns: i64, half_ns: i64) -> Option<[f32; 2]> {
    let near: Vec<[f32; 2]> = (trial.samples.iter())
        .filter(|s| (s.stamp_ns - stamp_ns).abs() <= half_ns && s.x_px.is_finite() && s.y_px.is_finite())
        .map(|s| [s.x_px, s.y_px])
        .collect();
    if near.is_empty() {
        return None;
    }
    let n = near.len() as f32;
    Some([near.iter().map(|p| p[0]).sum::<f32>() / n, near.iter().map(|p| p[1]).sum::<f32>() / n])
}
