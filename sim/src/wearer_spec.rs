//! `[wearer]` of a scene spec: the glasses profile and the wearer's ranges. Apart from the
//! wearer itself so that specs parse where the renderer does not build (the browser).

use gazepick_core::base::camera::{CameraModel, Distortion};
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// A closed range `[lo, hi]` (as `spec::Range`; named here so the two files need not import each
/// other).
pub type Range = [f64; 2];

/// Which eye tracker the wearer has on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum GlassesProfile {
    /// Pupil Invisible: scene camera 1088x1080 at 30 Hz, 8-coefficient rational distortion.
    Invisible,
    /// Pupil Labs Neon: scene camera 1600x1200 at 30 Hz, 103° x 77°.
    Neon,
}

impl GlassesProfile {
    /// The scene camera of this profile (DESIGN.md). Neon's values are representative, not a
    /// real unit's calibration: chosen to give its 103° x 77° field of view (checked by a test).
    pub fn camera(self) -> CameraModel {
        match self {
            GlassesProfile::Invisible => CameraModel::pupil_invisible(),
            GlassesProfile::Neon => CameraModel {
                width_px: 1600,
                height_px: 1200,
                fx: 895.0,
                fy: 894.6,
                cx: 801.3,
                cy: 598.7,
                // Pupil Invisible's lens model: with this focal length it spans Neon's 103° x 77°.
                distortion: Distortion::Rational([-0.1252, 0.1007, 0.00068, -0.00017, 0.0172, 0.2028, 0.0103, 0.0633]),
            },
        }
    }

    /// Lower-case name (`invisible`, `neon`).
    pub fn name(self) -> &'static str {
        match self {
            GlassesProfile::Invisible => "invisible",
            GlassesProfile::Neon => "neon",
        }
    }
}

/// The wearer and their glasses (`[wearer]` in a scene spec). Ranges are drawn uniformly.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct WearerSpec {
    /// Eye tracker profile.
    pub profile: GlassesProfile,
    /// Gaze sampling rate, Hz (Pupil Invisible: 200 in the cloud, 120 in real time).
    pub gaze_hz: f64,
    /// Scene camera frame rate, Hz.
    pub fps: f64,
    /// Eye height above the floor, m.
    pub head_height_m: Range,
    /// Distance of the standing point from the table edge, m.
    pub stand_off_m: Range,
    /// Azimuth of the standing point about the table centre, degrees from the robot's `+x` (0: the
    /// far side, facing the robot; 180: beside the robot).
    pub azimuth_deg: Range,
    /// The wearer keeps at least this far from the robot's base (`base` origin), m.
    pub robot_clearance_m: f64,
    /// Walk before stopping, m.
    pub walk_m: Range,
    /// Walking speed, m/s.
    pub walk_speed_mps: Range,
    /// Time spent looking away from the objects before turning to the target, s.
    pub look_away_s: Range,
    /// Dwell on the target, s.
    pub dwell_s: Range,
    /// Time after the dwell (looking away again), s.
    pub tail_s: f64,
    /// How far the head's aim may be from the target (the eyes make up the rest), degrees.
    pub head_offset_deg: f64,
    /// Per-recording calibration offset, degrees (magnitude range; the direction is random).
    pub calibration_offset_deg: Range,
    /// Per-fixation random error, standard deviation per axis, degrees.
    pub error_deg: f64,
    /// Per-sample measurement noise, standard deviation per axis, degrees.
    pub noise_deg: f64,
    /// Blink rate outside the dwell, per second.
    pub blink_rate_hz: f64,
    /// Standing points tried before the target counts as not visible.
    pub max_positions: u32,
    /// Exposure time of a scene-camera row, ms.
    pub exposure_ms: f64,
    /// Rolling-shutter readout time, top row to bottom row, ms.
    pub readout_ms: f64,
    /// Sub-frames rendered at most per frame for motion blur.
    pub max_subframes: u32,
    /// RGB noise standard deviation, 8-bit levels.
    pub rgb_noise: f64,
    /// White balance gain range of red and blue against green (per recording).
    pub white_balance: Range,
}

