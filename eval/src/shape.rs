//! Shape evaluation on generated scenes: the core's estimate from the simulated Xtion depth
//! against the exact ground truth, per object category (the paper's Table 1, §6.1).
//!
//! Shape error = mean symmetric surface distance between the estimated and the ground-truth
//! superquadric, both posed in `base` (so pose errors count too). An object is matched to the
//! estimate whose centre is nearest to its true centre, within [`MATCH_RADIUS_M`]; objects with
//! no estimate that close are counted as missed, not averaged in.

use std::collections::BTreeMap;

use gazepick_core::robot::estimate::{estimate_scene, EstimateOptions};
use gazepick_core::robot::superquadric::{surface_distance, Superquadric};
use serde::{Deserialize, Serialize};

use gazepick_sim::scene::{Scene, World};
use gazepick_sim::spec::SceneSpec;

use crate::segmentation::{self, RoleStats};
use crate::Result;

/// An estimate farther than this from the true centre does not count as found, m (the world's
/// one rule, shared with the page).
pub use gazepick_sim::layout::MATCH_RADIUS_M;
/// Surface samples of the shape error.
const SURFACE_SAMPLES: usize = 1500;

/// Statistics of one category.
#[derive(Debug, Clone, Default, Serialize)]
pub struct CategoryStats {
    /// Objects of this category in the scenes.
    pub objects: usize,
    /// Of those, found (matched to an estimate).
    pub found: usize,
    /// Mean shape error over found objects, m.
    pub shape_error_m: f64,
    /// Standard deviation of the shape error, m.
    pub shape_error_std_m: f64,
    /// Mean estimated `[a1, a2, a3, e1, e2]` (ours: `a3` vertical).
    pub mean_params: [f64; 5],
    /// Their standard deviations.
    pub std_params: [f64; 5],
    /// Ground-truth `[a1, a2, a3, e1, e2]`.
    pub truth_params: [f64; 5],
    /// Mean visible fraction of the objects of this category.
    pub mean_visible_fraction: f64,
    #[serde(skip)]
    errors: Vec<f64>,
    #[serde(skip)]
    params: Vec<[f64; 5]>,
    #[serde(skip)]
    visible: Vec<f64>,
}

impl CategoryStats {
    /// The shape errors of the found objects, m.
    pub fn errors(&self) -> &[f64] {
        &self.errors
    }
}

/// Mean shape error of a category's found objects, m (0 when none was found).
pub fn mean_errors(c: &CategoryStats) -> f64 {
    mean_std(&c.errors).0
}

/// The report of [`shape_eval`].
#[derive(Debug, Clone, Serialize)]
pub struct ShapeReport {
    /// Scenes evaluated.
    pub scenes: usize,
    /// Objects in them.
    pub objects: usize,
    /// Objects without a matching estimate.
    pub missed: usize,
    /// Estimates that matched no object (spurious clusters).
    pub spurious: usize,
    /// Mean shape error over all found objects, m.
    pub mean_shape_error_m: f64,
    /// Mean of the per-category means, m.
    pub mean_category_error_m: f64,
    /// Per category (catalog name), sorted by name.
    pub per_category: BTreeMap<String, CategoryStats>,
    /// Per stack role (`alone`, `carried`, `carrying`): found as one, merged, split, missed,
    /// and the shape error.
    pub by_role: BTreeMap<String, RoleStats>,
    /// The same per visible fraction in the (first) robot view: `visible 0-50 %`,
    /// `visible 50-90 %`, `visible 90-100 %`.
    pub by_visibility: BTreeMap<String, RoleStats>,
    /// With several views (`eval shape --views`): views per scene, the sweep and the time to
    /// fold a view in.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub views: Option<crate::views::ViewsSummary>,
    /// Seconds spent generating scenes and estimating, for information.
    #[serde(skip)]
    pub seconds: [f64; 2],
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (0.0, 0.0);
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (m, (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n).sqrt())
}

