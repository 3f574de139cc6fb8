//! The wearer's gaze offset learned over a session (implicit calibration).
//!
//! An eye tracker's error is mostly a constant offset per wearer and recording plus a smaller
//! error per fixation. Every pick the robot is sure of says where the wearer really looked (the
//! chosen object's visible part in the glasses frame), so its residual against the measured
//! gaze is evidence of that offset. [`GazeOffset`] keeps a robust running estimate: a Huber
//! M-estimate over the residuals seen so far, each weighted down by a forgetting factor per later
//! pick, with a prior (a recording's own stored offset, or zero) counting as a few picks. Later
//! triggers' gaze is corrected by it before their crops are cut and the gaze geometry measured.
//!
//! Angles: `[right, up]` in the scene camera's optical frame (x right, y down, z forward):
//! `right = atan(x / z)`, `up = -atan2(y / z, sqrt(1 + (x / z)^2))`. In these two angles an offset
//! adds exactly (the simulated wearer's calibration offset and fixation error are added in them),
//! so correcting a gaze is a subtraction there.

use glam::{DVec2, DVec3};
use serde::{Deserialize, Serialize};

use crate::base::camera::CameraModel;
use crate::{Error, Result};

/// Options of [`GazeOffset`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct OffsetOptions {
    /// The prior's weight, in picks.
    pub prior_weight: f64,
    /// Each pick's weight is multiplied by this for every later pick (1: no forgetting).
    pub forgetting: f64,
    /// Residuals farther than this from the estimate count linearly (Huber), degrees.
    pub huber_deg: f64,
    /// Residuals larger than this are not learned from (the pick was probably wrong), degrees.
    pub max_residual_deg: f64,
    /// The estimate's magnitude is clamped to this, degrees.
    pub max_offset_deg: f64,
}

impl Default for OffsetOptions {
    /// Chosen for the simulated Pupil Invisible wearer (offset 0.5-3 degrees, fixation error 1.5
    /// degrees per axis): the prior holds for the first pick, two picks outweigh it.
    fn default() -> Self {
        Self { prior_weight: 1.0, forgetting: 0.95, huber_deg: 2.0, max_residual_deg: 8.0, max_offset_deg: 6.0 }
    }
}

impl OffsetOptions {
    /// Check the ranges.
    pub fn check(&self) -> Result<()> {
        let bad = |name: &'static str, v: f64, message: &'static str| {
            Err(Error::BadOption { name, value: v.to_string(), message })
        };
        if !(self.prior_weight.is_finite() && self.prior_weight >= 0.0) {
            return bad("offset prior weight", self.prior_weight, "must be >= 0");
        }
        if !(self.forgetting > 0.0 && self.forgetting <= 1.0) {
            return bad("offset forgetting", self.forgetting, "must be in (0, 1]");
        }
        for (name, v) in [
            ("offset huber (deg)", self.huber_deg),
            ("offset max residual (deg)", self.max_residual_deg),
            ("offset max (deg)", self.max_offset_deg),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(name, v, "must be > 0");
            }
        }
        Ok(())
    }
}

/// A recording's stored gaze offset (`info.json`'s `gaze_offset`, px, as
/// [`crate::io::neon::RecordingInfo::gaze_offset_px`] reads it) checked against the scene
/// camera. Pupil Labs' Companion app has already applied it to the recorded gaze ("gaze offset
/// applied to this recording using the offset correction"), so it is no prior for what is left:
/// the learner starts from zero either way. `Ok(degrees)` (`[right, up]`, for reports) or
/// `Err(warning)` when it is missing, malformed or absurd (over 20 degrees).
pub fn stored_offset_deg(
    stored: std::result::Result<Option<[f64; 2]>, String>,
    camera: &CameraModel,
) -> std::result::Result<[f64; 2], String> {
    let px = match stored {
        Ok(Some(px)) => px,
        Ok(None) => return Err("info.json has no gaze_offset: no stored offset correction".into()),
        Err(e) => return Err(format!("info.json: {e}; ignored")),
    };
    let centre = DVec2::new(camera.cx, camera.cy);
    // Pupil Labs' offset moves the gaze by +px (x right, y down).
    let (Some(at), Some(from)) = (pixel_angles(camera, centre + DVec2::from(px)), pixel_angles(camera, centre)) else {
        return Err(format!("info.json: gaze_offset = {px:?} px leaves the scene camera; ignored"));
    };
    let deg = [(at.x - from.x).to_degrees(), (at.y - from.y).to_degrees()];
    if deg[0].hypot(deg[1]) > 20.0 {
        return Err(format!(
            "info.json: gaze_offset = {px:?} px is {:.1} degrees, more than any calibration error (20); ignored",
            deg[0].hypot(deg[1])
        ));
    }
    Ok(deg)
}

