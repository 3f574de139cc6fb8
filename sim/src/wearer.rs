//! The wearer of the eye-tracking glasses: where they stand, how their head moves and where they
//! look, with ground truth.
//!
//! A trial follows the paper's §3 protocol: the wearer walks along the table looking away from the
//! objects (fixating points in the room), stops, turns head and eyes to a chosen target and dwells
//! on it for 0.5-2 s, then looks away again. Everything is a deterministic function of the trial
//! seed (SplitMix64 + `libm`), so a trial can be re-evaluated at any time stamp: the renderer asks
//! for head poses inside each frame's exposure (motion blur, rolling shutter), the gaze stream is
//! sampled at 120 or 200 Hz.
//!
//! Frames: the robot `base` (x forward, y left, z up). The glasses' scene camera pose is
//! `base_from_glasses`, an optical frame (x right, y down, z forward). Gaze directions are unit
//! vectors in `base` (truth) or in the scene camera frame (measurements). Angles in degrees only
//! in specs, radians in code.

use gazepick_core::base::camera::CameraModel;
use gazepick_core::base::gaze::GazeSample;
use gazepick_core::base::rng::SplitMix64;
use glam::{DAffine3, DMat3, DVec2, DVec3, Vec3};
use parry3d::math::Pose;
use parry3d::query::{Ray, RayCast};
use parry3d::shape::{Cuboid, TriMesh};
use serde::Serialize;

use crate::catalog::Catalog;
use crate::error::{Error, Result};
use crate::layout::{Layout, ObjectAssets};
use crate::render::{ID_NONE, ID_ROOM, ID_TABLE};

const DEG: f64 = std::f64::consts::PI / 180.0;

pub use crate::wearer_spec::{GlassesProfile, WearerSpec};

/// Ray casting against the scene as the renderer draws it: the objects' render meshes (parry3d
/// triangle meshes), the table top and legs, floor and walls. Ids as in the renderer's id image.
#[derive(Debug)]
pub struct SceneRays {
    shapes: Vec<(u32, Pose, Shape)>,
}

#[derive(Debug)]
enum Shape {
    Mesh(Box<TriMesh>),
    Cuboid(Cuboid),
}

impl SceneRays {
    /// The scene of `layout` (object `k` gets id `k + 1`).
    pub fn new(layout: &Layout, assets: &[ObjectAssets]) -> Result<Self> {
        let mut shapes = Vec::new();
        for (k, p) in layout.objects.iter().enumerate() {
            let Some(a) = assets.get(p.catalog_index) else { continue };
            let vertices: Vec<Vec3> = a.mesh.vertices.iter().map(|v| Vec3::from(v.position)).collect();
            let indices: Vec<[u32; 3]> = a.mesh.indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
            let mesh = TriMesh::new(vertices, indices)
                .map_err(|e| Error::Gpu(format!("ray-cast mesh of {}: {e:?}", p.name)))?;
            let pose = Pose::from_parts(p.position_m.as_vec3(), p.rotation.as_quat());
            shapes.push((k as u32 + 1, pose, Shape::Mesh(Box::new(mesh))));
        }
        let boxed = |id: u32, center: DVec3, half: DVec3| {
            (id, Pose::from_parts(center.as_vec3(), glam::Quat::IDENTITY), Shape::Cuboid(Cuboid::new(half.as_vec3())))
        };
        let t = &layout.table;
        let (c, hf, h) = (t.center_m, t.half_m, t.height_m);
        shapes.push(boxed(ID_TABLE, c.extend(h - 0.015), hf.extend(0.015)));
        for (sx, sy) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            let leg = c + (hf - 0.05) * DVec2::new(sx, sy);
            shapes.push(boxed(ID_TABLE, leg.extend(0.5 * (h - 0.03)), DVec3::new(0.02, 0.02, 0.5 * (h - 0.03))));
        }
        for (center, half) in room_boxes(layout) {
            shapes.push(boxed(ID_ROOM, center, half));
        }
        Ok(Self { shapes })
    }

    /// The first surface hit from `origin` along `dir` (`base` frame, m): its id and distance.
    /// `(ID_NONE, inf)` when nothing is hit or `dir` is zero or not finite.
    pub fn cast(&self, origin: DVec3, dir: DVec3) -> (u32, f64) {
        let Some(dir) = dir.try_normalize() else { return (ID_NONE, f64::INFINITY) };
        let ray = Ray::new(origin.as_vec3(), dir.as_vec3());
        let mut best = (ID_NONE, f64::INFINITY);
        for (id, pose, shape) in &self.shapes {
            let hit = match shape {
                Shape::Mesh(m) => m.cast_ray(pose, &ray, 100.0, false),
                Shape::Cuboid(c) => c.cast_ray(pose, &ray, 100.0, false),
            };
            if let Some(t) = hit {
                let t = f64::from(t);
                if t < best.1 {
                    best = (*id, t);
                }
            }
        }
        best
    }
}

