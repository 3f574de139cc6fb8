//! Identification (paper §5, last step): the robot crop nearest to the glasses crop(s) is the
//! gazed object, with a confidence from the margin to the runner-up and an "unsure" answer when
//! the two best are too close or the best is too far.
//!
//! Several glasses crops (frames before and after the trigger) are fused by averaging each robot
//! object's squared distances over them, which damps a blurred or badly centred frame.

use serde::Serialize;

use crate::matching::embed::{squared_distance, Embedding};
use crate::{Error, Result};

/// How distances over several glasses crops are combined per robot object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Fusion {
    /// The mean of the squared distances.
    Mean,
    /// The smallest squared distance (the best-matching frame decides).
    Min,
}

/// Options of [`identify`].
#[derive(Debug, Clone, Copy)]
pub struct IdentifyOptions {
    /// Unsure when the best squared distance exceeds this (embedder-specific scale).
    pub max_distance: f32,
    /// Unsure when `(d2 - d1) / d2` (relative margin to the runner-up) is below this.
    pub min_margin: f32,
    /// Multi-crop fusion.
    pub fusion: Fusion,
}

impl Default for IdentifyOptions {
    fn default() -> Self {
        // Both scales suit the unit-length baseline descriptor (squared distances in [0, 2]);
        // a network's embedder brings its own threshold (the paper's 1.597 for its ResNet-50).
        Self { max_distance: 1.0, min_margin: 0.05, fusion: Fusion::Mean }
    }
}

/// One robot object and its fused distance to the glasses crop(s).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Candidate {
    /// Object id in the robot estimate.
    pub id: usize,
    /// Fused squared distance.
    pub distance: f32,
}

/// Why an answer is unsure.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "reason", rename_all = "snake_case")]
pub enum Unsure {
    /// The best two are within the margin of each other.
    TooClose {
        /// Relative margin found.
        margin: f32,
    },
    /// The best is farther than the maximum distance.
    TooFar {
        /// Its distance.
        distance: f32,
    },
}

/// The answer of [`identify`].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Identification {
    /// The best candidate, even when unsure.
    pub best: Candidate,
    /// All candidates, nearest first.
    pub ranking: Vec<Candidate>,
    /// Confidence in `[0, 1]`: the relative margin to the runner-up; with a single candidate,
    /// `1 - d / max_distance`.
    pub confidence: f32,
    /// `None` when sure.
    pub unsure: Option<Unsure>,
}

impl Identification {
    /// The chosen object id, `None` when unsure.
    pub fn chosen(&self) -> Option<usize> {
        self.unsure.is_none().then_some(self.best.id)
    }
}

/// Rank `robot` (object id, embedding) against the glasses embeddings. Errors without glasses or
/// robot embeddings, or when their lengths differ. NaN distances rank last.
pub fn identify(glasses: &[Embedding], robot: &[(usize, Embedding)], opts: &IdentifyOptions) -> Result<Identification> {
    identify_with_prior(glasses, robot, &[], opts)
}

