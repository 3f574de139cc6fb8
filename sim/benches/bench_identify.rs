//! Latency of the two halves of identification on a generated occlusion200 scene:
//!
//! - `robot/*`: depth to masked crops and their embeddings (what runs once per robot frame):
//!   depth -> cloud -> estimate -> superquadric masks -> table colour model -> crops -> embeddings;
//!   ours against the paper's pipeline (hull extrusion fit, projection masks) in the same run.
//! - `trigger/*`: gaze trigger to answer (what runs per trigger, robot embeddings cached): decode
//!   the JPEG scene frames, crop around the gaze, mask the table, embed, identify; 1 and 3 frames.
//!
//! One core: `RAYON_NUM_THREADS=1 cargo bench -p gazepick-sim --bench bench_identify`.

use criterion::{criterion_group, criterion_main, Criterion};
use gazepick_core::cloud::{cloud_from_depth, DepthData, DepthImage};
use gazepick_core::embed::{ColourTexture, CropView, Embedder, Embedding};
use gazepick_core::estimate::{estimate_scene, EstimateOptions};
use gazepick_core::identify::{identify, IdentifyOptions};
use gazepick_core::log::rgb_from_compressed;
use gazepick_core::project::{
    depth_in_same_camera, estimate_masks, robot_crops, table_colour_model, MaskOptions, RgbImage,
};
use gazepick_core::session::MIN_FOREGROUND;
use gazepick_core::trigger::{gaze_at_frame, glasses_crop, trigger_frames, GlassesCropOptions};
use gazepick_sim::catalog::Catalog;
use gazepick_sim::egocam::{EgoOptions, Egocam, Shot};
use gazepick_sim::identify::dwell_trigger;
use gazepick_sim::record::jpeg_rgb;
use gazepick_sim::scene::{scene_seed, World};
use gazepick_sim::spec::{SceneSpec, OCCLUSION200_SPEC};
use gazepick_sim::wearer::{plan_trial, SceneRays};

fn robot_side(
    depth: &DepthImage,
    rgb: &RgbImage,
    scene: &gazepick_sim::scene::Scene,
    est_opts: &EstimateOptions,
    mask_opts: &MaskOptions,
    e: &ColourTexture,
) -> Vec<(usize, Embedding)> {
    let l = &scene.layout;
    let cloud = cloud_from_depth(depth, &l.camera, &l.base_from_camera).expect("cloud");
    let est = estimate_scene(&cloud, est_opts).expect("estimate");
    let camera_from_base = l.base_from_camera.inverse();
    let d = depth_in_same_camera(&est, &cloud, &l.camera).expect("depth");
    let masks = estimate_masks(&est, &l.camera, &camera_from_base, Some(&d), mask_opts).expect("masks");
    let _model = table_colour_model(rgb, &d, &est, &masks);
    let crops = robot_crops(rgb, &l.camera, &masks).expect("crops");
    let views: Vec<CropView<'_>> = crops.iter().map(|c| CropView { image: &c.masked, mask: Some(&c.mask) }).collect();
    crops.iter().map(|c| c.id).zip(e.embed_all(&views).expect("embed")).collect()
}

fn bench_identify(c: &mut Criterion) {
    let spec = SceneSpec::parse(OCCLUSION200_SPEC, "occlusion200").expect("spec");
    let mut world = World::new(Catalog::builtin().expect("catalog")).expect("world");
    let pool = spec.pool_indices(&world.catalog, "occlusion200").expect("pool");
    let scene = world.generate(&spec, &pool, scene_seed(spec.seed, 0)).expect("scene");
    let (w, h) = (scene.frame.width_px, scene.frame.height_px);
    let depth = DepthImage::new(w, h, DepthData::Millimetres(scene.depth_mm.clone())).expect("depth");
    let rgb = RgbImage::new(w, h, scene.rgb.clone()).expect("rgb");
    let e = ColourTexture::default();

    let mut group = c.benchmark_group("robot");
    group.sample_size(20);
    group.bench_function("ours (free-space fit, depth-consistent masks)", |b| {
        b.iter(|| robot_side(&depth, &rgb, &scene, &EstimateOptions::default(), &MaskOptions::default(), &e))
    });
    group.bench_function("paper (hull extrusion fit, projection masks)", |b| {
        b.iter(|| robot_side(&depth, &rgb, &scene, &EstimateOptions::paper(), &MaskOptions::paper(), &e))
    });
    group.finish();

    // A trial at object 0, its trigger, and its scene frames rendered whole and JPEG-encoded as
    // in a log.
    let robot = robot_side(&depth, &rgb, &scene, &EstimateOptions::default(), &MaskOptions::default(), &e);
    let cloud = cloud_from_depth(&depth, &scene.layout.camera, &scene.layout.base_from_camera).expect("cloud");
    let est = estimate_scene(&cloud, &EstimateOptions::default()).expect("estimate");
    let camera_from_base = scene.layout.base_from_camera.inverse();
    let d = depth_in_same_camera(&est, &cloud, &scene.layout.camera).expect("depth");
    let masks = estimate_masks(&est, &scene.layout.camera, &camera_from_base, Some(&d), &MaskOptions::default())
        .expect("masks");
    let model = table_colour_model(&rgb, &d, &est, &masks).expect("colour model");
    let rays = SceneRays::new(&scene.layout, &world.assets).expect("rays");
    let trial = plan_trial(&scene.layout, &world.catalog, &rays, 0, &spec.wearer, 11, 0).expect("trial");
    let (event, _) = dwell_trigger(&trial, &Default::default(), false).expect("trigger");
    let event = event.expect("a trigger during the dwell");
    let egocam = Egocam::new(spec.wearer.profile.camera());
    let opts = GlassesCropOptions::default();
    let frames: Vec<(i64, Vec<u8>)> = trigger_frames(&event, &trial.frame_stamps_ns, &opts)
        .into_iter()
        .map(|stamp| {
            let shot = Shot { layout: &scene.layout, trial: &trial, stamp_ns: stamp, region: None, noise_seed: 1 };
            let f = egocam.render(&mut world, &shot, &EgoOptions::default()).expect("render");
            (stamp, jpeg_rgb(f.width_px, f.height_px, &f.rgb, 90).expect("jpeg"))
        })
        .collect();
    let answer = |frames: &[(i64, Vec<u8>)]| {
        let mut g = Vec::new();
        for (stamp, jpeg) in frames {
            let (fw, fh, px) = rgb_from_compressed(jpeg, "jpeg").expect("decode");
            let img = RgbImage::new(fw, fh, px).expect("img");
            let gaze = gaze_at_frame(&trial.samples, *stamp, opts.gaze_window_ms).expect("gaze");
            let crop = glasses_crop(&img, *stamp, gaze, opts.side_px).expect("crop");
            let fg = model.foreground(&crop.image, MIN_FOREGROUND);
            g.push(e.embed(CropView { image: &crop.image, mask: Some(&fg) }).expect("embed"));
        }
        identify(&g, &robot, &IdentifyOptions::default()).expect("identify")
    };
    let mut group = c.benchmark_group("trigger");
    group.sample_size(20);
    group.bench_function("1 frame", |b| b.iter(|| answer(&frames[frames.len() - 1..])));
    group.bench_function(format!("{} frames", frames.len()), |b| b.iter(|| answer(&frames)));
    group.finish();
}

criterion_group!(benches, bench_identify);
criterion_main!(benches);
