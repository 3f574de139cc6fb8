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
use glam::{DVec2, DVec3};
use serde::Serialize;

use crate::catalog::Catalog;
use crate::error::{Error, Result};
use crate::layout::{Layout, Placed, Table};
use crate::wearer_gaze::{plan_blinks, plan_fixations, sample_gaze};
use crate::wearer_head::{plan_head, Standing, DEG};

pub use crate::wearer_gaze::{EventTruth, EyeEvent, SampleTruth};
pub use crate::wearer_head::HeadPath;
pub use crate::wearer_rays::{room_boxes, SceneRays};
pub use crate::wearer_spec::{GlassesProfile, WearerSpec};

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

    /// The glasses frame nearest the middle of the dwell: its index in `frame_stamps_ns` and its
    /// stamp (`None` without frames). The frame the page shows, the preview strip draws and
    /// `generate --clean-renders` writes.
    pub fn dwell_middle_frame(&self) -> Option<(usize, i64)> {
        let mid = (self.dwell_ns[0] + self.dwell_ns[1]) / 2;
        self.frame_stamps_ns.iter().copied().enumerate().min_by_key(|&(_, s)| (s - mid).abs())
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

/// The object a scene's single trial looks at when none is named (`gazepick generate --wearer`
/// without `--target`, the page's wearer): drawn from the scene seed; `None` for no object.
pub fn drawn_target(scene_seed: u64, objects: usize) -> Option<usize> {
    (objects > 0).then(|| SplitMix64::new(scene_seed ^ 0x7472_6961_6c00_0000).below(objects))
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
///
/// The stages draw from one random stream in a fixed order (standing point, head, fixations,
/// blinks, offset and camera, samples), so a trial is a pure function of its seed.
pub fn plan_trial(
    layout: &Layout,
    catalog: &Catalog,
    rays: &SceneRays,
    target: usize,
    spec: &WearerSpec,
    seed: u64,
    start_ns: i64,
) -> Result<Trial> {
    plan_trial_with_offset(layout, catalog, rays, target, spec, seed, start_ns, None)
}

/// The calibration offset of a wearer's whole session (`[right, up]` degrees), drawn as a
/// trial draws its own ([`WearerSpec::calibration_offset_deg`] magnitude, random direction).
pub fn session_offset_deg(spec: &WearerSpec, session_seed: u64) -> [f64; 2] {
    let mut rng = SplitMix64::new(session_seed ^ 0x5e55_1011);
    let mag = rng.uniform(spec.calibration_offset_deg[0], spec.calibration_offset_deg[1]);
    let dir = rng.uniform(0.0, std::f64::consts::TAU);
    [mag * libm::cos(dir), mag * libm::sin(dir)]
}

/// [`plan_trial`] with the calibration offset given (`[right, up]` degrees: one wearer's whole
/// session, [`session_offset_deg`]) instead of drawn; every other draw is the trial's own, so a
/// pick of a session is the single-pick trial of the same seed but for its offset.
#[allow(clippy::too_many_arguments)]
pub fn plan_trial_with_offset(
    layout: &Layout,
    catalog: &Catalog,
    rays: &SceneRays,
    target: usize,
    spec: &WearerSpec,
    seed: u64,
    start_ns: i64,
    offset_deg: Option<[f64; 2]>,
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
    let standing = find_standing_point(table, placed, target, DVec3::from(def.size_m), rays, spec, &mut rng)?;
    let mut head_plan = plan_head(table, &standing, spec, &mut rng);
    let mut eyes = plan_fixations(&mut head_plan, rays, standing.target_point_m, spec, &mut rng);
    eyes.blinks_s = plan_blinks(eyes.duration_s, eyes.dwell_s, spec.blink_rate_hz, &mut rng);

    let offset_mag = rng.uniform(spec.calibration_offset_deg[0], spec.calibration_offset_deg[1]) * DEG;
    let offset_dir = rng.uniform(0.0, std::f64::consts::TAU);
    eyes.offset_rad = match offset_deg {
        Some([right, up]) => [right * DEG, up * DEG],
        None => [offset_mag * libm::cos(offset_dir), offset_mag * libm::sin(offset_dir)],
    };
    let wb = [
        rng.uniform(spec.white_balance[0], spec.white_balance[1]),
        1.0,
        rng.uniform(spec.white_balance[0], spec.white_balance[1]),
    ];
    let exposure_wobble = [rng.uniform(0.02, 0.08), rng.uniform(1.5, 4.0), rng.uniform(0.0, std::f64::consts::TAU)];

    let head = head_plan.head;
    let gaze = sample_gaze(&eyes, &head, &camera, rays, spec, start_ns, &mut rng);
    let ns = |t: f64| start_ns + libm::round(t * 1e9) as i64;
    let [dwell_start, dwell_end] = eyes.dwell_s;
    let dwell_ns = gaze.events.iter().find(|e| e.dwell).map_or([ns(dwell_start), ns(dwell_end)], |e| e.interval_ns);
    let frames = (eyes.duration_s * spec.fps).floor() as usize + 1;
    let frame_stamps_ns = (0..frames).map(|j| ns(j as f64 / spec.fps)).collect();
    Ok(Trial {
        profile: spec.profile,
        camera,
        seed,
        start_ns,
        duration_s: eyes.duration_s,
        target,
        target_name: placed.name.clone(),
        target_point_m: standing.target_point_m,
        azimuth_deg: standing.az_rad / DEG,
        positions_tried: spec.max_positions,
        dwell_ns,
        head,
        calibration_offset_deg: [eyes.offset_rad[0] / DEG, eyes.offset_rad[1] / DEG],
        white_balance: wb,
        events: gaze.events,
        blinks_ns: eyes.blinks_s.iter().map(|b| [ns(b[0]), ns(b[1])]).collect(),
        samples: gaze.samples,
        truth: gaze.truth,
        frame_stamps_ns,
        exposure_s: spec.exposure_ms * 1e-3,
        readout_s: spec.readout_ms * 1e-3,
        exposure_wobble,
    })
}

/// The standing point and the fixated point: the first drawn standing point (at the table side,
/// clear of the robot) from which a ray to some point of the target reaches the target first.
fn find_standing_point(
    table: &Table,
    placed: &Placed,
    target: usize,
    half_m: DVec3,
    rays: &SceneRays,
    spec: &WearerSpec,
    rng: &mut SplitMix64,
) -> Result<Standing> {
    let id = target as u32 + 1;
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
                rng.uniform(-0.35, 0.35) * half_m.x,
                rng.uniform(-0.35, 0.35) * half_m.y,
                rng.uniform(-0.3, 0.5) * half_m.z,
            );
            let aim = placed.position_m + placed.rotation * local;
            let (hit, dist) = rays.cast(eye, aim - eye);
            if hit == id {
                let point = eye + (aim - eye).normalize_or_zero() * dist;
                return Ok(Standing { az_rad: az, stand_m: stand, eye_m: eye, target_point_m: point });
            }
        }
    }
    if reachable == 0 {
        return Err(Error::ImpossibleSpec {
            spec: "wearer".into(),
            reason: format!(
                "no standing point in wearer.azimuth_deg {:?} at stand_off_m {:?} keeps {} m from the robot",
                spec.azimuth_deg, spec.stand_off_m, spec.robot_clearance_m
            ),
        });
    }
    Err(Error::TargetNotVisible { object: placed.name.clone(), target, tried: spec.max_positions })
}