/// The `[right, up]` angles of a direction in the optical frame, radians (`None` behind the
/// camera).
pub fn angles_of(d: DVec3) -> Option<DVec2> {
    if d.z <= 1e-9 {
        return None;
    }
    let (x, y) = (d.x / d.z, d.y / d.z);
    Some(DVec2::new(x.atan(), -(y.atan2((1.0 + x * x).sqrt()))))
}

/// The direction (optical frame, z = 1) of `[right, up]` angles, radians.
pub fn direction_of(a: DVec2) -> DVec3 {
    let x = a.x.tan();
    DVec3::new(x, -(a.y.tan()) * (1.0 + x * x).sqrt(), 1.0)
}

/// The `[right, up]` angles of pixel `px` through `camera`, radians.
pub fn pixel_angles(camera: &CameraModel, px: DVec2) -> Option<DVec2> {
    angles_of(camera.unproject(px)?)
}

/// The pixel at `[right, up]` angles, radians.
pub fn angles_pixel(camera: &CameraModel, a: DVec2) -> Option<DVec2> {
    camera.project(direction_of(a))
}

/// A learned offset's state, as reported.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OffsetState {
    /// The estimate, `[right, up]` degrees (measured gaze minus true).
    pub offset_deg: [f64; 2],
    /// Picks it rests on.
    pub picks: usize,
    /// The prior, degrees.
    pub prior_deg: [f64; 2],
}

/// The running estimate of a wearer's gaze offset.
#[derive(Debug, Clone, PartialEq)]
pub struct GazeOffset {
    opts: OffsetOptions,
    prior_deg: DVec2,
    /// Residuals learned from (degrees) with their current weights.
    residuals: Vec<(DVec2, f64)>,
    /// The prior's current weight (forgotten as the picks are).
    prior_weight: f64,
    estimate_deg: DVec2,
}

impl GazeOffset {
    /// An estimate starting at `prior_deg` (`[right, up]`; zero when the recording says nothing).
    pub fn new(prior_deg: [f64; 2], opts: OffsetOptions) -> Self {
        let prior = DVec2::from(prior_deg);
        Self { opts, prior_deg: prior, residuals: Vec::new(), prior_weight: opts.prior_weight, estimate_deg: prior }
    }

    /// Forget every pick: back to the prior (a new wearer or recording).
    pub fn reset(&mut self) {
        *self = Self::new(self.prior_deg.to_array(), self.opts);
    }

    /// The estimate and what it rests on.
    pub fn state(&self) -> OffsetState {
        OffsetState {
            offset_deg: self.estimate_deg.to_array(),
            picks: self.residuals.len(),
            prior_deg: self.prior_deg.to_array(),
        }
    }

    /// The estimate, `[right, up]` degrees.
    pub fn offset_deg(&self) -> [f64; 2] {
        self.estimate_deg.to_array()
    }

    /// Learn from a sure pick: the raw measured gaze was `residual_deg` (`[right, up]`) from
    /// where the chosen object is. Returns whether it was taken (not too large, finite).
    pub fn learn(&mut self, residual_deg: [f64; 2]) -> bool {
        let r = DVec2::from(residual_deg);
        if !r.is_finite() || r.length() > self.opts.max_residual_deg {
            return false;
        }
        for (_, w) in &mut self.residuals {
            *w *= self.opts.forgetting;
        }
        self.prior_weight *= self.opts.forgetting;
        self.residuals.push((r, 1.0));
        self.estimate_deg = self.solve();
        true
    }

    /// The Huber M-estimate of the weighted residuals and the prior, by reweighting from the
    /// weighted mean.
    fn solve(&self) -> DVec2 {
        let mut m = self.mean(|_| 1.0);
        for _ in 0..20 {
            let huber = |r: DVec2| {
                let d = r.distance(m);
                if d <= self.opts.huber_deg {
                    1.0
                } else {
                    self.opts.huber_deg / d
                }
            };
            let next = self.mean(huber);
            let done = next.distance(m) < 1e-6;
            m = next;
            if done {
                break;
            }
        }
        let len = m.length();
        if len > self.opts.max_offset_deg {
            m * (self.opts.max_offset_deg / len)
        } else {
            m
        }
    }

    fn mean(&self, robust: impl Fn(DVec2) -> f64) -> DVec2 {
        let (mut sum, mut weight) = (self.prior_deg * self.prior_weight, self.prior_weight);
        for &(r, w) in &self.residuals {
            let w = w * robust(r);
            sum += r * w;
            weight += w;
        }
        if weight > 0.0 {
            sum / weight
        } else {
            self.prior_deg
        }
    }

