//! The wearer's eyes through a trial: fixations in the room, the dwell on the target, saccades
//! between them, micro-saccades and drift, blinks; sampled at the glasses' gaze rate with the
//! calibration offset, per-fixation error and noise a real eye tracker shows, and the truth.
//!
//! Gaze directions are unit vectors in `base` (truth) or in the scene camera's optical frame
//! (measurements). Radians in code.

use gazepick_core::base::camera::CameraModel;
use gazepick_core::base::gaze::GazeSample;
use gazepick_core::base::rng::SplitMix64;
use glam::{DAffine3, DVec3};
use serde::Serialize;

use crate::render::ID_NONE;
use crate::wearer_head::{deflect, min_jerk, slerp, HeadPath, HeadPlan, DEG};
use crate::wearer_rays::SceneRays;
use crate::wearer_spec::WearerSpec;

/// What the eyes do during a stretch of the trial.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EyeEvent {
    /// A fixation (with drift and micro-saccades).
    Fixation,
    /// A saccade between fixations.
    Saccade,
}

/// One fixation or saccade of the plan.
#[derive(Debug, Clone, Serialize)]
pub struct EventTruth {
    /// Fixation or saccade.
    pub kind: EyeEvent,
    /// Start and end, ns (the end is the first sample after the event).
    pub interval_ns: [i64; 2],
    /// For fixations: the fixated point, `base`, m.
    pub point_m: Option<DVec3>,
    /// For fixations: the id under the un-offset gaze in the middle of the fixation (ray cast).
    pub id: u32,
    /// For fixations: whether this is the dwell on the target.
    pub dwell: bool,
}

/// Ground truth of one gaze sample.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct SampleTruth {
    /// The un-offset gaze direction, scene camera frame (unit).
    pub direction: [f64; 3],
    /// Its pixel in the scene camera (`None` outside the distortion model's field).
    pub pixel: Option<[f64; 2]>,
    /// The id the un-offset gaze ray hits first (parry ray cast; renderer ids).
    pub id: u32,
    /// Inside a blink (the measured sample is unreliable).
    pub blink: bool,
}

/// A fixation of the plan, before sampling (times in s since the trial start).
pub(crate) struct PlanFix {
    start: f64,
    end: f64,
    point: DVec3,
    dwell: bool,
    /// The tracker's error on this fixation (right, up), radians.
    error: [f64; 2],
    /// Micro-saccades: time, s, and the jump (right, up), radians.
    micro: Vec<(f64, [f64; 2])>,
}

/// What the eyes will do, before sampling.
pub(crate) struct EyePlan {
    /// Fixations in time order.
    pub fixes: Vec<PlanFix>,
    /// The dwell on the target, s.
    pub dwell_s: [f64; 2],
    /// The trial's length, s.
    pub duration_s: f64,
    /// Blinks, s.
    pub blinks_s: Vec<[f64; 2]>,
    /// The calibration offset (right, up), radians, constant over the recording.
    pub offset_rad: [f64; 2],
}

/// The sampled gaze stream, its truth, and the eye events it went through.
pub(crate) struct Gaze {
    pub samples: Vec<GazeSample>,
    pub truth: Vec<SampleTruth>,
    pub events: Vec<EventTruth>,
}

/// Saccade duration, s, of an eye movement of `amp_deg` (the main sequence).
fn main_sequence(amp_deg: f64) -> f64 {
    (0.021 + 0.0022 * amp_deg).min(0.25)
}

/// Median duration of a free-viewing fixation, s (the real Neon recording's: 0.245 s).
const FREE_FIXATION_S: f64 = 0.25;
/// Median amplitude of a free-viewing saccade, degrees (the real recording's: 8.2°).
const FREE_SACCADE_DEG: f64 = 5.0;

/// A log-normal draw with this median and log standard deviation.
fn log_normal(rng: &mut SplitMix64, median: f64, sigma: f64) -> f64 {
    median * libm::exp(sigma * rng.normal())
}