impl Default for WearerSpec {
    fn default() -> Self {
        Self {
            profile: GlassesProfile::Invisible,
            gaze_hz: 200.0,
            fps: 30.0,
            head_height_m: [1.5, 1.8],
            stand_off_m: [0.05, 0.35],
            azimuth_deg: [0.0, 360.0],
            robot_clearance_m: 0.7,
            walk_m: [0.3, 1.2],
            walk_speed_mps: [0.6, 1.1],
            look_away_s: [0.6, 1.5],
            dwell_s: [0.5, 2.0],
            tail_s: 0.3,
            head_offset_deg: 8.0,
            calibration_offset_deg: [0.5, 3.0],
            error_deg: 1.5,
            noise_deg: 0.2,
            blink_rate_hz: 0.6,
            max_positions: 32,
            exposure_ms: 8.0,
            readout_ms: 20.0,
            max_subframes: 10,
            rgb_noise: 3.0,
            white_balance: [0.85, 1.15],
        }
    }
}

impl WearerSpec {
    /// Check the fields; `bad(field, message)` builds the error (the spec knows file and line).
    pub fn check(&self, bad: &dyn Fn(&str, String) -> Error) -> Result<()> {
        let range = |key: &str, r: Range, lo: f64, hi: f64| -> Result<()> {
            if r.iter().all(|x| x.is_finite() && (lo..=hi).contains(x)) && r[0] <= r[1] {
                Ok(())
            } else {
                Err(bad(key, format!("{r:?} must be a range lo <= hi inside [{lo}, {hi}]")))
            }
        };
        let scalar = |key: &str, v: f64, lo: f64, hi: f64| -> Result<()> {
            if v.is_finite() && (lo..=hi).contains(&v) {
                Ok(())
            } else {
                Err(bad(key, format!("{v} must be in [{lo}, {hi}]")))
            }
        };
        scalar("gaze_hz", self.gaze_hz, 30.0, 1000.0)?;
        scalar("fps", self.fps, 1.0, 120.0)?;
        range("head_height_m", self.head_height_m, 0.5, 2.5)?;
        range("stand_off_m", self.stand_off_m, 0.05, 3.0)?;
        range("azimuth_deg", self.azimuth_deg, -360.0, 720.0)?;
        scalar("robot_clearance_m", self.robot_clearance_m, 0.0, 5.0)?;
        range("walk_m", self.walk_m, 0.0, 10.0)?;
        range("walk_speed_mps", self.walk_speed_mps, 0.1, 3.0)?;
        range("look_away_s", self.look_away_s, 0.2, 30.0)?;
        range("dwell_s", self.dwell_s, 0.1, 30.0)?;
        scalar("tail_s", self.tail_s, 0.0, 30.0)?;
        scalar("head_offset_deg", self.head_offset_deg, 0.0, 30.0)?;
        range("calibration_offset_deg", self.calibration_offset_deg, 0.0, 20.0)?;
        scalar("error_deg", self.error_deg, 0.0, 20.0)?;
        scalar("noise_deg", self.noise_deg, 0.0, 10.0)?;
        scalar("blink_rate_hz", self.blink_rate_hz, 0.0, 3.0)?;
        if !(1..=10_000).contains(&self.max_positions) {
            return Err(bad("max_positions", format!("{} must be in 1..=10000", self.max_positions)));
        }
        scalar("exposure_ms", self.exposure_ms, 0.05, 100.0)?;
        scalar("readout_ms", self.readout_ms, 0.0, 100.0)?;
        if !(1..=64).contains(&self.max_subframes) {
            return Err(bad("max_subframes", format!("{} must be in 1..=64", self.max_subframes)));
        }
        scalar("rgb_noise", self.rgb_noise, 0.0, 64.0)?;
        range("white_balance", self.white_balance, 0.3, 3.0)?;
        Ok(())
    }
}
