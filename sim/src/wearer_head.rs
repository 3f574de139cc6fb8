//! The wearer's head through a trial: a walk along the table side, a turn to the target and back,
//! with gait bob, postural sway and wobble; and the angle helpers the gaze plan shares.
//!
//! Frames: `base` (x forward, y left, z up); the glasses' scene camera is an optical frame (x
//! right, y down, z forward). Radians in code.

use gazepick_core::base::rng::SplitMix64;
use glam::{DAffine3, DMat3, DVec2, DVec3};
use serde::Serialize;

use crate::layout::Table;
use crate::wearer_spec::WearerSpec;

pub(crate) const DEG: f64 = std::f64::consts::PI / 180.0;

/// Minimum-jerk profile: 0 at `s <= 0`, 1 at `s >= 1`, zero velocity and acceleration at both ends.
pub(crate) fn min_jerk(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (10.0 + s * (-15.0 + 6.0 * s))
}

/// A unit direction from azimuth (about `z`, from `+x`) and elevation (up positive), radians.
pub(crate) fn dir_from(yaw: f64, pitch: f64) -> DVec3 {
    DVec3::new(libm::cos(pitch) * libm::cos(yaw), libm::cos(pitch) * libm::sin(yaw), libm::sin(pitch))
}

/// Azimuth and elevation of a direction, radians.
pub(crate) fn angles_of(d: DVec3) -> (f64, f64) {
    (libm::atan2(d.y, d.x), libm::atan2(d.z, libm::sqrt(d.x * d.x + d.y * d.y)))
}

/// Wrap an angle to `(-pi, pi]`.
pub(crate) fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut a = a % t;
    if a > std::f64::consts::PI {
        a -= t;
    } else if a <= -std::f64::consts::PI {
        a += t;
    }
    a
}

/// Rotate `d` by the angles `(right, up)` about the axes of its own local frame (small angles).
pub(crate) fn deflect(d: DVec3, right_rad: f64, up_rad: f64) -> DVec3 {
    let (yaw, pitch) = angles_of(d);
    dir_from(yaw - right_rad, pitch + up_rad)
}

/// A sum of sinusoids: `(amplitude, frequency Hz, phase)`.
#[derive(Debug, Clone, Serialize)]
pub(crate) struct Wobble(Vec<[f64; 3]>);

impl Wobble {
    pub(crate) fn draw(rng: &mut SplitMix64, amplitude: f64, freqs: &[f64]) -> Self {
        Self(
            freqs
                .iter()
                .map(|&f| {
                    [
                        amplitude * rng.uniform(0.5, 1.0),
                        f * rng.uniform(0.8, 1.25),
                        rng.uniform(0.0, std::f64::consts::TAU),
                    ]
                })
                .collect(),
        )
    }
    fn at(&self, t: f64) -> f64 {
        self.0.iter().map(|[a, f, p]| a * libm::sin(std::f64::consts::TAU * f * t + p)).sum()
    }
}

/// The head's path through a trial; evaluate with [`HeadPath::base_from_glasses`].
#[derive(Debug, Clone, Serialize)]
pub struct HeadPath {
    /// Eye position at the start of the walk, `base`, m.
    pub start_m: DVec3,
    /// Eye position where the wearer stops (and dwells), `base`, m.
    pub stand_m: DVec3,
    /// Walking time, s (0: no walk).
    pub walk_s: f64,
    /// Head aim while looking away: azimuth and elevation, radians.
    pub away_rad: [f64; 2],
    /// Head aim during the dwell (target plus the head offset): azimuth and elevation, radians.
    pub aim_rad: [f64; 2],
    /// Head turn start and end, s.
    pub turn_s: [f64; 2],
    /// Head turn back after the dwell, start and end, s.
    pub turn_back_s: [f64; 2],
    step_hz: f64,
    yaw_wobble: Wobble,
    pitch_wobble: Wobble,
    roll_wobble: Wobble,
    sway: Wobble,
}

impl HeadPath {
    /// Fraction of walking speed at time `t` (0 standing), for bob and sway.
    fn walking(&self, t: f64) -> f64 {
        if self.walk_s <= 0.0 || t >= self.walk_s {
            return 0.0;
        }
        let s = (t / self.walk_s).clamp(0.0, 1.0);
        // Derivative of min-jerk, normalised to 1 at the middle.
        30.0 * s * s * (1.0 - s) * (1.0 - s) / 1.875
    }

