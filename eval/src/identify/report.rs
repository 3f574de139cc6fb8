//! What the identification protocol reports: per trial, what the shipped pipeline answered and
//! why, against the truth; pooled, the paper's Table 4 pair metrics and the top-1 figures.

use gazepick_core::base::image::RgbImage;
use gazepick_core::glasses::localize::GlassesPose;
use serde::{Deserialize, Serialize};

/// One robot object as the localisation step saw it.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct Candidate {
    /// Estimate id.
    pub id: usize,
    /// Fused distance with the masked robot crop.
    pub masked: f32,
    /// With the plain robot crop.
    pub plain: f32,
    /// Distance from the gaze to its projected outline, px (`None`: not localised or not in view).
    pub gaze_px: Option<f64>,
    /// Distance from the gaze to the centroid of its projected visible part, px.
    pub centre_px: Option<f64>,
    /// Size of that visible part (RMS radius), px.
    pub spread_px: Option<f64>,
}

/// One of the pose search's hypotheses in one trial, against the truth.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct AlternativeOutcome {
    /// Its appearance agreement score.
    pub score: f64,
    /// Blobs it explains.
    pub matches: usize,
    /// RMS reprojection error of those, px.
    pub rms_px: f64,
    /// How its objects' outlines cover the frame's objects.
    pub fit: gazepick_core::glasses::localize::SilhouetteFit,
    /// Its position error against the true eye position, m.
    pub position_error_m: f64,
    /// Its image-space error ([`super::world::reprojection_px`]), px.
    pub reprojection_px: Option<f64>,
    /// Per robot object (as `candidates`), the gaze's distance to its visible part, px.
    pub gaze_px: Vec<Option<f64>>,
}

/// What the localisation step did in one trial.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LocalizeOutcome {
    /// Object blobs found in the trigger frame.
    pub blobs: usize,
    /// The pose, when one was found.
    pub pose: Option<GlassesPose>,
    /// Its position error against the true eye position, m.
    pub position_error_m: Option<f64>,
    /// Its viewing-direction error, degrees.
    pub direction_error_deg: Option<f64>,
    /// Its image-space error ([`super::world::reprojection_px`]): how far the objects' centres land from where
    /// the true pose puts them, median over the objects in view, px.
    pub reprojection_px: Option<f64>,
    /// Each robot object's distances.
    pub candidates: Vec<Candidate>,
    /// The answer with the geometric term.
    pub best: Option<usize>,
    /// The pose search's best hypotheses ([`gazepick_core::glasses::localize::LocateOptions::alternatives`]), best first.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub alternatives: Vec<AlternativeOutcome>,
    /// Wall time of the step (blobs, their embeddings, the pose, the gaze geometry), ms.
    pub compute_ms: f64,
}

/// One scored trial.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TrialOutcome {
    /// Scene index in the run.
    pub scene_index: usize,
    /// Scene seed.
    pub scene_seed: u64,
    /// Trial seed.
    pub trial_seed: u64,
    /// The gazed object's catalog name.
    pub target: String,
    /// Its ground-truth visible fraction in the robot view.
    pub visible_fraction: f64,
    /// Other objects of its look-alike family on the table.
    pub lookalikes: usize,
    /// The estimate's object matched to the target (`None`: the robot missed it).
    pub target_estimate: Option<usize>,
    /// Glasses crops used.
    pub glasses_crops: usize,
    /// Chosen with masks (best candidate, even if unsure).
    pub best_masked: Option<usize>,
    /// Chosen with plain crops.
    pub best_plain: Option<usize>,
    /// Chosen by the mean of the masked and the plain crop's distances.
    pub best_both: Option<usize>,
    /// The catalog name of the object the masked answer is (the ground-truth object whose
    /// estimate it picked; `None` when the pick matches no object), for confusion tables.
    pub picked_masked: Option<String>,
    /// Whether the masked answer was "unsure".
    pub unsure_masked: bool,
    /// Confidence of the masked answer.
    pub confidence_masked: f32,
    /// Trigger delay after the dwell began, ms.
    pub trigger_delay_ms: f64,
    /// What the measured gaze hits in the trigger frame's render: the catalog name of the object
    /// under it (`None`: table or room). A diagnostic of the gaze error, not used to identify.
    pub gaze_hit: Option<String>,
    /// Distance from the measured gaze to the nearest pixel of the target in the trigger frame's
    /// crop, px (0 when on it; `None` when the target is not in the crop).
    pub gaze_to_target_px: Option<f32>,
    /// The object whose pixels in the trigger frame's render are nearest to the measured gaze (the
    /// catalog name; `None`: no object in the rendered region). How often this is the target is
    /// the ceiling of any pick by where the gaze lands alone; a diagnostic, not used to identify.
    pub gaze_nearest: Option<String>,
    /// Whether gaze snapping moved the trigger frame's crop centre.
    pub snapped: bool,
    /// With snapping on, what the trigger frame's crop centre hits (the catalog name; `None`:
    /// table or room).
    pub snap_hit: Option<String>,
    /// The localisation step ([`super::IdentifyEvalOptions`]).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub localized: Option<LocalizeOutcome>,
    /// The shipped answer's best candidate (with the gaze geometry when localising).
    pub best: Option<usize>,
    /// Its calibrated probability of being right (`None` without a confidence model).
    pub probability: Option<f64>,
    /// The features that probability came from ([`gazepick_core::matching::confidence::FEATURES`]).
    pub features: Option<[f64; 6]>,
    /// Whether the shipped answer's action is `pick` (else `ask`).
    pub picked: bool,
    /// Its place among the scene's scored trials (in a session: the wearer's pick number).
    pub pick: usize,
    /// The wearer's simulated calibration offset, `[right, up]` degrees.
    pub true_offset_deg: [f64; 2],
    /// The learned offset taken out of this trial's gaze (`None`: not learning).
    pub gaze_offset: Option<gazepick_core::glasses::calibration::OffsetState>,
    /// Whether this trial's answer updated the learned offset.
    pub offset_learned: bool,
}

