//! A calibrated probability that an answer is right, and what a robot does with it: `pick` when
//! the probability clears the model's threshold, `ask` ("this one or that one?") otherwise.
//!
//! The probability is a logistic function of a few features of the answer ([`FEATURES`]: the
//! margin to the runner-up, the best appearance distance, and, when the glasses were localised,
//! how far the gaze is from the best and the second object). Its weights and the threshold are
//! fitted by [`fit_logistic`] on tuning seeds (`gazepick eval identify --fit-confidence`), never
//! on the protocol's seeds, one model per embedder and mode, with the pick threshold of
//! [`DEFAULT_PICK_THRESHOLD`]; `models/confidence.json` holds the
//! committed ones. The measures that say whether it means something are here too: the expected
//! calibration error ([`expected_calibration_error`]) and the risk-coverage curve
//! ([`risk_coverage`]).

use serde::{Deserialize, Serialize};

use crate::{Error, Result};

/// The features, in the order of [`ConfidenceModel::weights`].
///
/// - `margin`: the relative margin to the runner-up of the ranked distances, in `[0, 1]`;
/// - `best_distance`: the best object's appearance distance (the embedder's squared distance);
/// - `gap`: the runner-up's ranked distance less the best's (absolute, capped at 2);
/// - `localized`: 1 when the glasses' pose was found;
/// - `gaze_best`: the gaze's distance to the best object's visible part / [`GAZE_SCALE_PX`],
///   capped at 1 (0 when not localised);
/// - `gaze_runner_up`: the same for the runner-up (0 when not localised).
pub const FEATURES: [&str; 6] = ["margin", "best_distance", "gap", "localized", "gaze_best", "gaze_runner_up"];

/// Pick when the probability of being right is at least this: with a calibrated probability `p`,
/// picking costs `(1 - p) * wrong` and asking costs `ask`, so picking pays when
/// `p >= wrong / (wrong + ask)`; 0.9 says a wrong grasp costs nine questions.
pub const DEFAULT_PICK_THRESHOLD: f64 = 0.9;

/// Gaze distances are divided by this and capped at 1 (Pupil Invisible: 60 px ~ 4.6 degrees).
pub const GAZE_SCALE_PX: f64 = 60.0;

/// The format tag of a confidence model file.
pub const FORMAT: &str = "gazepick-confidence/1";

/// The committed models (`models/confidence.json`), fitted on tuning seeds.
pub const COMMITTED: &str = include_str!("../../../models/confidence.json");

/// The committed models, parsed once; none when the file does not parse (a test holds it
/// parsing).
pub fn committed_models() -> &'static ConfidenceModels {
    static MODELS: std::sync::OnceLock<ConfidenceModels> = std::sync::OnceLock::new();
    MODELS.get_or_init(|| {
        ConfidenceModels::parse(COMMITTED, "models/confidence.json")
            .unwrap_or(ConfidenceModels { format: FORMAT.into(), models: Vec::new() })
    })
}

/// Which answers a model is for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ConfidenceMode {
    /// Answers by appearance alone.
    Appearance,
    /// Answers with the glasses localised (the gaze geometry added; pose found or not).
    Localized,
}

/// A fitted logistic model of "the answer is right".
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConfidenceModel {
    /// The embedder whose answers it was fitted on ([`crate::matching::embed::Embedder::name`]).
    pub embedder: String,
    /// The answers it is for.
    pub mode: ConfidenceMode,
    /// The feature names, as [`FEATURES`] (checked when parsed).
    pub features: Vec<String>,
    /// One weight per feature.
    pub weights: Vec<f64>,
    /// The intercept.
    pub bias: f64,
    /// `pick` when the probability is at least this.
    pub threshold: f64,
    /// What it was fitted on (command, seeds, trials).
    pub fitted_on: String,
}

/// The models of a file (`models/confidence.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ConfidenceModels {
    /// [`FORMAT`].
    pub format: String,
    /// The models.
    pub models: Vec<ConfidenceModel>,
}

