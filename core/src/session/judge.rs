//! What a session makes of an answer beyond the ranking: the calibrated probability that it is
//! right and the action (pick or ask, [`crate::matching::confidence`]), and the residual a pick
//! gives the learned gaze offset ([`crate::glasses::calibration`]).

use glam::DVec2;

use super::{Action, Answer, RobotView, Session, TriggerScene};
use crate::glasses::calibration::residual_deg;
use crate::glasses::localize::Located;
use crate::matching::confidence::features;
use crate::matching::identify::{Candidate, Identification};

impl Session<'_> {
    /// The probability that `id` is right and the action: pick when it clears the threshold (or,
    /// without a model, when the answer is sure), else ask with the best two.
    pub(super) fn judge(
        &self,
        id: &Identification,
        view: &RobotView,
        prior: &[f32],
        localized: Option<&Located>,
    ) -> (Option<f64>, Action, Option<[f64; 6]>) {
        let index = |object: usize| view.objects.iter().position(|o| o.id == object);
        let prior_of = |object: usize| index(object).and_then(|k| prior.get(k)).copied().unwrap_or(0.0);
        let ranked: Vec<f32> = id.ranking.iter().map(|c| c.distance).collect();
        let gaze = localized.filter(|l| l.pose.is_some()).map(|l| {
            let gaze_of = |c: Option<&Candidate>| {
                c.and_then(|c| index(c.id)).and_then(|k| l.gaze.get(k).copied().flatten()).map(|g| g.distance_px)
            };
            [gaze_of(id.ranking.first()), gaze_of(id.ranking.get(1))]
        });
        let x = features(&ranked, id.best.distance - prior_of(id.best.id), gaze);
        let model = self.confidence_model();
        let probability = model.map(|m| m.probability(&x));
        let pick = match (probability, model) {
            (Some(p), Some(m)) => p >= self.pick_threshold.unwrap_or(m.threshold),
            _ => id.unsure.is_none(),
        };
        let action = if pick {
            Action::Pick { id: id.best.id }
        } else {
            Action::Ask { candidates: id.ranking.iter().take(2).map(|c| c.id).collect() }
        };
        (probability, action, Some(x))
    }
}

/// The raw gaze residual (`[right, up]` degrees, measured minus true) a pick gives: the trigger
/// frame's gaze (corrected by `applied_deg`, which is added back) against where the picked
/// object is in that frame: the centroid of the blob the glasses' pose matched to it, else of
/// its visible part under that pose. `None` unless the answer is a pick with the glasses
/// localised and the object in view.
pub(super) fn pick_residual_deg(
    answer: &Answer,
    view: Option<&RobotView>,
    scene: &TriggerScene,
    applied_deg: [f64; 2],
) -> Option<[f64; 2]> {
    let Action::Pick { id } = answer.action else { return None };
    let located = answer.localized.as_ref().filter(|l| l.pose.is_some())?;
    let k = view?.objects.iter().position(|o| o.id == id)?;
    let target = located
        .blob_px
        .get(k)
        .copied()
        .flatten()
        .map(DVec2::from)
        .or_else(|| located.gaze.get(k).copied().flatten().map(|g| DVec2::from(g.centre_px)))?;
    let r = residual_deg(&scene.camera, DVec2::from(scene.gaze_px), target)?;
    Some([r[0] + applied_deg[0], r[1] + applied_deg[1]])
}
