//! Latency of the two halves of identification on a generated occlusion200 scene, through the
//! shipped pipeline functions:
//!
//! - `robot/*`: one robot frame to embedded masked crops ([`robot_estimates`] +
//!   [`deliver_estimate`]: depth -> cloud -> estimate -> superquadric masks -> table colour model
//!   -> crops -> embeddings); ours against the paper's pipeline (hull extrusion fit, projection
//!   masks) in the same run.
//! - `trigger/*`: gaze trigger to answer with the robot embeddings cached ([`answer_trigger`]):
//!   decode the JPEG scene frames, crop around the gaze, mask the table, embed, identify; the
//!   trigger frame alone and the default frames.
//!
//! One core: `RAYON_NUM_THREADS=1 cargo bench -p gazepick-eval --bench bench_identify`.

use criterion::{criterion_group, criterion_main, Criterion};
use gazepick_core::base::camera::CameraModel;
use gazepick_core::base::image::BoxPx;
use gazepick_core::glasses::frames::{FramePart, SceneFrames};
use gazepick_core::io::log::rgb_from_compressed;
use gazepick_core::matching::embed::ColourTexture;
use gazepick_core::pipeline::{
    answer_trigger, deliver_estimate, robot_estimates, session, GlassesInput, RunOptions, TriggerOutcome,
};
use gazepick_core::robot::estimate::EstimateOptions;
use gazepick_core::robot::project::MaskOptions;
use gazepick_eval::identify::trial::dwell_trigger;
use gazepick_eval::identify::world::{glasses_tf, robot_frame};
use gazepick_sim::catalog::Catalog;
use gazepick_sim::egocam::{EgoOptions, Egocam, Shot};
use gazepick_sim::record::jpeg_rgb;
use gazepick_sim::scene::{scene_seed, World};
use gazepick_sim::spec::{SceneSpec, OCCLUSION200_SPEC};
use gazepick_sim::wearer::{plan_trial, SceneRays};

/// JPEG frames as in a log, decoded when asked for.
struct Jpegs {
    camera: CameraModel,
    stamps: Vec<i64>,
    jpegs: Vec<Vec<u8>>,
}

impl SceneFrames for Jpegs {
    fn camera(&self) -> &CameraModel {
        &self.camera
    }
    fn stamps_ns(&self) -> &[i64] {
        &self.stamps
    }
    fn frame(&mut self, stamp_ns: i64, _region: Option<BoxPx>) -> gazepick_core::Result<Option<FramePart>> {
        let Some(k) = self.stamps.iter().position(|&s| s == stamp_ns) else { return Ok(None) };
        Ok(Some(FramePart::whole(rgb_from_compressed(&self.jpegs[k], "jpeg")?)))
    }
}

fn bench_identify(c: &mut Criterion) {
    let spec = SceneSpec::parse(OCCLUSION200_SPEC, "occlusion200").expect("spec");
    let mut world = World::new(Catalog::builtin().expect("catalog")).expect("world");
    let pool = spec.pool_indices(&world.catalog, "occlusion200").expect("pool");
    let scene = world.generate(&spec, &pool, scene_seed(spec.seed, 0)).expect("scene");
    let frame = robot_frame(&scene, 1_000_000_000).expect("robot frame");
    let e = ColourTexture::default();
    let clock = || 0.0;
    let ours = RunOptions { glasses_background: true, ..RunOptions::default() };
    let paper = RunOptions { estimate: EstimateOptions::paper(), masks: MaskOptions::paper(), ..ours.clone() };
    let robot = |opts: &RunOptions| {
        let (mut recs, images, _) = robot_estimates(std::slice::from_ref(&frame), "bench", opts, &clock).expect("est");
        let mut s = session(&e, opts);
        deliver_estimate(&mut s, &mut recs[0], &images[0], &clock).expect("embed");
        s
    };

    let mut group = c.benchmark_group("robot");
    group.sample_size(20);
    group.bench_function("ours (free-space fit, depth-consistent masks)", |b| b.iter(|| robot(&ours)));
    group.bench_function("paper (hull extrusion fit, projection masks)", |b| b.iter(|| robot(&paper)));
    group.finish();

    // A trial at object 0, its trigger, and its scene frames rendered whole and JPEG-encoded as
    // in a log.
    let mut s = robot(&ours);
    let rays = SceneRays::new(&scene.layout, &world.assets).expect("rays");
    let trial = plan_trial(&scene.layout, &world.catalog, &rays, 0, &spec.wearer, 11, 1_000_000_000).expect("trial");
    let tf = glasses_tf(&trial, &trial.frame_stamps_ns);
    let (event, _) = dwell_trigger(&trial, &tf, &ours).expect("trigger");
    let event = event.expect("a trigger during the dwell");
    let egocam = Egocam::new(spec.wearer.profile.camera());
    let frames_for = |frames_before: usize, world: &mut World| {
        let opts = gazepick_core::glasses::crop::GlassesCropOptions { frames_before, ..ours.crops };
        let stamps = gazepick_core::glasses::crop::trigger_frames(&event, &trial.frame_stamps_ns, &opts);
        let jpegs = stamps
            .iter()
            .map(|&stamp| {
                let shot = Shot { layout: &scene.layout, trial: &trial, stamp_ns: stamp, region: None, noise_seed: 1 };
                let f = egocam.render(world, &shot, &EgoOptions::default()).expect("render");
                jpeg_rgb(f.width_px, f.height_px, &f.rgb, 90).expect("jpeg")
            })
            .collect();
        Jpegs { camera: egocam.camera, stamps, jpegs }
    };
    let mut one = frames_for(0, &mut world);
    let mut all = frames_for(ours.crops.frames_before, &mut world);
    let gravity_at = |_: i64| None;
    let mut answer = |frames: &mut Jpegs| {
        let mut input = GlassesInput { frames, gaze: &trial.samples, gravity_at: &gravity_at };
        let t = answer_trigger(&mut s, &mut input, event, &ours, &clock).expect("answer");
        assert!(matches!(t.outcome, TriggerOutcome::Answered(_)), "{:?}", t.outcome);
    };
    let mut group = c.benchmark_group("trigger");
    group.sample_size(20);
    group.bench_function("1 frame", |b| b.iter(|| answer(&mut one)));
    let n = all.stamps.len();
    group.bench_function(format!("{n} frames"), |b| b.iter(|| answer(&mut all)));
    group.finish();
}

criterion_group!(benches, bench_identify);
criterion_main!(benches);