    /// Where a measured gaze pixel really points with the offset taken out (`None` when it does
    /// not map through the camera, e.g. NaN or behind it).
    pub fn correct_px(&self, camera: &CameraModel, px: DVec2) -> Option<DVec2> {
        if self.estimate_deg == DVec2::ZERO {
            return Some(px);
        }
        let a = pixel_angles(camera, px)?;
        let offset_rad = DVec2::new(self.estimate_deg.x.to_radians(), self.estimate_deg.y.to_radians());
        angles_pixel(camera, a - offset_rad)
    }
}

/// The residual `[right, up]` in degrees of a gaze at `gaze_px` against the point `target_px`
/// (measured minus true).
pub fn residual_deg(camera: &CameraModel, gaze_px: DVec2, target_px: DVec2) -> Option<[f64; 2]> {
    let (g, t) = (pixel_angles(camera, gaze_px)?, pixel_angles(camera, target_px)?);
    let r = g - t;
    Some([r.x.to_degrees(), r.y.to_degrees()])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::rng::SplitMix64;

    #[test]
    fn angles_round_trip_and_add() {
        let cam = CameraModel::pupil_invisible();
        for px in [DVec2::new(544.0, 540.0), DVec2::new(100.0, 900.0), DVec2::new(1000.0, 60.0)] {
            let a = pixel_angles(&cam, px).expect("in view");
            let back = angles_pixel(&cam, a).expect("projects");
            assert!(back.distance(px) < 1e-3, "{px} -> {back}");
        }
        // Up is up: a gaze above the centre has a positive up angle.
        assert!(pixel_angles(&cam, DVec2::new(544.0, 100.0)).expect("view").y > 0.0);
        let r = residual_deg(&cam, DVec2::new(600.0, 500.0), DVec2::new(560.0, 540.0)).expect("residual");
        assert!(r[0] > 0.0 && r[1] > 0.0, "right and up of the target: {r:?}");
    }

    /// Residuals drawn as offset + fixation error: the estimate nears the offset as picks come,
    /// a wild residual is refused, and a correction moves a gaze by the offset.
    #[test]
    fn the_estimate_converges_and_corrects() {
        let offset = DVec2::new(2.0, -1.0);
        let mut rng = SplitMix64::new(9);
        let mut errors = Vec::new();
        for _ in 0..300 {
            let mut g = GazeOffset::new([0.0, 0.0], OffsetOptions::default());
            let mut after = Vec::new();
            for _ in 0..8 {
                let r = offset + DVec2::new(rng.normal(), rng.normal()) * 1.5;
                g.learn(r.to_array());
                after.push(DVec2::from(g.offset_deg()).distance(offset));
            }
            errors.push(after);
        }
        let mean_at = |k: usize| errors.iter().map(|e| e[k]).sum::<f64>() / errors.len() as f64;
        assert!(mean_at(0) > mean_at(2) && mean_at(2) > mean_at(7), "{} {} {}", mean_at(0), mean_at(2), mean_at(7));
        assert!(mean_at(7) < 0.8, "after 8 picks {:.2} deg", mean_at(7));
        let mut g = GazeOffset::new([0.0, 0.0], OffsetOptions::default());
        assert!(!g.learn([30.0, 0.0]) && !g.learn([f64::NAN, 0.0]) && g.state().picks == 0);
        for _ in 0..20 {
            g.learn(offset.to_array());
        }
        assert!(DVec2::from(g.offset_deg()).distance(offset) < 0.1);
        let cam = CameraModel::pupil_invisible();
        let truth = DVec2::new(500.0, 600.0);
        let a = pixel_angles(&cam, truth).expect("view") + DVec2::new(2.0f64.to_radians(), (-1.0f64).to_radians());
        let measured = angles_pixel(&cam, a).expect("projects");
        let corrected = g.correct_px(&cam, measured).expect("corrects");
        assert!(corrected.distance(truth) < 3.0, "{measured} -> {corrected} vs {truth}");
    }

    #[test]
    fn stored_offsets_are_checked() {
        let cam = CameraModel::pupil_invisible();
        let d = stored_offset_deg(Ok(Some([27.2, 6.6])), &cam).expect("a real one");
        assert!(d[0] > 1.5 && d[0] < 2.5 && d[1] < 0.0 && d[1] > -1.0, "{d:?}");
        assert!(stored_offset_deg(Ok(Some([900.0, 0.0])), &cam).expect_err("absurd").contains("20"));
        assert!(stored_offset_deg(Ok(None), &cam).expect_err("missing").contains("no gaze_offset"));
        let bad = stored_offset_deg(Err("gaze_offset = \"NaN\" is not two finite numbers (px)".into()), &cam);
        assert!(bad.expect_err("malformed").contains("NaN"));
    }

    #[test]
    fn bad_options_are_refused() {
        assert!(OffsetOptions { forgetting: 0.0, ..OffsetOptions::default() }.check().is_err());
        assert!(OffsetOptions { huber_deg: f64::NAN, ..OffsetOptions::default() }.check().is_err());
        OffsetOptions::default().check().expect("default");
    }
}