impl TrialOutcome {
    /// Whether the shipped answer's best candidate is the target.
    pub fn right(&self) -> bool {
        self.target_estimate.is_some() && self.best == self.target_estimate
    }
}

/// The median of `v` (the upper one of an even count), `None` when empty. NaNs sort last.
pub fn median(mut v: Vec<f64>) -> Option<f64> {
    v.sort_by(f64::total_cmp);
    v.get(v.len() / 2).copied()
}

/// The crops of one scored trial, for inspection.
#[derive(Debug, Clone)]
pub struct TrialCrops {
    /// Index into [`IdentifyReport::outcomes`].
    pub outcome: usize,
    /// The glasses crops.
    pub glasses: Vec<RgbImage>,
    /// Robot crops: (object id, masked, plain).
    pub robot: Vec<(usize, RgbImage, RgbImage)>,
}

/// A same/different pair (glasses trial vs one robot crop) for the Table 4 metrics.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct Pair {
    /// Fused squared distance with masked robot crops.
    pub masked: f32,
    /// With plain robot crops.
    pub plain: f32,
    /// Whether the robot crop shows the gazed object.
    pub same: bool,
    /// Scene index in the run (so that shards' pairs pool in the run's order).
    pub scene_index: usize,
}

/// Pair-classification metrics at one threshold (distance `<` threshold means "same").
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct PairMetrics {
    /// The threshold.
    pub threshold: f32,
    /// Accuracy.
    pub accuracy: f64,
    /// Precision.
    pub precision: f64,
    /// Recall.
    pub recall: f64,
    /// F1.
    pub f1: f64,
}

/// Metrics at threshold `t`.
pub fn pair_metrics(pairs: &[(f32, bool)], t: f32) -> PairMetrics {
    let (mut tp, mut fp, mut tn, mut fn_) = (0u64, 0u64, 0u64, 0u64);
    for &(d, same) in pairs {
        match (d < t, same) {
            (true, true) => tp += 1,
            (true, false) => fp += 1,
            (false, false) => tn += 1,
            (false, true) => fn_ += 1,
        }
    }
    let ratio = |a: u64, b: u64| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    let precision = ratio(tp, tp + fp);
    let recall = ratio(tp, tp + fn_);
    let f1 = if precision + recall > 0.0 { 2.0 * precision * recall / (precision + recall) } else { 0.0 };
    PairMetrics { threshold: t, accuracy: ratio(tp + tn, tp + tn + fp + fn_), precision, recall, f1 }
}

/// The threshold in `[0.1, 2]` (steps of 0.005) with the best F1 (ties: the lower threshold).
pub fn best_threshold(pairs: &[(f32, bool)]) -> PairMetrics {
    (0..=380).map(|k| pair_metrics(pairs, 0.1 + 0.005 * k as f32)).fold(PairMetrics::default(), |best, m| {
        if m.f1 > best.f1 {
            m
        } else {
            best
        }
    })
}