/// Fixations: free viewing in the room while looking away, the dwell on `target_point_m`, one after; with
/// micro-saccades. Places the head's turn back after the dwell. Blinks and the offset are drawn
/// later (see [`plan_blinks`]).
pub(crate) fn plan_fixations(
    plan: &mut HeadPlan,
    rays: &SceneRays,
    target_point_m: DVec3,
    spec: &WearerSpec,
    rng: &mut SplitMix64,
) -> EyePlan {
    let sd = spec.error_deg * DEG;
    let mut fixes: Vec<PlanFix> = Vec::new();
    let turn0 = plan.turn_start_s;
    let away_until = turn0 + 0.05;
    // Free viewing while looking away (fitted to the real Neon recording, `gazepick eval
    // wearer`): fixations of log-normal duration (median 0.25 s), saccades of log-normal
    // amplitude (median 7°) in random directions, the gaze kept within ±25° x ±15° of the head.
    let mut t = 0.0;
    let mut aim_deg = [rng.uniform(-15.0, 15.0), rng.uniform(-10.0, 8.0)];
    loop {
        let mut end = t + log_normal(rng, FREE_FIXATION_S, 0.55).clamp(0.1, 1.5);
        if end + 0.1 >= away_until {
            end = away_until.max(t + 0.05);
        }
        let mid = 0.5 * (t + end);
        let point = room_point(&plan.head, rays, mid, aim_deg[0] * DEG, aim_deg[1] * DEG);
        fixes.push(PlanFix {
            start: t,
            end,
            point,
            dwell: false,
            error: [sd * rng.normal(), sd * rng.normal()],
            micro: vec![],
        });
        if end >= away_until {
            break;
        }
        let amp_deg = log_normal(rng, FREE_SACCADE_DEG, 1.0).clamp(1.0, 30.0);
        let th = rng.uniform(0.0, std::f64::consts::TAU);
        let next = [
            (aim_deg[0] + amp_deg * libm::cos(th)).clamp(-25.0, 25.0),
            (aim_deg[1] + amp_deg * libm::sin(th)).clamp(-15.0, 12.0),
        ];
        let moved = ((next[0] - aim_deg[0]).powi(2) + (next[1] - aim_deg[1]).powi(2)).sqrt();
        aim_deg = next;
        t = end + main_sequence(moved);
    }
    // The shift to the target: the eyes land when the head is 45 % through its turn, at the
    // earliest after the main-sequence duration of the eye's share of the shift.
    let shift_start = away_until;
    let s60 = turn0 + 0.45 * plan.turn_s;
    let dwell_start = (shift_start + main_sequence(30.0)).max(s60);
    let dwell_end = dwell_start + plan.dwell_s;
    let back0 = dwell_end + 0.02;
    plan.head.turn_back_s = [back0, back0 + plan.turn_s];
    fixes.push(PlanFix {
        start: dwell_start,
        end: dwell_end,
        point: target_point_m,
        dwell: true,
        error: [sd * rng.normal(), sd * rng.normal()],
        micro: vec![],
    });
    let tail_start = dwell_end + main_sequence(25.0);
    let duration = (dwell_end + spec.tail_s).max(tail_start + 0.05);
    let point = room_point(&plan.head, rays, duration, rng.uniform(-10.0, 10.0) * DEG, rng.uniform(-8.0, 5.0) * DEG);
    fixes.push(PlanFix {
        start: tail_start,
        end: duration + 1.0,
        point,
        dwell: false,
        error: [sd * rng.normal(), sd * rng.normal()],
        micro: vec![],
    });
    // Micro-saccades: every 0.3-1 s inside fixations, 0.1-0.4°, correcting the drift.
    for f in &mut fixes {
        let mut tm = f.start + rng.uniform(0.2, 0.6);
        while tm < f.end - 0.05 {
            let a = rng.uniform(0.1, 0.4) * DEG;
            let th = rng.uniform(0.0, std::f64::consts::TAU);
            f.micro.push((tm, [a * libm::cos(th), a * libm::sin(th)]));
            tm += rng.uniform(0.3, 1.0);
        }
    }
    EyePlan {
        fixes,
        dwell_s: [dwell_start, dwell_end],
        duration_s: duration,
        blinks_s: Vec::new(),
        offset_rad: [0.0, 0.0],
    }
}

/// Blinks at `rate_hz` (Poisson, 0.1-0.3 s each, 0.2 s refractory), none near the dwell.
pub(crate) fn plan_blinks(duration_s: f64, dwell_s: [f64; 2], rate_hz: f64, rng: &mut SplitMix64) -> Vec<[f64; 2]> {
    let mut blinks = Vec::new();
    let mut tb = if rate_hz > 0.0 { -libm::log(rng.next_f64().max(1e-12)) / rate_hz } else { f64::INFINITY };
    while tb < duration_s {
        let len = rng.uniform(0.1, 0.3);
        if tb + len < dwell_s[0] - 0.05 || tb > dwell_s[1] + 0.05 {
            blinks.push([tb, (tb + len).min(duration_s)]);
        }
        tb += len + 0.2 - libm::log(rng.next_f64().max(1e-12)) / rate_hz;
    }
    blinks
}