/// Floor and walls (centre, half extents), the same boxes the renderer draws.
pub fn room_boxes(layout: &Layout) -> [(DVec3, DVec3); 4] {
    let t = &layout.table;
    let (c, hf) = (t.center_m, t.half_m);
    [
        (DVec3::new(1.5, 0.0, -0.01), DVec3::new(4.0, 4.0, 0.01)),
        (DVec3::new(c.x + hf.x + 1.2, 0.0, 1.4), DVec3::new(0.01, 4.0, 1.4)),
        (DVec3::new(1.5, 2.6, 1.4), DVec3::new(4.0, 0.01, 1.4)),
        (DVec3::new(1.5, -2.6, 1.4), DVec3::new(4.0, 0.01, 1.4)),
    ]
}

/// Minimum-jerk profile: 0 at `s <= 0`, 1 at `s >= 1`, zero velocity and acceleration at both ends.
fn min_jerk(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (10.0 + s * (-15.0 + 6.0 * s))
}

/// A unit direction from azimuth (about `z`, from `+x`) and elevation (up positive), radians.
fn dir_from(yaw: f64, pitch: f64) -> DVec3 {
    DVec3::new(libm::cos(pitch) * libm::cos(yaw), libm::cos(pitch) * libm::sin(yaw), libm::sin(pitch))
}

/// Azimuth and elevation of a direction, radians.
fn angles_of(d: DVec3) -> (f64, f64) {
    (libm::atan2(d.y, d.x), libm::atan2(d.z, libm::sqrt(d.x * d.x + d.y * d.y)))
}