fn params(sq: &Superquadric) -> [f64; 5] {
    [sq.size_m[0], sq.size_m[1], sq.size_m[2], sq.shape[0], sq.shape[1]]
}

/// How the objects came out of the segmentation ([`crate::segmentation`]), with their shape
/// errors: per stack role and per visible fraction in the robot's (first) view.
#[derive(Debug, Clone, Default)]
pub struct Tallies {
    /// Per stack role (`alone`, `carried`, `carrying`).
    pub by_role: BTreeMap<String, RoleStats>,
    /// Per visibility band ([`visibility_band`]).
    pub by_visibility: BTreeMap<String, RoleStats>,
}

/// The band of a visible fraction: `visible 0-50 %`, `visible 50-90 %`, `visible 90-100 %`.
pub fn visibility_band(visible_fraction: f64) -> &'static str {
    if visible_fraction < 0.5 {
        "visible 0-50 %"
    } else if visible_fraction < 0.9 {
        "visible 50-90 %"
    } else {
        "visible 90-100 %"
    }
}

/// How one object of a scene came out: what the report's figures are made of.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ObjectScore {
    /// Catalog name.
    pub name: String,
    /// Ground-truth `[a1, a2, a3, e1, e2]`.
    pub truth_params: [f64; 5],
    /// Visible fraction in the robot's (first) view.
    pub visible_fraction: f64,
    /// Stack role ([`segmentation::role`]).
    pub role: String,
    /// How the segmentation of the (first) view held it.
    pub segment: segmentation::Segment,
    /// Shape error and estimated parameters when an estimate matched it (`None`: missed).
    pub shape_error_m: Option<f64>,
    /// The matched estimate's `[a1, a2, a3, e1, e2]`.
    pub params: Option<[f64; 5]>,
}

/// One scene's scores.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneScore {
    /// Scene index in the run.
    pub index: usize,
    /// Its objects, in the truth's order.
    pub objects: Vec<ObjectScore>,
    /// Estimates that matched no object.
    pub spurious: usize,
}

/// Match estimates to ground truth: each object's score (scene `index` of the run).
pub fn scene_score(index: usize, scene: &Scene, est: &gazepick_core::robot::estimate::SceneEstimate) -> SceneScore {
    let mut used = vec![false; est.objects.len()];
    let segments = segmentation::segments(scene, est);
    let mut objects = Vec::with_capacity(scene.truth.objects.len());
    for o in &scene.truth.objects {
        let gt = o.superquadric;
        let best = est
            .objects
            .iter()
            .enumerate()
            .map(|(i, e)| (i, e.superquadric.center_m.distance(gt.center_m)))
            .filter(|(_, d)| *d <= MATCH_RADIUS_M)
            .min_by(|a, b| a.1.total_cmp(&b.1));
        let matched = best.and_then(|(i, _)| Some((used.get_mut(i)?, est.objects.get(i)?)));
        let (shape_error_m, params_m) = match matched {
            Some((u, e)) => {
                *u = true;
                (Some(surface_distance(&e.superquadric, &gt, SURFACE_SAMPLES)), Some(params(&e.superquadric)))
            }
            None => (None, None),
        };
        objects.push(ObjectScore {
            name: o.name.clone(),
            truth_params: params(&gt),
            visible_fraction: o.visible_fraction,
            role: segmentation::role(scene, o.id).to_string(),
            segment: segments.get(&o.id).copied().unwrap_or(segmentation::Segment::Missed),
            shape_error_m,
            params: params_m,
        });
    }
    SceneScore { index, objects, spurious: used.iter().filter(|u| !**u).count() }
}