    /// Eye position at `t`, `base`, m.
    pub fn eye_m(&self, t: f64) -> DVec3 {
        let s = if self.walk_s > 0.0 { min_jerk(t / self.walk_s) } else { 1.0 };
        let mut p = self.start_m.lerp(self.stand_m, s);
        let w = self.walking(t);
        // Vertical bob twice per stride, lateral sway once; tiny postural sway when standing.
        p.z += 0.018 * w * libm::sin(std::f64::consts::TAU * self.step_hz * t);
        let along = (self.stand_m - self.start_m).try_normalize().unwrap_or(DVec3::X);
        let side = DVec3::new(-along.y, along.x, 0.0);
        p += side * (0.012 * w * libm::sin(std::f64::consts::PI * self.step_hz * t) + self.sway.at(t));
        p
    }

    /// Head aim (azimuth, elevation), radians, at `t`.
    fn aim(&self, t: f64) -> (f64, f64) {
        let [ya, pa] = self.away_rad;
        let [yb, pb] = self.aim_rad;
        let dy = wrap(yb - ya);
        let there = min_jerk((t - self.turn_s[0]) / (self.turn_s[1] - self.turn_s[0]).max(1e-3));
        let back = min_jerk((t - self.turn_back_s[0]) / (self.turn_back_s[1] - self.turn_back_s[0]).max(1e-3));
        let s = there - back;
        let w = self.walking(t);
        let yaw =
            ya + dy * s + self.yaw_wobble.at(t) + 0.8 * DEG * w * libm::sin(std::f64::consts::PI * self.step_hz * t);
        let pitch = pa
            + (pb - pa) * s
            + self.pitch_wobble.at(t)
            + 0.8 * DEG * w * libm::sin(std::f64::consts::TAU * self.step_hz * t);
        (yaw, pitch)
    }

    /// The scene camera's pose at `t` s: `base_from_glasses`, optical frame (x right, y down,
    /// z forward).
    pub fn base_from_glasses(&self, t: f64) -> DAffine3 {
        let (yaw, pitch) = self.aim(t);
        let forward = dir_from(yaw, pitch);
        let roll = self.roll_wobble.at(t);
        let right0 = forward.cross(DVec3::Z).try_normalize().unwrap_or(DVec3::NEG_Y);
        let down0 = forward.cross(right0);
        let (s, c) = (libm::sin(roll), libm::cos(roll));
        let right = right0 * c + down0 * s;
        let down = forward.cross(right);
        DAffine3::from_mat3_translation(DMat3::from_cols(right, down, forward), self.eye_m(t))
    }
}

/// Where the wearer stops and what they fixate on the target.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Standing {
    /// Azimuth of the standing point about the table centre, radians.
    pub az_rad: f64,
    /// The standing point on the floor, `base`, m.
    pub stand_m: DVec2,
    /// The eyes there, `base`, m.
    pub eye_m: DVec3,
    /// The fixated point on the target, `base`, m.
    pub target_point_m: DVec3,
}

/// The head's path and the timing the eyes follow.
pub(crate) struct HeadPlan {
    pub head: HeadPath,
    /// Start of the head turn to the target (the end of looking away), s.
    pub turn_start_s: f64,
    /// Length of the head turn, s.
    pub turn_s: f64,
    /// Length of the dwell, s.
    pub dwell_s: f64,
}