impl ConfidenceModels {
    /// Parse and check a models file (`file` names it in errors).
    pub fn parse(text: &str, file: &str) -> Result<Self> {
        let bad = |field: String, message: String| Error::Model { file: file.into(), field, message };
        let m: Self = serde_json::from_str(text).map_err(|e| bad("json".into(), e.to_string()))?;
        if m.format != FORMAT {
            return Err(bad("format".into(), format!("{:?}, expected {FORMAT:?}", m.format)));
        }
        for (i, c) in m.models.iter().enumerate() {
            c.check().map_err(|(field, message)| bad(format!("models[{i}].{field}"), message))?;
        }
        Ok(m)
    }

    /// The model for answers of `embedder` in `mode`, if any.
    pub fn find(&self, embedder: &str, mode: ConfidenceMode) -> Option<&ConfidenceModel> {
        self.models.iter().find(|m| m.embedder == embedder && m.mode == mode)
    }
}

impl ConfidenceModel {
    fn check(&self) -> std::result::Result<(), (String, String)> {
        if self.features != FEATURES {
            return Err(("features".into(), format!("{:?}, expected {FEATURES:?}", self.features)));
        }
        if self.weights.len() != FEATURES.len() {
            return Err(("weights".into(), format!("{} values, expected {}", self.weights.len(), FEATURES.len())));
        }
        if let Some((k, w)) = self.weights.iter().enumerate().find(|(_, w)| !w.is_finite()) {
            return Err((format!("weights[{k}]"), format!("{w} is not a finite number")));
        }
        if !self.bias.is_finite() {
            return Err(("bias".into(), format!("{} is not a finite number", self.bias)));
        }
        if !(0.0..=1.0).contains(&self.threshold) {
            return Err(("threshold".into(), format!("{} is not a probability", self.threshold)));
        }
        Ok(())
    }

    /// The probability that an answer with features `x` ([`FEATURES`]) is right.
    pub fn probability(&self, x: &[f64; 6]) -> f64 {
        sigmoid(self.bias + self.weights.iter().zip(x).map(|(w, v)| w * v).sum::<f64>())
    }
}

/// The features of an answer ([`FEATURES`]). `ranked`: the ranked distances, best first (the
/// appearance distance plus any geometric term); `best_appearance`: the best one's appearance
/// distance; `gaze_px`: with the glasses localised, the gaze's distance to the best and to the
/// runner-up object's visible part (`None` for one not in view).
pub fn features(ranked: &[f32], best_appearance: f32, gaze_px: Option<[Option<f64>; 2]>) -> [f64; 6] {
    let d1 = ranked.first().copied().map_or(f64::INFINITY, f64::from);
    let d2 = ranked.get(1).copied().map_or(f64::INFINITY, f64::from);
    let margin = if d2.is_finite() && d2 > 0.0 { ((d2 - d1) / d2).clamp(0.0, 1.0) } else { 1.0 };
    let gap = if d2.is_finite() { (d2 - d1).clamp(0.0, 2.0) } else { 2.0 };
    let best = f64::from(best_appearance);
    let best = if best.is_finite() { best.min(4.0) } else { 4.0 };
    let scaled = |d: Option<f64>| d.map_or(1.0, |d| (d / GAZE_SCALE_PX).clamp(0.0, 1.0));
    let (localized, g1, g2) = match gaze_px {
        Some([a, b]) => (1.0, scaled(a), scaled(b)),
        None => (0.0, 0.0, 0.0),
    };
    [margin, best, gap, localized, g1, g2]
}

fn sigmoid(z: f64) -> f64 {
    if z >= 0.0 {
        1.0 / (1.0 + (-z).exp())
    } else {
        let e = z.exp();
        e / (1.0 + e)
    }
}

