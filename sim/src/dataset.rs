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
use crate::scene::{Scene, World};
use crate::spec::SceneSpec;
use crate::wearer::{plan_trial, SceneRays};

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

/// The crops of one generated scene.
#[allow(clippy::too_many_arguments)]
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
    let (w, h) = (scene.frame.width_px, scene.frame.height_px);
    let rays = SceneRays::new(layout, &world.assets)?;
    let mut crops = Vec::new();
    let mut stats = SceneStats::default();
    let stem = format!("crops/{scene_index:06}");
    for (k, obj) in scene.truth.objects.iter().enumerate() {
        let held_out = ds.held_out.contains(&obj.name);
        let record = |file: String, camera, variant, crop_box_px| CropRecord {
            file,
            camera,
            variant,
            object: obj.name.clone(),
            family: obj.family.clone(),
            held_out,
            instance_id: obj.id,
            scene_index,
            scene_seed: seed,
            split,
            visible_fraction: obj.visible_fraction,
            crop_box_px,
            trial_seed: None,
            stamp_ns: None,
            gaze_px: None,
            target_fraction: None,
            gaze_truth_id: None,
            subframes: None,
        };
        // Robot: the object's unoccluded box (what a projected superquadric gives), plus margin.
        if let Some(b) = obj.unoccluded_bbox_px {
            let m = ds.robot_margin_px;
            let b = [b[0].saturating_sub(m), b[1].saturating_sub(m), (b[2] + m).min(w), (b[3] + m).min(h)];
            if b[2] > b[0] && b[3] > b[1] {
                let (cw, ch) = (b[2] - b[0], b[3] - b[1]);
                let plain = cut(&scene.rgb, w, b, |_| true);
                let masked = cut(&scene.rgb, w, b, |i| scene.frame.ids.get(i) == Some(&obj.id));
                for (variant, rgb) in [("plain", plain), ("masked", masked)] {
                    crops.push(Crop {
                        record: record(
                            format!("{stem}_{:02}_robot_{variant}.png", obj.id),
                            CropCamera::Robot,
                            variant,
                            b,
                        ),
                        width_px: cw,
                        height_px: ch,
                        rgb,
                    });
                }
            }
        }
        // Glasses: trials looking at this object.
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
            let mut rng = SplitMix64::new(trial_seed ^ 0x9e37_79b9_7f4a_7c15);
            let frames: Vec<i64> = trial
                .frame_stamps_ns
                .iter()
                .copied()
                .filter(|&t| t >= trial.dwell_ns[0] + 100_000_000 && t < trial.dwell_ns[1])
                .collect();
            for c in 0..ds.crops_per_trial {
                let Some(&stamp) = frames.get(rng.below(frames.len())) else { break };
                // The measured gaze over the frame's interval (what a real trigger module sees).
                let half = (0.5e9 / spec.wearer.fps) as i64;
                let near: Vec<[f32; 2]> = trial
                    .samples
                    .iter()
                    .filter(|s| (s.stamp_ns - stamp).abs() <= half && s.x_px.is_finite() && s.y_px.is_finite())
                    .map(|s| [s.x_px, s.y_px])
                    .collect();
                if near.is_empty() {
                    stats.gaze_outside += 1;
                    continue;
                }
                let n = near.len() as f32;
                let gaze = [near.iter().map(|p| p[0]).sum::<f32>() / n, near.iter().map(|p| p[1]).sum::<f32>() / n];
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
                let options = EgoOptions {
                    max_subframes: spec.wearer.max_subframes,
                    rgb_noise: spec.wearer.rgb_noise,
                    ..EgoOptions::default()
                };
                let frame = egocam.render(
                    world,
                    &Shot {
                        layout,
                        trial: &trial,
                        stamp_ns: stamp,
                        region: Some(region),
                        noise_seed: trial_seed ^ stamp as u64,
                    },
                    &options,
                )?;
                let on = frame.ids.iter().filter(|&&i| i == obj.id).count();
                let truth_id = trial.sample_at(stamp).and_then(|i| trial.truth.get(i)).map(|t| t.id);
                let mut r =
                    record(format!("{stem}_{:02}_glasses_{j}_{c}.png", obj.id), CropCamera::Glasses, "plain", region);
                r.trial_seed = Some(trial_seed);
                r.stamp_ns = Some(stamp);
                r.gaze_px = Some(gaze);
                r.target_fraction = Some(on as f64 / frame.ids.len().max(1) as f64);
                r.gaze_truth_id = truth_id;
                r.subframes = Some(frame.subframes);
                crops.push(Crop { record: r, width_px: frame.width_px, height_px: frame.height_px, rgb: frame.rgb });
            }
        }
    }
    Ok((crops, stats))
}