/// Add a scene's scores to `per_category` (by catalog name) and to `tallies` (by stack role and
/// visibility); returns (missed, spurious).
fn apply(
    score: &SceneScore,
    per_category: &mut BTreeMap<String, CategoryStats>,
    tallies: &mut Tallies,
) -> (usize, usize) {
    let mut missed = 0;
    for o in &score.objects {
        let stats = per_category.entry(o.name.clone()).or_default();
        stats.objects += 1;
        stats.truth_params = o.truth_params;
        stats.visible.push(o.visible_fraction);
        match (o.shape_error_m, o.params) {
            (Some(err), Some(p)) => {
                stats.found += 1;
                stats.errors.push(err);
                stats.params.push(p);
            }
            _ => missed += 1,
        }
        tallies.by_role.entry(o.role.clone()).or_default().add(o.segment, o.shape_error_m);
        tallies
            .by_visibility
            .entry(visibility_band(o.visible_fraction).to_string())
            .or_default()
            .add(o.segment, o.shape_error_m);
    }
    (missed, score.spurious)
}

/// Match estimates to ground truth and add the errors to `per_category` (by catalog name) and
/// to `tallies` (by stack role and visibility, with how each object was segmented);
/// returns (missed, spurious).
pub fn score_scene(
    scene: &Scene,
    est: &gazepick_core::robot::estimate::SceneEstimate,
    per_category: &mut BTreeMap<String, CategoryStats>,
    tallies: &mut Tallies,
) -> (usize, usize) {
    apply(&scene_score(0, scene, est), per_category, tallies)
}

/// Generate `count` scenes of `spec` from `seed` (scene `i` has seed `scene_seed(seed, i)`),
/// estimate each and compare with the ground truth. `progress` is called after each scene.
pub fn shape_eval(
    world: &mut World,
    spec: &SceneSpec,
    pool: &[usize],
    seed: u64,
    count: usize,
    opts: &EstimateOptions,
    progress: impl FnMut(usize),
) -> Result<ShapeReport> {
    Ok(shape_tally(world, spec, pool, &crate::identify::run_scenes(seed, count, (0, 1)), opts, progress)?.report())
}

/// [`shape_eval`] on these scenes of a run, (index, seed) ([`crate::identify::run_scenes`]): the
/// scores, which pool with other shards' ([`Tally::pool`]).
pub fn shape_tally(
    world: &mut World,
    spec: &SceneSpec,
    pool: &[usize],
    scenes: &[(usize, u64)],
    opts: &EstimateOptions,
    mut progress: impl FnMut(usize),
) -> Result<Tally> {
    let mut tally = Tally::default();
    for (done, &(i, seed)) in scenes.iter().enumerate() {
        let t0 = std::time::Instant::now();
        let scene = world.generate(spec, pool, seed)?;
        let t1 = std::time::Instant::now();
        let cloud = scene.cloud()?;
        let est = estimate_scene(&cloud, opts)?;
        tally.seconds[0] += (t1 - t0).as_secs_f64();
        tally.seconds[1] += t1.elapsed().as_secs_f64();
        tally.add(i, &scene, &est);
        progress(done + 1);
    }
    Ok(tally)
}

/// The multi-view runs' timings, kept whole so that shards pool them.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct ViewTimings {
    /// Views per scene.
    pub views: usize,
    /// The sweep either side, degrees.
    pub sweep_deg: f64,
    /// Time to segment each folded view, ms.
    pub segment_ms: Vec<f64>,
    /// Time to fold each in, ms.
    pub fold_ms: Vec<f64>,
}

/// Everything [`ShapeReport`] is made of, scene by scene: what an `eval shape` shard holds.
#[derive(Debug, Default, Clone, Serialize, Deserialize)]
pub struct Tally {
    /// Each scene's scores.
    pub scores: Vec<SceneScore>,
    /// Seconds generating (rendering) and estimating.
    pub seconds: [f64; 2],
    /// With several views: their timings.
    pub views: Option<ViewTimings>,
}

impl Tally {
    /// Score one scene's estimate (scene `index` of the run).
    pub(crate) fn add(&mut self, index: usize, scene: &Scene, est: &gazepick_core::robot::estimate::SceneEstimate) {
        self.scores.push(scene_score(index, scene, est));
    }