/// Sample the plan at the spec's gaze rate from `start_ns`: the measured samples (offset, error,
/// noise; blinks much worse), the truth per sample, and the eye events.
pub(crate) fn sample_gaze(
    eyes: &EyePlan,
    head: &HeadPath,
    camera: &CameraModel,
    rays: &SceneRays,
    spec: &WearerSpec,
    start_ns: i64,
    rng: &mut SplitMix64,
) -> Gaze {
    let n = (eyes.duration_s * spec.gaze_hz).floor() as usize + 1;
    let dt = 1.0 / spec.gaze_hz;
    let noise = spec.noise_deg * DEG;
    let offset = eyes.offset_rad;
    let mut samples = Vec::with_capacity(n);
    let mut truth = Vec::with_capacity(n);
    // Per sample: the fixation index (`usize::MAX` outside one) and the event kind.
    let mut phases = Vec::with_capacity(n);
    let mut drift = [0.0f64; 2];
    let ns = |t: f64| start_ns + libm::round(t * 1e9) as i64;
    for i in 0..n {
        let t = i as f64 * dt;
        let pose = head.base_from_glasses(t);
        let eye = pose.translation;
        let fix = eyes.fixes.iter().position(|f| t >= f.start && t < f.end);
        let (kind, dir_base, error) = match fix.and_then(|j| eyes.fixes.get(j)) {
            Some(f) => {
                // Drift: a random walk pulled back by micro-saccades.
                drift[0] += 0.12 * DEG * dt.sqrt() * rng.normal();
                drift[1] += 0.12 * DEG * dt.sqrt() * rng.normal();
                for (tm, jump) in &f.micro {
                    if *tm >= t - dt && *tm < t {
                        drift = [jump[0] - 0.7 * drift[0], jump[1] - 0.7 * drift[1]];
                    }
                }
                (EyeEvent::Fixation, deflect(f.point - eye, drift[0], drift[1]), f.error)
            }
            None => {
                drift = [0.0, 0.0];
                between_fixations(&eyes.fixes, t, &pose)
            }
        };
        let blink = eyes.blinks_s.iter().any(|b| t >= b[0] && t < b[1]);
        let optical_from_base = pose.matrix3.transpose();
        let d_cam = (optical_from_base * dir_base).normalize_or_zero();
        let pixel = camera.project(d_cam).map(|p| [p.x, p.y]);
        let (hit, _) = rays.cast(eye, dir_base);
        truth.push(SampleTruth { direction: d_cam.to_array(), pixel, id: hit, blink });
        // Measurement: calibration offset + per-fixation error + noise (blinks: much worse).
        let (bx, by) =
            if blink { (6.0 * DEG * rng.normal(), 6.0 * DEG + 4.0 * DEG * rng.normal()) } else { (0.0, 0.0) };
        let mx = offset[0] + error[0] + noise * rng.normal() + bx;
        let my = offset[1] + error[1] + noise * rng.normal() + by;
        let (x_px, y_px) = match camera.project(camera_deflect(d_cam, mx, my)) {
            Some(p) => (p.x as f32, p.y as f32),
            None => (f32::NAN, f32::NAN),
        };
        samples.push(GazeSample { stamp_ns: ns(t), x_px, y_px, worn: true });
        phases.push(match fix {
            Some(j) => (j, EyeEvent::Fixation),
            None => (usize::MAX, kind),
        });
    }
    let events = eye_events(&phases, &eyes.fixes, &samples, &truth, ns(n as f64 * dt));
    Gaze { samples, truth, events }
}