/// The learned gaze offset against the simulated one ([`IdentifyReport::offset_error`]).
#[derive(Debug, Clone, Copy, Serialize)]
pub struct OffsetError {
    /// Over the trials whose applied offset rests on at least this many picks.
    pub after_picks: usize,
    /// Those trials.
    pub trials: usize,
    /// Median distance between the learned and the simulated offset, degrees.
    pub median_error_deg: Option<f64>,
    /// Median simulated offset, degrees.
    pub median_offset_deg: Option<f64>,
    /// Median of error / offset.
    pub median_ratio: Option<f64>,
}

/// What the protocol found.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct IdentifyReport {
    /// Scenes.
    pub scenes: usize,
    /// Trials planned (objects x trials per object).
    pub planned: usize,
    /// Trials whose target no standing point showed to the wearer.
    pub not_visible: usize,
    /// Trials where no trigger fired during the dwell.
    pub no_trigger: usize,
    /// Trials where the trigger's frames gave no glasses crop (gaze outside the image).
    pub no_crop: usize,
    /// Triggers that fired outside the dwell (room points while walking or after).
    pub off_target_triggers: usize,
    /// Scored trials.
    pub outcomes: Vec<TrialOutcome>,
    /// Pairs for the Table 4 metrics.
    #[serde(skip)]
    pub pairs: Vec<Pair>,
    /// Crops of the first scored trials ([`super::IdentifyEvalOptions::keep_crops`]).
    #[serde(skip)]
    pub crops: Vec<TrialCrops>,
    /// Seconds in: scene generation, robot side (estimate, masks, robot embeddings), glasses side
    /// (trials, trigger, egocentric renders, glasses embeddings, identification).
    pub seconds: [f64; 3],
}