/// [`identify`] with a per-object term added to the fused distance before ranking (`prior[k]`
/// for `robot[k]`; missing entries are 0): what other evidence says against each object, on the
/// distance's scale (the gaze geometry of [`crate::glasses::localize`]). The margin and confidence are
/// those of the sums; "too far" looks at the best object's appearance distance alone.
pub fn identify_with_prior(
    glasses: &[Embedding],
    robot: &[(usize, Embedding)],
    prior: &[f32],
    opts: &IdentifyOptions,
) -> Result<Identification> {
    if glasses.is_empty() {
        return Err(Error::NoCandidates { message: "no glasses crop to match".into() });
    }
    if robot.is_empty() {
        return Err(Error::NoCandidates { message: "no robot crop: zero objects on the table".into() });
    }
    let dim = robot[0].1.len();
    if let Some(bad) = glasses.iter().map(Vec::len).chain(robot.iter().map(|r| r.1.len())).find(|&l| l != dim) {
        return Err(Error::NoCandidates { message: format!("embedding lengths differ ({bad} vs {dim})") });
    }
    let appearance: Vec<(usize, f32)> = robot
        .iter()
        .map(|(id, r)| {
            let ds = glasses.iter().map(|g| squared_distance(g, r));
            let distance = match opts.fusion {
                Fusion::Mean => ds.sum::<f32>() / glasses.len() as f32,
                Fusion::Min => ds.fold(f32::INFINITY, f32::min),
            };
            (*id, if distance.is_nan() { f32::INFINITY } else { distance })
        })
        .collect();
    let mut ranking: Vec<Candidate> = appearance
        .iter()
        .enumerate()
        .map(|(k, &(id, d))| {
            let p = prior.get(k).copied().filter(|p| p.is_finite()).unwrap_or(0.0);
            Candidate { id, distance: d + p }
        })
        .collect();
    ranking.sort_by(|a, b| a.distance.total_cmp(&b.distance).then(a.id.cmp(&b.id)));
    let best = ranking[0];
    let best_appearance = appearance.iter().find(|a| a.0 == best.id).map_or(best.distance, |a| a.1);
    let (confidence, margin) = match ranking.get(1) {
        Some(r) if r.distance > 0.0 && r.distance.is_finite() => {
            let m = ((r.distance - best.distance) / r.distance).clamp(0.0, 1.0);
            (m, Some(m))
        }
        Some(_) => (0.0, Some(0.0)),
        None => ((1.0 - best.distance / opts.max_distance.max(1e-6)).clamp(0.0, 1.0), None),
    };
    let within = matches!(
        best_appearance.partial_cmp(&opts.max_distance),
        Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)
    );
    let unsure = if !within {
        Some(Unsure::TooFar { distance: best_appearance })
    } else {
        margin.filter(|m| *m < opts.min_margin).map(|margin| Unsure::TooClose { margin })
    };
    Ok(Identification { best, ranking, confidence, unsure })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_wins_with_margin_confidence() {
        let robot = vec![(3, vec![1.0, 0.0]), (7, vec![0.0, 1.0]), (9, vec![0.7, 0.7])];
        let id = identify(&[vec![0.1, 0.95]], &robot, &IdentifyOptions::default()).expect("id");
        assert_eq!(id.chosen(), Some(7));
        assert_eq!(id.ranking.iter().map(|c| c.id).collect::<Vec<_>>(), vec![7, 9, 3]);
        let (d1, d2) = (id.ranking[0].distance, id.ranking[1].distance);
        assert!((id.confidence - (d2 - d1) / d2).abs() < 1e-6);
    }

    #[test]
    fn unsure_when_too_close_or_too_far() {
        let robot = vec![(0, vec![1.0, 0.0]), (1, vec![0.0, 1.0])];
        let tie = identify(&[vec![0.5, 0.5]], &robot, &IdentifyOptions::default()).expect("tie");
        assert!(matches!(tie.unsure, Some(Unsure::TooClose { .. })) && tie.chosen().is_none());
        let far = identify(&[vec![-3.0, -3.0]], &robot, &IdentifyOptions::default()).expect("far");
        assert!(matches!(far.unsure, Some(Unsure::TooFar { .. })));
        let one = identify(&[vec![0.9, 0.1]], &robot[..1], &IdentifyOptions::default()).expect("one");
        assert_eq!(one.chosen(), Some(0));
        assert!(one.confidence > 0.9);
    }

    #[test]
    fn fusion_over_crops_and_bad_inputs() {
        let robot = vec![(0, vec![1.0, 0.0]), (1, vec![0.0, 1.0])];
        // One blurred frame points at 1, two good ones at 0: the mean picks 0, min picks 1.
        let g = vec![vec![0.9, 0.0], vec![1.0, 0.1], vec![0.0, 1.0]];
        let mean = identify(&g, &robot, &IdentifyOptions::default()).expect("mean");
        assert_eq!(mean.best.id, 0);
        let min = identify(&g, &robot, &IdentifyOptions { fusion: Fusion::Min, ..Default::default() }).expect("min");
        assert_eq!(min.ranking[0].distance, 0.0);
        assert!(identify(&[], &robot, &IdentifyOptions::default()).is_err());
        assert!(identify(&g, &[], &IdentifyOptions::default()).is_err());
        assert!(identify(&[vec![1.0]], &robot, &IdentifyOptions::default()).is_err());
        let nan = identify(&[vec![f32::NAN, 0.0]], &robot, &IdentifyOptions::default()).expect("nan");
        assert!(matches!(nan.unsure, Some(Unsure::TooFar { .. })));
    }

    #[test]
    fn a_prior_breaks_a_look_alike_tie_but_not_the_distance_limit() {
        // Two look-alikes the crop cannot tell apart; the geometry says the second.
        let robot = vec![(4, vec![1.0, 0.0]), (5, vec![1.0, 0.01]), (6, vec![0.0, 1.0])];
        let g = [vec![1.0, 0.005]];
        let plain = identify(&g, &robot, &IdentifyOptions::default()).expect("plain");
        assert!(matches!(plain.unsure, Some(Unsure::TooClose { .. })));
        let with = identify_with_prior(&g, &robot, &[1.0, 0.0, 1.0], &IdentifyOptions::default()).expect("prior");
        assert_eq!(with.chosen(), Some(5));
        assert!(with.ranking[0].distance < 1e-3 && (with.ranking[1].distance - 1.0).abs() < 1e-3);
        // A prior does not make a far match near.
        let far = identify_with_prior(&[vec![-3.0, -3.0]], &robot, &[0.0, -10.0, 0.0], &IdentifyOptions::default());
        assert!(matches!(far.expect("far").unsure, Some(Unsure::TooFar { .. })));
    }
}
