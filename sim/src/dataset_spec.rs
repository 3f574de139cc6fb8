//! `[dataset]` of a scene spec, apart from the dataset writer so that specs parse where the
//! renderer does not build (the browser).

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// `[dataset]` in a scene spec.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct DatasetSpec {
    /// Objects kept out of training and validation scenes (catalog names).
    pub held_out: Vec<String>,
    /// Fractions of scenes in train, validation and test (sum 1).
    pub splits: [f64; 3],
    /// Side of the square glasses crop around the gaze point, px.
    pub glasses_crop_px: u32,
    /// Uniform jitter of the glasses crop centre, +- px.
    pub jitter_px: f64,
    /// Trials per object instance.
    pub trials_per_object: u32,
    /// Glasses crops per trial (frames drawn inside the dwell).
    pub crops_per_trial: u32,
    /// Margin around the robot crop box, px.
    pub robot_margin_px: u32,
}

impl Default for DatasetSpec {
    fn default() -> Self {
        Self {
            held_out: vec!["cocoa-tub".into(), "water-bottle".into(), "biscuit-box".into()],
            splits: [0.7, 0.15, 0.15],
            glasses_crop_px: 192,
            jitter_px: 16.0,
            trials_per_object: 1,
            crops_per_trial: 1,
            robot_margin_px: 4,
        }
    }
}

impl DatasetSpec {
    /// Check the fields; `bad(field, message)` builds the error.
    pub fn check(&self, bad: &dyn Fn(&str, String) -> Error) -> Result<()> {
        let sum: f64 = self.splits.iter().sum();
        if !self.splits.iter().all(|f| f.is_finite() && *f >= 0.0) || (sum - 1.0).abs() > 1e-6 {
            return Err(bad("splits", format!("{:?} must be three fractions >= 0 summing to 1", self.splits)));
        }
        if !(32..=1024).contains(&self.glasses_crop_px) {
            return Err(bad("glasses_crop_px", format!("{} must be in 32..=1024", self.glasses_crop_px)));
        }
        if !(self.jitter_px.is_finite() && (0.0..=256.0).contains(&self.jitter_px)) {
            return Err(bad("jitter_px", format!("{} must be in [0, 256]", self.jitter_px)));
        }
        if !(1..=16).contains(&self.trials_per_object) || !(1..=16).contains(&self.crops_per_trial) {
            return Err(bad("trials_per_object", "trials_per_object and crops_per_trial must be in 1..=16".into()));
        }
        if self.robot_margin_px > 64 {
            return Err(bad("robot_margin_px", format!("{} must be <= 64", self.robot_margin_px)));
        }
        Ok(())
    }
}