impl IdentifyReport {
    /// Scored trials.
    pub fn trials(&self) -> usize {
        self.outcomes.len()
    }
    /// Top-1 accuracy with masks over the scored trials.
    pub fn top1(&self) -> f64 {
        self.rate(|o| o.target_estimate.is_some() && o.best_masked == o.target_estimate)
    }
    /// Top-1 accuracy with plain crops.
    pub fn top1_no_mask(&self) -> f64 {
        self.rate(|o| o.target_estimate.is_some() && o.best_plain == o.target_estimate)
    }
    /// Top-1 with the masked and plain crops' distances averaged.
    pub fn top1_both(&self) -> f64 {
        self.rate(|o| o.target_estimate.is_some() && o.best_both == o.target_estimate)
    }
    /// Top-1 with the localisation step's geometric term (`None` when it was off).
    pub fn top1_localized(&self) -> Option<f64> {
        self.outcomes.iter().any(|o| o.localized.is_some()).then(|| {
            self.rate(|o| o.target_estimate.is_some() && o.localized.as_ref().and_then(|l| l.best) == o.target_estimate)
        })
    }
    /// Median wall time of the localisation step per trial, ms (`None` when it was off).
    pub fn localize_ms_median(&self) -> Option<f64> {
        median(self.outcomes.iter().filter_map(|o| o.localized.as_ref().map(|l| l.compute_ms)).collect())
    }
    /// Median image-space error of the chosen glasses poses ([`LocalizeOutcome::reprojection_px`]),
    /// px (`None` when no pose was found or the step was off).
    pub fn reprojection_px_median(&self) -> Option<f64> {
        median(self.outcomes.iter().filter_map(|o| o.localized.as_ref().and_then(|l| l.reprojection_px)).collect())
    }
    /// [`IdentifyReport::top1_localized`] over the trials whose target is one of `names`.
    pub fn top1_localized_of(&self, names: &[String]) -> Option<f64> {
        let of: Vec<&TrialOutcome> = self.outcomes.iter().filter(|o| names.contains(&o.target)).collect();
        let localized: Vec<&LocalizeOutcome> = of.iter().filter_map(|o| o.localized.as_ref()).collect();
        (!localized.is_empty()).then(|| {
            let right = of
                .iter()
                .filter(|o| {
                    o.target_estimate.is_some() && o.localized.as_ref().and_then(|l| l.best) == o.target_estimate
                })
                .count();
            right as f64 / of.len().max(1) as f64
        })
    }
    /// Share of scored trials whose glasses were localised.
    pub fn localized_share(&self) -> f64 {
        self.rate(|o| o.localized.as_ref().is_some_and(|l| l.pose.is_some()))
    }
    /// Share of scored trials whose measured gaze is nearest to the target in the trigger frame's
    /// render ([`TrialOutcome::gaze_nearest`]): what a pick by the gaze's position alone, with a
    /// perfect view of the scene, would score. Over the rendered region: the whole frame with
    /// localisation on, the crop's surroundings otherwise (then only the objects there compete).
    pub fn gaze_nearest_target(&self) -> f64 {
        self.rate(|o| o.gaze_nearest.as_deref() == Some(o.target.as_str()))
    }
    /// Share of scored trials answered "unsure" (masked).
    pub fn unsure(&self) -> f64 {
        self.rate(|o| o.unsure_masked)
    }
    /// Among the sure answers, the share that is right.
    pub fn sure_precision(&self) -> f64 {
        let sure: Vec<&TrialOutcome> = self.outcomes.iter().filter(|o| !o.unsure_masked).collect();
        let right = sure.iter().filter(|o| o.target_estimate.is_some() && o.best_masked == o.target_estimate).count();
        right as f64 / sure.len().max(1) as f64
    }
    /// Top-1 with masks over the scored trials whose target is one of `names`, and how many.
    pub fn top1_of(&self, names: &[String]) -> (f64, usize) {
        self.top1_where(|o| names.contains(&o.target))
    }
    /// Top-1 (masked) over the trials that `keep`, and how many those are.
    pub fn top1_where(&self, keep: impl Fn(&TrialOutcome) -> bool) -> (f64, usize) {
        let of: Vec<&TrialOutcome> = self.outcomes.iter().filter(|o| keep(o)).collect();
        let right = of.iter().filter(|o| o.target_estimate.is_some() && o.best_masked == o.target_estimate).count();
        (right as f64 / of.len().max(1) as f64, of.len())
    }
    fn rate(&self, f: impl Fn(&TrialOutcome) -> bool) -> f64 {
        self.outcomes.iter().filter(|o| f(o)).count() as f64 / self.outcomes.len().max(1) as f64
    }
    /// How far the learned gaze offset applied to a trial is from the wearer's simulated one,
    /// over the trials where it rests on at least `picks` sure picks.
    pub fn offset_error(&self, picks: usize) -> OffsetError {
        let rows: Vec<(f64, f64)> = self
            .outcomes
            .iter()
            .filter_map(|o| {
                let g = o.gaze_offset.filter(|g| g.picks >= picks)?;
                let (e, t) = (g.offset_deg, o.true_offset_deg);
                Some((((e[0] - t[0]).powi(2) + (e[1] - t[1]).powi(2)).sqrt(), t[0].hypot(t[1])))
            })
            .collect();
        OffsetError {
            after_picks: picks,
            trials: rows.len(),
            median_error_deg: median(rows.iter().map(|r| r.0).collect()),
            median_offset_deg: median(rows.iter().map(|r| r.1).collect()),
            median_ratio: median(rows.iter().filter(|r| r.1 > 0.0).map(|r| r.0 / r.1).collect()),
        }
    }
    /// Share of the trials whose shipped answer ([`TrialOutcome::best`]) is right.
    pub fn rate_right(&self) -> f64 {
        self.rate(TrialOutcome::right)
    }
    /// The shipped answers' probabilities and whether each was right (the trials with a
    /// probability).
    pub fn calibration_data(&self) -> (Vec<f64>, Vec<bool>) {
        self.outcomes.iter().filter_map(|o| o.probability.map(|p| (p, o.right()))).unzip()
    }
    /// Share of the shipped answers that are `pick`, and the share of those that are right.
    pub fn coverage_precision(&self) -> (f64, f64) {
        let picked: Vec<&TrialOutcome> = self.outcomes.iter().filter(|o| o.picked).collect();
        let right = picked.iter().filter(|o| o.right()).count();
        (self.rate(|o| o.picked), if picked.is_empty() { 1.0 } else { right as f64 / picked.len() as f64 })
    }
    /// Table 4 pair metrics at the best-F1 threshold: (masked, plain).
    pub fn pair_metrics(&self) -> (PairMetrics, PairMetrics) {
        let m: Vec<(f32, bool)> = self.pairs.iter().map(|p| (p.masked, p.same)).collect();
        let p: Vec<(f32, bool)> = self.pairs.iter().map(|p| (p.plain, p.same)).collect();
        (best_threshold(&m), best_threshold(&p))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pair_metrics_count_what_they_should() {
        let pairs = [(0.1, true), (0.3, true), (0.2, false), (0.9, false), (1.5, false), (0.8, true)];
        let m = pair_metrics(&pairs, 0.5);
        // tp 2 (0.1, 0.3), fp 1 (0.2), fn 1 (0.8), tn 2.
        assert!((m.precision - 2.0 / 3.0).abs() < 1e-12 && (m.recall - 2.0 / 3.0).abs() < 1e-12);
        assert!((m.accuracy - 4.0 / 6.0).abs() < 1e-12);
        let best = best_threshold(&pairs);
        assert!(best.f1 >= m.f1 && (0.1..=2.0).contains(&best.threshold));
    }
}