    /// Shards' tallies as one run's: scenes in the run's order, seconds summed, timings joined.
    pub fn pool(parts: impl IntoIterator<Item = Tally>) -> Tally {
        let mut t = Tally::default();
        for p in parts {
            t.scores.extend(p.scores);
            t.seconds[0] += p.seconds[0];
            t.seconds[1] += p.seconds[1];
            if let Some(v) = p.views {
                let into = t.views.get_or_insert_with(|| ViewTimings {
                    segment_ms: Vec::new(),
                    fold_ms: Vec::new(),
                    ..v.clone()
                });
                into.segment_ms.extend(v.segment_ms);
                into.fold_ms.extend(v.fold_ms);
            }
        }
        t.scores.sort_by_key(|s| s.index);
        t
    }

    /// The report over its scenes (in their order).
    pub fn report(&self) -> ShapeReport {
        let (mut per_category, mut tallies) = (BTreeMap::<String, CategoryStats>::new(), Tallies::default());
        let (mut objects, mut missed, mut spurious) = (0, 0, 0);
        for score in &self.scores {
            objects += score.objects.len();
            let (m, s) = apply(score, &mut per_category, &mut tallies);
            missed += m;
            spurious += s;
        }
        let mut all = Vec::new();
        for s in per_category.values_mut() {
            let (m, sd) = mean_std(&s.errors);
            s.shape_error_m = m;
            s.shape_error_std_m = sd;
            for k in 0..5 {
                let col: Vec<f64> = s.params.iter().map(|p| p[k]).collect();
                let (m, sd) = mean_std(&col);
                s.mean_params[k] = m;
                s.std_params[k] = sd;
            }
            s.mean_visible_fraction = mean_std(&s.visible).0;
            all.extend_from_slice(&s.errors);
        }
        let cats: Vec<f64> = per_category.values().filter(|s| s.found > 0).map(|s| s.shape_error_m).collect();
        ShapeReport {
            scenes: self.scores.len(),
            objects,
            missed,
            spurious,
            mean_shape_error_m: mean_std(&all).0,
            mean_category_error_m: mean_std(&cats).0,
            per_category,
            by_role: tallies.by_role,
            by_visibility: tallies.by_visibility,
            views: self.views.as_ref().map(crate::views::ViewsSummary::of),
            seconds: self.seconds,
        }
    }
}