/// The walk to `standing` along the table side and the head's aims: away (towards the walking
/// direction or the room, far from the objects), then at the target with an offset the eyes
/// make up. The turn back is left open (`turn_back_s` infinite) until the dwell is placed.
pub(crate) fn plan_head(table: &Table, standing: &Standing, spec: &WearerSpec, rng: &mut SplitMix64) -> HeadPlan {
    let stand = standing.stand_m;
    let tangent =
        DVec2::new(-(stand - table.center_m).y, (stand - table.center_m).x).try_normalize().unwrap_or(DVec2::Y);
    let sign = if rng.next_f64() < 0.5 { 1.0 } else { -1.0 };
    let look_away = rng.uniform(spec.look_away_s[0], spec.look_away_s[1]);
    let speed = rng.uniform(spec.walk_speed_mps[0], spec.walk_speed_mps[1]);
    // Min-jerk walking peaks at 1.875x the mean speed; the walk ends 0.1 s before the turn.
    let walk_s = (rng.uniform(spec.walk_m[0], spec.walk_m[1]) / speed).min((look_away - 0.1).max(0.0));
    let mut start = stand + tangent * sign * walk_s * speed;
    let inside = |p: DVec2| {
        let d = (p - table.center_m).abs();
        d.x < table.half_m.x + 0.15 && d.y < table.half_m.y + 0.15
    };
    if inside(start) || start.length() < spec.robot_clearance_m {
        start = stand - tangent * sign * walk_s * speed;
    }
    let walk_s = if inside(start) || start.length() < spec.robot_clearance_m {
        start = stand;
        0.0
    } else {
        walk_s
    };
    let eye_stand = standing.eye_m;
    let start_m = start.extend(eye_stand.z);

    let (ty, tp) = angles_of(standing.target_point_m - eye_stand);
    let away_yaw = ty + sign * rng.uniform(70.0, 150.0) * DEG;
    let away_pitch = rng.uniform(-12.0, 5.0) * DEG;
    let off_r = rng.uniform(0.0, spec.head_offset_deg) * DEG;
    let off_a = rng.uniform(0.0, std::f64::consts::TAU);
    // People lower the eyes more than the head: the head aims above a low target.
    let aim = [ty + off_r * libm::cos(off_a), tp + off_r * libm::sin(off_a).abs() * 0.8];
    let turn_amp = wrap(aim[0] - away_yaw).abs().max((aim[1] - away_pitch).abs()) / DEG;
    let turn_dur = (0.25 + 0.004 * turn_amp).clamp(0.35, 0.9);
    let turn0 = look_away;
    let dwell = rng.uniform(spec.dwell_s[0], spec.dwell_s[1]);

    let head = HeadPath {
        start_m,
        stand_m: eye_stand,
        walk_s,
        away_rad: [away_yaw, away_pitch],
        aim_rad: aim,
        turn_s: [turn0, turn0 + turn_dur],
        turn_back_s: [f64::INFINITY, f64::INFINITY],
        step_hz: rng.uniform(1.7, 2.1),
        yaw_wobble: Wobble::draw(rng, 0.6 * DEG, &[0.23, 0.61, 1.3]),
        pitch_wobble: Wobble::draw(rng, 0.4 * DEG, &[0.31, 0.77, 1.7]),
        roll_wobble: Wobble::draw(rng, 0.7 * DEG, &[0.17, 0.53]),
        sway: Wobble::draw(rng, 0.003, &[0.21, 0.43]),
    };
    HeadPlan { head, turn_start_s: turn0, turn_s: turn_dur, dwell_s: dwell }
}

/// Spherical interpolation of unit vectors.
pub(crate) fn slerp(a: DVec3, b: DVec3, s: f64) -> DVec3 {
    let c = a.dot(b).clamp(-1.0, 1.0);
    let th = libm::acos(c);
    if th < 1e-9 {
        return a;
    }
    let sn = libm::sin(th);
    (a * (libm::sin((1.0 - s) * th) / sn) + b * (libm::sin(s * th) / sn)).normalize_or_zero()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn min_jerk_ends() {
        assert_eq!(min_jerk(-1.0), 0.0);
        assert_eq!(min_jerk(2.0), 1.0);
        assert!((min_jerk(0.5) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn glasses_pose_is_a_rotation() {
        let mut rng = SplitMix64::new(3);
        let head = HeadPath {
            start_m: DVec3::new(1.0, 1.0, 1.6),
            stand_m: DVec3::new(1.5, 1.0, 1.6),
            walk_s: 0.8,
            away_rad: [0.3, -0.1],
            aim_rad: [2.0, -0.6],
            turn_s: [1.0, 1.5],
            turn_back_s: [f64::INFINITY, f64::INFINITY],
            step_hz: 1.9,
            yaw_wobble: Wobble::draw(&mut rng, 0.01, &[0.3]),
            pitch_wobble: Wobble::draw(&mut rng, 0.01, &[0.3]),
            roll_wobble: Wobble::draw(&mut rng, 0.01, &[0.3]),
            sway: Wobble::draw(&mut rng, 0.003, &[0.3]),
        };
        for t in [0.0, 0.4, 1.2, 2.0] {
            let m = head.base_from_glasses(t).matrix3;
            assert!((m.determinant() - 1.0).abs() < 1e-9);
            assert!((m.transpose() * m - DMat3::IDENTITY).to_cols_array().iter().all(|v| v.abs() < 1e-9));
        }
        let f = head.base_from_glasses(2.0).matrix3.z_axis;
        let (yaw, pitch) = angles_of(f);
        assert!((yaw - 2.0).abs() < 0.05 && (pitch + 0.6).abs() < 0.05, "{yaw} {pitch}");
    }
}