/// A logistic regression of `right` on `x` by Newton's method (iteratively reweighted least
/// squares) with an L2 penalty `l2` on the weights (not the bias): `(weights, bias)`. Errors
/// with fewer than 10 examples or without both outcomes among them.
pub fn fit_logistic(x: &[[f64; 6]], right: &[bool], l2: f64) -> Result<(Vec<f64>, f64)> {
    const N: usize = 7;
    let bad = |message: String| Error::Fit { what: "confidence model", examples: x.len(), message };
    if x.len() != right.len() || x.len() < 10 {
        return Err(bad(format!("needs at least 10 examples with labels ({} labels)", right.len())));
    }
    if right.iter().all(|&r| r) || right.iter().all(|&r| !r) {
        return Err(bad("needs right and wrong answers among the examples".into()));
    }
    let mut beta = [0.0f64; N];
    for _ in 0..50 {
        let mut grad = [0.0f64; N];
        let mut hess = [[0.0f64; N]; N];
        for (xi, &yi) in x.iter().zip(right) {
            let row: [f64; N] = [xi[0], xi[1], xi[2], xi[3], xi[4], xi[5], 1.0];
            let p = sigmoid(row.iter().zip(&beta).map(|(a, b)| a * b).sum());
            let w = (p * (1.0 - p)).max(1e-9);
            for a in 0..N {
                grad[a] += (f64::from(u8::from(yi)) - p) * row[a];
                for b in 0..N {
                    hess[a][b] += w * row[a] * row[b];
                }
            }
        }
        for a in 0..N - 1 {
            grad[a] -= l2 * beta[a];
            hess[a][a] += l2;
        }
        hess[N - 1][N - 1] += 1e-9;
        let step = crate::base::linalg::cholesky_solve(&hess, &grad)
            .ok_or_else(|| bad("the normal equations are singular".into()))?;
        for a in 0..N {
            beta[a] += step[a];
        }
        if step.iter().map(|s| s.abs()).fold(0.0, f64::max) < 1e-10 {
            break;
        }
    }
    Ok((beta[..N - 1].to_vec(), beta[N - 1]))
}

/// The expected calibration error of probabilities `p` against outcomes `right`: the
/// count-weighted mean, over `bins` equal-width bins of `p`, of |mean p - share right|.
pub fn expected_calibration_error(p: &[f64], right: &[bool], bins: usize) -> f64 {
    let bins = bins.max(1);
    let mut sum = vec![(0.0f64, 0.0f64); bins];
    for (&pi, &ri) in p.iter().zip(right) {
        let b = ((pi * bins as f64) as usize).min(bins - 1);
        sum[b].0 += pi;
        sum[b].1 += f64::from(u8::from(ri));
    }
    let n = p.len().min(right.len()).max(1) as f64;
    // Sum over bins of (count / n) * |mean p - share right| = |sum p - count right| / n.
    sum.iter().map(|&(sp, sr)| (sp - sr).abs() / n).sum()
}

/// One point of a risk-coverage curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CoveragePoint {
    /// Answers with a probability of at least this are picked.
    pub threshold: f64,
    /// Share of answers picked.
    pub coverage: f64,
    /// Share of the picked ones that are right.
    pub precision: f64,
}