/// Wrap an angle to `(-pi, pi]`.
fn wrap(a: f64) -> f64 {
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
fn deflect(d: DVec3, right_rad: f64, up_rad: f64) -> DVec3 {
    let (yaw, pitch) = angles_of(d);
    dir_from(yaw - right_rad, pitch + up_rad)
}

/// A sum of sinusoids: `(amplitude, frequency Hz, phase)`.
#[derive(Debug, Clone, Serialize)]
struct Wobble(Vec<[f64; 3]>);

impl Wobble {
    fn draw(rng: &mut SplitMix64, amplitude: f64, freqs: &[f64]) -> Self {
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

/// One complete trial: the wearer's path, the gaze stream and the truth.
#[derive(Debug, Clone, Serialize)]
pub struct Trial {
    /// Glasses profile.
    pub profile: GlassesProfile,
    /// The scene camera.
    #[serde(skip)]
    pub camera: CameraModel,
    /// Trial seed.
    pub seed: u64,
    /// Time stamp of `t = 0`, ns.
    pub start_ns: i64,
    /// Length, s.
    pub duration_s: f64,
    /// Index of the target in the layout's objects (instance id `target + 1`).
    pub target: usize,
    /// The target's catalog name.
    pub target_name: String,
    /// Point on the target the wearer fixates, `base`, m.
    pub target_point_m: DVec3,
    /// Azimuth of the standing point about the table centre, degrees.
    pub azimuth_deg: f64,
    /// Standing points tried before one saw the target.
    pub positions_tried: u32,
    /// The dwell (the target fixation), ns.
    pub dwell_ns: [i64; 2],
    /// The head path.
    pub head: HeadPath,
    /// Calibration offset (right, up), degrees, constant over the recording.
    pub calibration_offset_deg: [f64; 2],
    /// White balance gains (r, g, b).
    pub white_balance: [f64; 3],
    /// Eye events in time order.
    pub events: Vec<EventTruth>,
    /// Blinks, ns.
    pub blinks_ns: Vec<[i64; 2]>,
    /// Measured gaze samples (with offset, error and noise), scene camera pixels.
    #[serde(skip)]
    pub samples: Vec<GazeSample>,
    /// Truth per sample.
    pub truth: Vec<SampleTruth>,
    /// Scene camera frame stamps (middle of the centre row's exposure), ns.
    pub frame_stamps_ns: Vec<i64>,
    /// Exposure time and readout, s (copied from the spec for the renderer).
    pub exposure_s: f64,
    /// Rolling-shutter readout, s.
    pub readout_s: f64,
    /// Exposure gain drift: `(amplitude, period s, phase)`.
    pub exposure_wobble: [f64; 3],
}

impl Trial {
    /// Time in seconds since the trial start of stamp `ns`.
    pub fn t_of(&self, ns: i64) -> f64 {
        (ns - self.start_ns) as f64 * 1e-9
    }

    /// Stamp of `t` s.
    pub fn ns_of(&self, t: f64) -> i64 {
        self.start_ns + libm::round(t * 1e9) as i64
    }

    /// Exposure gain at `t` s (slow auto-exposure drift).
    pub fn exposure_gain(&self, t: f64) -> f64 {
        let [a, period, phase] = self.exposure_wobble;
        1.0 + a * libm::sin(std::f64::consts::TAU * t / period + phase)
    }

    /// The target's instance id in the renderer's id image.
    pub fn target_id(&self) -> u32 {
        self.target as u32 + 1
    }

    /// Index of the gaze sample nearest `ns` (`None` without samples).
    pub fn sample_at(&self, ns: i64) -> Option<usize> {
        let i = self.samples.partition_point(|s| s.stamp_ns < ns);
        [i.checked_sub(1), Some(i)]
            .into_iter()
            .flatten()
            .filter(|&j| j < self.samples.len())
            .min_by_key(|&j| self.samples.get(j).map_or(i64::MAX, |s| (s.stamp_ns - ns).abs()))
    }
}

/// A fixation of the plan, before sampling.
struct PlanFix {
    start: f64,
    end: f64,
    point: DVec3,
    dwell: bool,
    error: [f64; 2],
    micro: Vec<(f64, [f64; 2])>,
}

/// The seed of trial `trial` at the object with renderer id `object_id` in the scene seeded
/// `scene_seed`: the evaluation's trials and `generate --wearer` logs use the same one, so a log
/// replays an evaluation trial.
pub fn trial_seed(scene_seed: u64, object_id: u32, trial: u32) -> u64 {
    gazepick_core::base::rng::SplitMix64::new(
        scene_seed ^ (u64::from(object_id) << 32) ^ (u64::from(trial) << 48) ^ 0x1d,
    )
    .next_u64()
}

/// The sensor-noise seed of frame `frame_index` (its index in [`Trial::frame_stamps_ns`]) of the
/// trial seeded `trial_seed`.
pub fn frame_noise_seed(trial_seed: u64, frame_index: usize) -> u64 {
    trial_seed ^ frame_index as u64
}

/// Plan trial `seed` on `layout`: the wearer looks at object `target`. Fails with
/// [`Error::TargetNotVisible`] when no standing point tried shows the target, and with
/// [`Error::ImpossibleSpec`] when the geometry rules out every standing point.
pub fn plan_trial(
    layout: &Layout,
    catalog: &Catalog,
    rays: &SceneRays,
    target: usize,
    spec: &WearerSpec,
    seed: u64,
    start_ns: i64,
) -> Result<Trial> {
    let placed = layout.objects.get(target).ok_or_else(|| Error::ImpossibleSpec {
        spec: "wearer".into(),
        reason: format!("target object {target} but the scene holds {} objects", layout.objects.len()),
    })?;
    let def = catalog.objects.get(placed.catalog_index).ok_or_else(|| Error::ImpossibleSpec {
        spec: "wearer".into(),
        reason: format!("catalog index {} out of range", placed.catalog_index),
    })?;
    let table = &layout.table;
    if spec.head_height_m[1] < table.height_m + 0.1 {
        return Err(Error::ImpossibleSpec {
            spec: "wearer".into(),
            reason: format!(
                "wearer.head_height_m {:?} keeps the eyes below the table top at {:.2} m (+0.1 m)",
                spec.head_height_m, table.height_m
            ),
        });
    }
    let camera = spec.profile.camera();
    let mut rng = SplitMix64::new(seed);
    let id = target as u32 + 1;
    let half = DVec3::from(def.size_m);

    // Standing point and fixated point: the first drawn standing point from which a ray to some
    // point of the target reaches the target first.
    let mut found = None;
    let mut reachable = 0;
    for _ in 0..spec.max_positions {
        let az = rng.uniform(spec.azimuth_deg[0], spec.azimuth_deg[1]) * DEG;
        let off = rng.uniform(spec.stand_off_m[0], spec.stand_off_m[1]);
        let height = rng.uniform(spec.head_height_m[0], spec.head_height_m[1]);
        let u = DVec2::new(libm::cos(az), libm::sin(az));
        let s = (table.half_m.x / u.x.abs().max(1e-9)).min(table.half_m.y / u.y.abs().max(1e-9));
        let edge = table.center_m + u * s;
        let normal = if (edge.x - table.center_m.x).abs() >= table.half_m.x - 1e-9 {
            DVec2::new(u.x.signum(), 0.0)
        } else {
            DVec2::new(0.0, u.y.signum())
        };
        let stand = edge + normal * off;
        if stand.length() < spec.robot_clearance_m {
            continue;
        }
        reachable += 1;
        let eye = stand.extend(height);
        for _ in 0..6 {
            let local = DVec3::new(
                rng.uniform(-0.35, 0.35) * half.x,
                rng.uniform(-0.35, 0.35) * half.y,
                rng.uniform(-0.3, 0.5) * half.z,
            );
            let aim = placed.position_m + placed.rotation * local;
            let (hit, dist) = rays.cast(eye, aim - eye);
            if hit == id {
                let point = eye + (aim - eye).normalize_or_zero() * dist;
                found = Some((az, stand, eye, point));
                break;
            }
        }
        if found.is_some() {
            break;
        }
    }
    let positions_tried = spec.max_positions;
    let Some((az, stand, eye_stand, target_point)) = found else {
        if reachable == 0 {
            return Err(Error::ImpossibleSpec {
                spec: "wearer".into(),
                reason: format!(
                    "no standing point in wearer.azimuth_deg {:?} at stand_off_m {:?} keeps {} m from the robot",
                    spec.azimuth_deg, spec.stand_off_m, spec.robot_clearance_m
                ),
            });
        }
        return Err(Error::TargetNotVisible { object: placed.name.clone(), target, tried: spec.max_positions });
    };

    // Walk: along the table side, ending at the standing point.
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
    let start_m = start.extend(eye_stand.z);

    // Head aims: away (towards the walking direction or the room, far from the objects), then at
    // the target with an offset the eyes make up.
    let to_target = target_point - eye_stand;
    let (ty, tp) = angles_of(to_target);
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
        yaw_wobble: Wobble::draw(&mut rng, 0.6 * DEG, &[0.23, 0.61, 1.3]),
        pitch_wobble: Wobble::draw(&mut rng, 0.4 * DEG, &[0.31, 0.77, 1.7]),
        roll_wobble: Wobble::draw(&mut rng, 0.7 * DEG, &[0.17, 0.53]),
        sway: Wobble::draw(&mut rng, 0.003, &[0.21, 0.43]),
    };

    // Fixations: 1-3 in the room while looking away, the dwell on the target, one after.
    let main_sequence = |amp_deg: f64| (0.021 + 0.0022 * amp_deg).min(0.25);
    let sd = spec.error_deg * DEG;
    let mut fixes: Vec<PlanFix> = Vec::new();
    let n_away = 1 + rng.below(3);
    let mut t = 0.0;
    let away_until = turn0 + 0.05;
    for k in 0..n_away {
        let end = if k + 1 == n_away { away_until } else { t + (away_until - t) * rng.uniform(0.3, 0.6) };
        let mid = 0.5 * (t + end);
        let point = room_point(&head, rays, mid, rng.uniform(-15.0, 15.0) * DEG, rng.uniform(-10.0, 8.0) * DEG);
        fixes.push(PlanFix {
            start: t,
            end,
            point,
            dwell: false,
            error: [sd * rng.normal(), sd * rng.normal()],
            micro: vec![],
        });
        t = end + main_sequence(rng.uniform(8.0, 20.0));
    }
    // The shift to the target: the eyes land when the head is 45 % through its turn, at the
    // earliest after the main-sequence duration of the eye's share of the shift.
    let shift_start = away_until;
    let s60 = turn0 + 0.45 * turn_dur;
    let dwell_start = (shift_start + main_sequence(30.0)).max(s60);
    let dwell_end = dwell_start + dwell;
    let back0 = dwell_end + 0.02;
    let head = HeadPath { turn_back_s: [back0, back0 + turn_dur], ..head };
    fixes.push(PlanFix {
        start: dwell_start,
        end: dwell_end,
        point: target_point,
        dwell: true,
        error: [sd * rng.normal(), sd * rng.normal()],
        micro: vec![],
    });
    let tail_start = dwell_end + main_sequence(25.0);
    let duration = (dwell_end + spec.tail_s).max(tail_start + 0.05);
    {
        let point = room_point(&head, rays, duration, rng.uniform(-10.0, 10.0) * DEG, rng.uniform(-8.0, 5.0) * DEG);
        fixes.push(PlanFix {
            start: tail_start,
            end: duration + 1.0,
            point,
            dwell: false,
            error: [sd * rng.normal(), sd * rng.normal()],
            micro: vec![],
        });
    }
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

    // Blinks, outside the dwell.
    let mut blinks = Vec::new();
    let mut tb = if spec.blink_rate_hz > 0.0 {
        -libm::log(rng.next_f64().max(1e-12)) / spec.blink_rate_hz
    } else {
        f64::INFINITY
    };
    while tb < duration {
        let len = rng.uniform(0.1, 0.3);
        if tb + len < dwell_start - 0.05 || tb > dwell_end + 0.05 {
            blinks.push([tb, (tb + len).min(duration)]);
        }
        tb += len + 0.2 - libm::log(rng.next_f64().max(1e-12)) / spec.blink_rate_hz;
    }

    let offset_mag = rng.uniform(spec.calibration_offset_deg[0], spec.calibration_offset_deg[1]) * DEG;
    let offset_dir = rng.uniform(0.0, std::f64::consts::TAU);
    let offset = [offset_mag * libm::cos(offset_dir), offset_mag * libm::sin(offset_dir)];
    let wb = [
        rng.uniform(spec.white_balance[0], spec.white_balance[1]),
        1.0,
        rng.uniform(spec.white_balance[0], spec.white_balance[1]),
    ];
    let exposure_wobble = [rng.uniform(0.02, 0.08), rng.uniform(1.5, 4.0), rng.uniform(0.0, std::f64::consts::TAU)];

    // Sampling.
    let n = (duration * spec.gaze_hz).floor() as usize + 1;
    let dt = 1.0 / spec.gaze_hz;
    let noise = spec.noise_deg * DEG;
    let mut samples = Vec::with_capacity(n);
    let mut truth = Vec::with_capacity(n);
    let mut drift = [0.0f64; 2];
    let mut events: Vec<EventTruth> = Vec::new();
    let ns = |t: f64| start_ns + libm::round(t * 1e9) as i64;
    let mut current: Option<(EyeEvent, usize)> = None;
    for i in 0..n {
        let t = i as f64 * dt;
        let pose = head.base_from_glasses(t);
        let eye = pose.translation;
        let fix = fixes.iter().position(|f| t >= f.start && t < f.end);
        let (kind, dir_base, error) = match fix {
            Some(j) => {
                let f = &fixes[j];
                // Drift: a random walk pulled back by micro-saccades.
                drift[0] += 0.12 * DEG * dt.sqrt() * rng.normal();
                drift[1] += 0.12 * DEG * dt.sqrt() * rng.normal();
                for (tm, jump) in &f.micro {
                    if *tm >= t - dt && *tm < t {
                        drift = [jump[0] - 0.7 * drift[0], jump[1] - 0.7 * drift[1]];
                    }
                }
                let d = deflect(f.point - eye, drift[0], drift[1]);
                (EyeEvent::Fixation, d, f.error)
            }
            None => {
                drift = [0.0, 0.0];
                // A saccade: between the fixation that ended and the next one.
                let prev = fixes.iter().rev().find(|f| f.end <= t);
                let next = fixes.iter().find(|f| f.start > t);
                match (prev, next) {
                    (Some(a), Some(b)) => {
                        let s = min_jerk((t - a.end) / (b.start - a.end).max(1e-3));
                        let da = (a.point - eye).normalize_or_zero();
                        let db = (b.point - eye).normalize_or_zero();
                        let d = slerp(da, db, s);
                        (
                            EyeEvent::Saccade,
                            d,
                            [a.error[0] + (b.error[0] - a.error[0]) * s, a.error[1] + (b.error[1] - a.error[1]) * s],
                        )
                    }
                    (None, Some(b)) => (EyeEvent::Fixation, (b.point - eye).normalize_or_zero(), b.error),
                    (Some(a), None) => (EyeEvent::Fixation, (a.point - eye).normalize_or_zero(), a.error),
                    (None, None) => (EyeEvent::Fixation, pose.matrix3.z_axis, [0.0, 0.0]),
                }
            }
        };
        let blink = blinks.iter().any(|b| t >= b[0] && t < b[1]);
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
        let measured = camera_deflect(d_cam, mx, my);
        let (x_px, y_px) = match camera.project(measured) {
            Some(p) => (p.x as f32, p.y as f32),
            None => (f32::NAN, f32::NAN),
        };
        samples.push(GazeSample { stamp_ns: ns(t), x_px, y_px, worn: true });
        // Events.
        let (fix_idx, kind) = match (fix, kind) {
            (Some(j), _) => (j, EyeEvent::Fixation),
            (None, k) => (usize::MAX, k),
        };
        let changed = match current {
            Some((k, j)) => k != kind || j != fix_idx,
            None => true,
        };
        if changed {
            if let Some(last) = events.last_mut() {
                last.interval_ns[1] = ns(t);
            }
            let f = fixes.get(fix_idx);
            events.push(EventTruth {
                kind,
                interval_ns: [ns(t), ns(t)],
                point_m: f.map(|f| f.point),
                id: ID_NONE,
                dwell: f.is_some_and(|f| f.dwell),
            });
            current = Some((kind, fix_idx));
        }
    }
    if let Some(last) = events.last_mut() {
        last.interval_ns[1] = ns(n as f64 * dt);
    }
    // Fixation ids: the ray cast in the middle of each fixation.
    for e in &mut events {
        if e.kind == EyeEvent::Fixation {
            let mid = (e.interval_ns[0] + e.interval_ns[1]) / 2;
            let i = samples.partition_point(|s| s.stamp_ns < mid).min(truth.len().saturating_sub(1));
            e.id = truth.get(i).map_or(ID_NONE, |s| s.id);
        }
    }
    let dwell_ns = events.iter().find(|e| e.dwell).map_or([ns(dwell_start), ns(dwell_end)], |e| e.interval_ns);
    let frames = (duration * spec.fps).floor() as usize + 1;
    let frame_stamps_ns = (0..frames).map(|j| ns(j as f64 / spec.fps)).collect();
    Ok(Trial {
        profile: spec.profile,
        camera,
        seed,
        start_ns,
        duration_s: duration,
        target,
        target_name: placed.name.clone(),
        target_point_m: target_point,
        azimuth_deg: az / DEG,
        positions_tried,
        dwell_ns,
        head,
        calibration_offset_deg: [offset[0] / DEG, offset[1] / DEG],
        white_balance: wb,
        events,
        blinks_ns: blinks.iter().map(|b| [ns(b[0]), ns(b[1])]).collect(),
        samples,
        truth,
        frame_stamps_ns,
        exposure_s: spec.exposure_ms * 1e-3,
        readout_s: spec.readout_ms * 1e-3,
        exposure_wobble,
    })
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

/// Spherical interpolation of unit vectors.
fn slerp(a: DVec3, b: DVec3, s: f64) -> DVec3 {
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
    fn camera_deflect_moves_by_the_angle() {
        let d = DVec3::new(0.1, -0.2, 1.0).normalize();
        let e = camera_deflect(d, 2.0 * DEG, 0.0);
        let ang = libm::acos(d.dot(e));
        assert!((ang - 2.0 * DEG).abs() < 0.2 * DEG, "{}", ang / DEG);
        let up = camera_deflect(DVec3::Z, 0.0, 3.0 * DEG);
        assert!(up.y < 0.0, "up is -y in the optical frame");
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