impl ShapeReport {
    /// The paper's Table 1 layout, both parameter conventions side by side: ours
    /// `[a1, a2, a3 (vertical), e1, e2]` and the paper's (vertical semi-axis first).
    pub fn table(&self) -> String {
        let mut s = String::new();
        s.push_str(&format!(
            "{} scenes, {} objects, {} missed, {} spurious estimates; shape error = mean symmetric surface distance\n\n",
            self.scenes, self.objects, self.missed, self.spurious
        ));
        s.push_str(&format!(
            "{:<13} {:>4} {:>5} | {:^35} | {:^23} | {:^11} | {:>12}\n",
            "category",
            "n",
            "vis",
            "ours: a1, a2, a3 (vert) mm  mean±sd",
            "paper order: a_vert, a, a",
            "e1, e2",
            "shape err mm"
        ));
        s.push_str(&format!("{}\n", "-".repeat(124)));
        for (name, c) in &self.per_category {
            let (m, d) = (c.mean_params, c.std_params);
            s.push_str(&format!(
                "{:<13} {:>4} {:>5.2} | {:>5.1}±{:<4.1} {:>5.1}±{:<4.1} {:>5.1}±{:<4.1} | {:>6.1} {:>6.1} {:>6.1}   | {:>4.2} {:>4.2}  | {:>5.2}±{:<5.2}\n",
                name,
                c.found,
                c.mean_visible_fraction,
                m[0] * 1e3,
                d[0] * 1e3,
                m[1] * 1e3,
                d[1] * 1e3,
                m[2] * 1e3,
                d[2] * 1e3,
                m[2] * 1e3,
                m[0] * 1e3,
                m[1] * 1e3,
                m[3],
                m[4],
                c.shape_error_m * 1e3,
                c.shape_error_std_m * 1e3
            ));
            let t = c.truth_params;
            s.push_str(&format!(
                "{:<13} {:>4} {:>5} | {:>5.1}       {:>5.1}       {:>5.1}       | {:>6.1} {:>6.1} {:>6.1}   | {:>4.2} {:>4.2}  |\n",
                "  truth",
                "",
                "",
                t[0] * 1e3,
                t[1] * 1e3,
                t[2] * 1e3,
                t[2] * 1e3,
                t[0] * 1e3,
                t[1] * 1e3,
                t[3],
                t[4]
            ));
        }
        s.push_str(&format!(
            "\nmean shape error {:.2} mm over all objects, {:.2} mm over categories (paper: 5-15 mm, about 8 mm)\n",
            self.mean_shape_error_m * 1e3,
            self.mean_category_error_m * 1e3
        ));
        s.push_str("\nsegmentation by stack role (one estimate each / merged / split / missed; shape error of the centre-matched)\n");
        role_rows(&mut s, &self.by_role);
        s.push_str("\nthe same by visible fraction in the (first) robot view\n");
        role_rows(&mut s, &self.by_visibility);
        if let Some(v) = &self.views {
            s.push_str(&format!(
                "\n{} views over +-{} degrees ({} folded in): segment {:.1} ms, fold {:.1} ms mean (p90 {:.1} ms) per view\n",
                v.views, v.sweep_deg, v.folded, v.segment_ms_mean, v.fold_ms_mean, v.fold_ms_p90
            ));
        }
        s
    }
}

/// One row per key of `rows`: objects, one / merged / split / missed, shape error.
fn role_rows(s: &mut String, rows: &BTreeMap<String, RoleStats>) {
    for (role, r) in rows {
        s.push_str(&format!(
            "{:<16} {:>4} objects: one {:>4} ({:>5.1} %)  merged {:>3}  split {:>3}  missed {:>3}  | shape error {:.2} mm over {}\n",
            role,
            r.objects,
            r.one,
            100.0 * r.one_share(),
            r.merged,
            r.split,
            r.missed,
            r.shape_error_m * 1e3,
            r.found
        ));
    }
}

/// How well the estimated masks of one scene match the rendered ground truth.
#[derive(Debug, Clone, Default, Serialize)]
pub struct MaskScore {
    /// Ground-truth objects with at least one visible pixel.
    pub objects: usize,
    /// Of those, matched to an estimate (centre within [`MATCH_RADIUS_M`]).
    pub matched: usize,
    /// IoU of each matched object's estimated visible mask with its true visible mask (full
    /// image).
    pub iou: Vec<f64>,
    /// Pixels of *other* objects inside the crop boxes of the matched objects.
    pub occluder_px: u64,
    /// Of those, kept (not black) by the estimated masks.
    pub occluder_kept_px: u64,
}

/// The estimated object nearest to a true centre (`base`), if within [`MATCH_RADIUS_M`].
pub fn matched_estimate(
    est: &gazepick_core::robot::estimate::SceneEstimate,
    centre_m: glam::DVec3,
) -> Option<&gazepick_core::robot::estimate::ObjectEstimate> {
    est.nearest(centre_m).filter(|e| e.superquadric.center_m.distance(centre_m) <= MATCH_RADIUS_M)
}

/// IoU of an estimated visible mask with the pixels of `id` in an id image `width` wide (0 when
/// both are empty).
pub fn mask_iou(ids: &[u32], width: u32, id: u32, mask: &gazepick_core::robot::project::ObjectMask) -> f64 {
    let (mut inter, mut union) = (0u64, 0u64);
    for (i, &x) in ids.iter().enumerate() {
        let (t, p) = (x == id, mask.at(i as u32 % width.max(1), i as u32 / width.max(1)));
        inter += u64::from(t && p);
        union += u64::from(t || p);
    }
    if union == 0 {
        0.0
    } else {
        inter as f64 / union as f64
    }
}