/// Coverage and precision when answers with `p >= t` are picked, for `t` in `thresholds`.
pub fn risk_coverage(p: &[f64], right: &[bool], thresholds: &[f64]) -> Vec<CoveragePoint> {
    let n = p.len().min(right.len()).max(1) as f64;
    thresholds
        .iter()
        .map(|&t| {
            let (picked, ok) = p
                .iter()
                .zip(right)
                .filter(|(pi, _)| **pi >= t)
                .fold((0usize, 0usize), |(a, b), (_, &r)| (a + 1, b + usize::from(r)));
            CoveragePoint {
                threshold: t,
                coverage: picked as f64 / n,
                precision: if picked == 0 { 1.0 } else { ok as f64 / picked as f64 },
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::rng::SplitMix64;

    /// Answers drawn from a known logistic model: the fit recovers its weights, its
    /// probabilities are calibrated, and picking the sure ones is more precise than picking all.
    #[test]
    fn the_fit_recovers_a_known_model_and_is_calibrated() {
        let truth = [4.0, -1.0, 0.0, 0.0, -2.0, 1.5];
        let bias = 0.5;
        let mut rng = SplitMix64::new(3);
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for _ in 0..4000 {
            let loc = f64::from(u8::from(rng.uniform(0.0, 1.0) < 0.7));
            let xi = [
                rng.uniform(0.0, 1.0),
                rng.uniform(0.0, 1.0),
                rng.uniform(0.0, 1.0),
                loc,
                loc * rng.uniform(0.0, 1.0),
                loc * rng.uniform(0.0, 1.0),
            ];
            let z = bias + truth.iter().zip(&xi).map(|(w, v)| w * v).sum::<f64>();
            y.push(rng.uniform(0.0, 1.0) < sigmoid(z));
            x.push(xi);
        }
        let (w, b) = fit_logistic(&x, &y, 1e-3).expect("fit");
        for (k, (got, want)) in w.iter().zip(&truth).enumerate() {
            // The gap feature is unused; the localised flag is confounded with nothing.
            assert!((got - want).abs() < 0.45, "weight {k}: {got:.2} vs {want}");
        }
        assert!((b - bias).abs() < 0.45, "bias {b:.2}");
        let model = ConfidenceModel {
            embedder: "test".into(),
            mode: ConfidenceMode::Localized,
            features: FEATURES.iter().map(|s| s.to_string()).collect(),
            weights: w,
            bias: b,
            threshold: 0.5,
            fitted_on: "test".into(),
        };
        let p: Vec<f64> = x.iter().map(|xi| model.probability(xi)).collect();
        let ece = expected_calibration_error(&p, &y, 10);
        assert!(ece < 0.03, "ece {ece:.3}");
        // The same probabilities turned upside down are badly calibrated.
        let wrong: Vec<f64> = p.iter().map(|p| 1.0 - p).collect();
        assert!(expected_calibration_error(&wrong, &y, 10) > 0.3);
        // Picking the sure ones is more precise than picking all.
        let curve = risk_coverage(&p, &y, &[0.0, 0.9]);
        assert!(curve[0].coverage == 1.0 && curve[1].precision > curve[0].precision + 0.05, "{curve:?}");
        assert!(curve[1].precision >= 0.9 && curve[1].coverage > 0.1 && curve[1].coverage < 1.0, "{curve:?}");
    }

    #[test]
    fn features_of_answers() {
        let f = features(&[0.2, 0.8, 1.0], 0.2, None);
        assert!((f[0] - 0.75).abs() < 1e-6 && (f[2] - 0.6).abs() < 1e-6 && f[3] == 0.0);
        let g = features(&[0.2], 0.1, Some([Some(30.0), None]));
        assert_eq!([g[0], g[2], g[3], g[4], g[5]], [1.0, 2.0, 1.0, 0.5, 1.0]);
        let nan = features(&[f32::NAN, f32::INFINITY], f32::NAN, None);
        assert!(nan.iter().all(|v| v.is_finite()));
    }

    #[test]
    fn the_committed_models_parse() {
        ConfidenceModels::parse(COMMITTED, "models/confidence.json").expect("models/confidence.json");
    }

    #[test]
    fn bad_models_and_fits_are_refused() {
        let ok = r#"{"format":"gazepick-confidence/1","models":[{"embedder":"e","mode":"appearance","features":["margin","best_distance","gap","localized","gaze_best","gaze_runner_up"],"weights":[1,2,3,4,5,6],"bias":0,"threshold":0.9,"fitted_on":"x"}]}"#;
        let m = ConfidenceModels::parse(ok, "c.json").expect("parses");
        assert!(m.find("e", ConfidenceMode::Appearance).is_some() && m.find("e", ConfidenceMode::Localized).is_none());
        let short = ok.replace("[1,2,3,4,5,6]", "[1,2]");
        let e = ConfidenceModels::parse(&short, "c.json").expect_err("short").to_string();
        assert!(e.contains("c.json") && e.contains("models[0].weights") && e.contains("2 values"), "{e}");
        let t = ok.replace("0.9", "1.5");
        assert!(ConfidenceModels::parse(&t, "c.json").expect_err("threshold").to_string().contains("1.5"));
        assert!(fit_logistic(&[[0.0; 6]; 20], &[true; 20], 1e-3).is_err());
    }
}
