//! The paper's identification protocol (§6.2.2) on generated scenes, through the shipped
//! pipeline: each scene's robot frame is estimated, masked and embedded as `gazepick run` does a
//! log's; each object is gazed at in turn by a simulated wearer, the dwell trigger fires on the
//! measured gaze, and the trigger is answered by [`gazepick_core::pipeline::answer_trigger`] from
//! glasses frames rendered on demand. Scored against the ground truth: top-1 among the objects on
//! the table with and without the masks, the paper's Table 4 pair metrics, and with `--localize`
//! the glasses' pose against the true one.
//!
//! The trial of an object is scored on the first trigger that fires during the wearer's dwell on
//! it; triggers on room points while walking are counted, not scored (the paper's intention
//! module is external and would not fire there).

pub mod report;
pub mod trial;
pub mod world;

use gazepick_core::matching::embed::Embedder;
use gazepick_core::pipeline::RunOptions;
use gazepick_sim::egocam::Egocam;
use gazepick_sim::scene::{scene_seed, World};
use gazepick_sim::spec::SceneSpec;
use gazepick_sim::wearer::{session_offset_deg, SceneRays};

pub use report::{
    best_threshold, median, pair_metrics, AlternativeOutcome, Candidate, IdentifyReport, LocalizeOutcome, Pair,
    PairMetrics, TrialCrops, TrialOutcome,
};
pub use trial::{gaze_trial, robot_side, RobotSide, ScoredTrial, TrialContext, TrialResult};
pub use world::{reprojection_px, FrameOptions};

use crate::Result;

/// Options of the protocol.
#[derive(Debug, Clone)]
pub struct IdentifyEvalOptions {
    /// The pipeline's options, as `gazepick run` takes them (robot stage, masks, trigger, crops,
    /// identification, localisation).
    pub run: RunOptions,
    /// Trials per object (each from another random standing point).
    pub trials_per_object: u32,
    /// Keep the crops of the first this many scored trials in the report (for inspection).
    pub keep_crops: usize,
    /// The glasses IMU's gravity error, standard deviation per axis, degrees (localisation only).
    pub gravity_noise_deg: f64,
    /// How the glasses frames are made.
    pub frames: FrameOptions,
    /// Sessions: each scene's trials are one wearer's picks, in a seeded random order, with one
    /// calibration offset ([`gazepick_sim::wearer::session_offset_deg`]) and the learned offset
    /// kept from pick to pick. Off: every trial is its own wearer (the offset learner starts over).
    pub session: bool,
}

impl Default for IdentifyEvalOptions {
    fn default() -> Self {
        Self {
            // The classical baseline masks the glasses crops' table (the CLI sets this per embedder).
            run: RunOptions { glasses_background: true, ..RunOptions::default() },
            trials_per_object: 1,
            keep_crops: 0,
            gravity_noise_deg: 0.5,
            frames: FrameOptions::default(),
            session: false,
        }
    }
}

/// The seeds of scenes `0..count` of a run from `seed` (scene `i` has `scene_seed(seed, i)`).
pub fn scene_seeds(seed: u64, count: usize) -> Vec<u64> {
    (0..count as u64).map(|i| scene_seed(seed, i)).collect()
}

/// Scenes `0..count` of a run from `seed` as (index, seed), or with `shard = (i, n)` those whose
/// index is `i` modulo `n` (as `generate --shard i/N` takes them): the shards of a run together
/// are its scenes, each once.
pub fn run_scenes(seed: u64, count: usize, shard: (usize, usize)) -> Vec<(usize, u64)> {
    let (i, n) = shard;
    (0..count).filter(|k| k % n.max(1) == i).map(|k| (k, scene_seed(seed, k as u64))).collect()
}

/// The stamp of scene `index` of a run, ns: the robot frame's and the trial's start, as
/// `gazepick generate` stamps its logs.
pub fn scene_stamp_ns(index: usize) -> i64 {
    1_000_000_000 * (index as i64 + 1)
}

/// The order a scene's objects are gazed at: by index, or in sessions a seeded shuffle
/// (`generate --wearer --picks` writes the same sessions).
pub fn pick_order(objects: usize, scene_seed: u64, session: bool) -> Vec<usize> {
    let mut order: Vec<usize> = (0..objects).collect();
    if session {
        let mut rng = gazepick_core::base::rng::SplitMix64::new(scene_seed ^ 0x0bde_5e55);
        for i in (1..order.len()).rev() {
            let j = (rng.next_u64() % (i as u64 + 1)) as usize;
            order.swap(i, j);
        }
    }
    order
}

/// Run the protocol on these scenes of `spec`, (index in the run, seed) ([`run_scenes`]; the
/// index stamps the scene as `generate` does and names it in the outcomes); `progress(done)`
/// after each scene.
pub fn identify_eval(
    world: &mut World,
    spec: &SceneSpec,
    pool: &[usize],
    scenes: &[(usize, u64)],
    embedder: &dyn Embedder,
    opts: &IdentifyEvalOptions,
    mut progress: impl FnMut(usize),
) -> Result<IdentifyReport> {
    let mut report = IdentifyReport { scenes: scenes.len(), ..Default::default() };
    let egocam = Egocam::new(spec.wearer.profile.camera());
    for (done, &(i, seed)) in scenes.iter().enumerate() {
        let t0 = std::time::Instant::now();
        let scene = world.generate(spec, pool, seed)?;
        let t1 = std::time::Instant::now();
        let stamp_ns = scene_stamp_ns(i);
        let mut robot = robot_side(&scene, embedder, opts, stamp_ns)?;
        let t2 = std::time::Instant::now();
        let rays = SceneRays::new(&scene.layout, &world.assets)?;
        let session_offset_deg = opts.session.then(|| session_offset_deg(&spec.wearer, seed));
        let ctx = TrialContext {
            scene: &scene,
            stamp_ns,
            rays: &rays,
            egocam: &egocam,
            wearer: &spec.wearer,
            session_offset_deg,
        };
        let mut pick = 0;
        for k in pick_order(scene.truth.objects.len(), seed, opts.session) {
            for j in 0..opts.trials_per_object {
                report.planned += 1;
                if !opts.session {
                    robot.main.reset_gaze_offset();
                }
                let keep = report.crops.len() < opts.keep_crops;
                let mut t = match gaze_trial(world, &ctx, &mut robot, k, j, opts, keep)? {
                    TrialResult::NotVisible => {
                        report.not_visible += 1;
                        continue;
                    }
                    TrialResult::NoTrigger { off_target } => {
                        report.no_trigger += 1;
                        report.off_target_triggers += off_target;
                        continue;
                    }
                    TrialResult::NoCrop { off_target } => {
                        report.no_crop += 1;
                        report.off_target_triggers += off_target;
                        continue;
                    }
                    TrialResult::Scored(t) => t,
                };
                report.off_target_triggers += t.off_target;
                t.outcome.scene_index = i;
                t.outcome.pick = pick;
                pick += 1;
                report.pairs.extend(t.pairs.into_iter().map(|p| Pair { scene_index: i, ..p }));
                if keep {
                    report.crops.push(TrialCrops {
                        outcome: report.outcomes.len(),
                        glasses: t.glasses,
                        robot: robot.crops.clone(),
                    });
                }
                report.outcomes.push(t.outcome);
            }
        }
        let t3 = std::time::Instant::now();
        report.seconds[0] += (t1 - t0).as_secs_f64();
        report.seconds[1] += (t2 - t1).as_secs_f64();
        report.seconds[2] += (t3 - t2).as_secs_f64();
        progress(done + 1);
    }
    Ok(report)
}