/// Score estimated masks against the scene's id image: each visible ground-truth object is matched
/// to the nearest estimated object (centre within [`MATCH_RADIUS_M`]).
pub fn score_masks(
    scene: &Scene,
    est: &gazepick_core::robot::estimate::SceneEstimate,
    masks: &[gazepick_core::robot::project::ObjectMask],
) -> MaskScore {
    let w = scene.frame.width_px;
    let ids = &scene.frame.ids;
    let mut s = MaskScore::default();
    for o in scene.truth.objects.iter().filter(|o| o.visible_px > 0) {
        s.objects += 1;
        let Some(e) = matched_estimate(est, o.superquadric.center_m) else { continue };
        let Some(m) = masks.iter().find(|m| m.id == e.id) else { continue };
        s.matched += 1;
        let b = m.crop_box_px;
        for v in b.v0..b.v1 {
            for u in b.u0..b.u1 {
                let id = ids.get((v * w + u) as usize).copied().unwrap_or(0);
                if id != o.id && id >= 1 && (id as usize) <= scene.truth.objects.len() {
                    s.occluder_px += 1;
                    s.occluder_kept_px += u64::from(m.at(u, v));
                }
            }
        }
        s.iou.push(mask_iou(ids, w, o.id, m));
    }
    s
}

/// [`score_masks`] summed over scenes, for one mask rule.
#[derive(Debug, Clone, Default, Serialize)]
pub struct MaskSummary {
    /// Visible ground-truth objects.
    pub objects: usize,
    /// Of those, matched to an estimate.
    pub matched: usize,
    /// IoU of each matched object.
    pub iou: Vec<f64>,
    /// Other objects' pixels inside the crop boxes.
    pub occluder_px: u64,
    /// Of those, kept by the masks.
    pub occluder_kept_px: u64,
}

impl MaskSummary {
    /// Mean IoU over matched objects (0 without any).
    pub fn mean_iou(&self) -> f64 {
        self.iou.iter().sum::<f64>() / self.iou.len().max(1) as f64
    }
    /// Share of occluder pixels kept.
    pub fn occluder_kept(&self) -> f64 {
        self.occluder_kept_px as f64 / self.occluder_px.max(1) as f64
    }
}

/// Estimate each scene of `seeds` and score the masks of every rule in `rules` against its id
/// image (one summary per rule, in order).
pub fn mask_eval(
    world: &mut World,
    spec: &SceneSpec,
    pool: &[usize],
    seeds: &[u64],
    rules: &[gazepick_core::robot::project::MaskOptions],
) -> Result<Vec<MaskSummary>> {
    let mut out = vec![MaskSummary::default(); rules.len()];
    for &seed in seeds {
        let scene = world.generate(spec, pool, seed)?;
        let cloud = scene.cloud()?;
        let est = estimate_scene(&cloud, &EstimateOptions::default())?;
        let camera_from_base = scene.layout.base_from_camera.inverse();
        let depth = gazepick_core::robot::project::depth_in_same_camera(&est, &cloud, &scene.layout.camera)?;
        for (rule, sum) in rules.iter().zip(out.iter_mut()) {
            let masks = gazepick_core::robot::project::estimate_masks(
                &est,
                &scene.layout.camera,
                &camera_from_base,
                Some(&depth),
                rule,
            )?;
            let s = score_masks(&scene, &est, &masks);
            sum.objects += s.objects;
            sum.matched += s.matched;
            sum.iou.extend(s.iou);
            sum.occluder_px += s.occluder_px;
            sum.occluder_kept_px += s.occluder_kept_px;
        }
    }
    Ok(out)
}