/// The eye between fixations at `t`: a min-jerk saccade from the fixation that ended to the next
/// one (before the first or after the last: on it). Kind, direction (`base`) and tracker error.
fn between_fixations(fixes: &[PlanFix], t: f64, pose: &DAffine3) -> (EyeEvent, DVec3, [f64; 2]) {
    let eye = pose.translation;
    let prev = fixes.iter().rev().find(|f| f.end <= t);
    let next = fixes.iter().find(|f| f.start > t);
    match (prev, next) {
        (Some(a), Some(b)) => {
            let s = min_jerk((t - a.end) / (b.start - a.end).max(1e-3));
            let da = (a.point - eye).normalize_or_zero();
            let db = (b.point - eye).normalize_or_zero();
            let error = [a.error[0] + (b.error[0] - a.error[0]) * s, a.error[1] + (b.error[1] - a.error[1]) * s];
            (EyeEvent::Saccade, slerp(da, db, s), error)
        }
        (None, Some(b)) => (EyeEvent::Fixation, (b.point - eye).normalize_or_zero(), b.error),
        (Some(a), None) => (EyeEvent::Fixation, (a.point - eye).normalize_or_zero(), a.error),
        (None, None) => (EyeEvent::Fixation, pose.matrix3.z_axis, [0.0, 0.0]),
    }
}

/// The events of a sampled stream: one per run of equal `phases` (fixation index, kind), each
/// ending at the next one's first sample (the last at `end_ns`); a fixation's id is the truth id
/// in its middle.
fn eye_events(
    phases: &[(usize, EyeEvent)],
    fixes: &[PlanFix],
    samples: &[GazeSample],
    truth: &[SampleTruth],
    end_ns: i64,
) -> Vec<EventTruth> {
    let mut events: Vec<EventTruth> = Vec::new();
    let mut current: Option<(usize, EyeEvent)> = None;
    for (&(fix_idx, kind), sample) in phases.iter().zip(samples) {
        if current != Some((fix_idx, kind)) {
            if let Some(last) = events.last_mut() {
                last.interval_ns[1] = sample.stamp_ns;
            }
            let f = fixes.get(fix_idx);
            events.push(EventTruth {
                kind,
                interval_ns: [sample.stamp_ns, sample.stamp_ns],
                point_m: f.map(|f| f.point),
                id: ID_NONE,
                dwell: f.is_some_and(|f| f.dwell),
            });
            current = Some((fix_idx, kind));
        }
    }
    if let Some(last) = events.last_mut() {
        last.interval_ns[1] = end_ns;
    }
    for e in &mut events {
        if e.kind == EyeEvent::Fixation {
            let mid = (e.interval_ns[0] + e.interval_ns[1]) / 2;
            let i = samples.partition_point(|s| s.stamp_ns < mid).min(truth.len().saturating_sub(1));
            e.id = truth.get(i).map_or(ID_NONE, |s| s.id);
        }
    }
    events
}

/// The point the wearer looks at when glancing `(right, up)` radians off the head's axis at `t`
/// (the first surface hit, or 3 m out when the ray leaves the room).
fn room_point(head: &HeadPath, rays: &SceneRays, t: f64, right_rad: f64, up_rad: f64) -> DVec3 {
    let g = head.base_from_glasses(t);
    let dir = deflect(g.matrix3.z_axis, right_rad, up_rad);
    let (_, dist) = rays.cast(g.translation, dir);
    g.translation + dir * if dist.is_finite() { dist } else { 3.0 }
}

/// Rotate a camera-frame direction by small angles: `right` towards `+x`, `up` towards `-y`.
fn camera_deflect(d: DVec3, right_rad: f64, up_rad: f64) -> DVec3 {
    let n = DVec3::new(d.x / d.z.max(1e-9), d.y / d.z.max(1e-9), 1.0);
    let (ax, ay) = (libm::atan(n.x) + right_rad, libm::atan2(n.y, libm::sqrt(1.0 + n.x * n.x)) - up_rad);
    if d.z <= 0.0 {
        return d;
    }
    let x = libm::tan(ax);
    let y = libm::tan(ay) * libm::sqrt(1.0 + x * x);
    DVec3::new(x, y, 1.0).normalize_or_zero()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn camera_deflect_moves_by_the_angle() {
        let d = DVec3::new(0.1, -0.2, 1.0).normalize();
        let e = camera_deflect(d, 2.0 * DEG, 0.0);
        let ang = libm::acos(d.dot(e));
        assert!((ang - 2.0 * DEG).abs() < 0.2 * DEG, "{}", ang / DEG);
        let up = camera_deflect(DVec3::Z, 0.0, 3.0 * DEG);
        assert!(up.y < 0.0, "up is -y in the optical frame");
    }
}
