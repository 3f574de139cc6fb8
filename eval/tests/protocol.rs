//! The identification pipeline on generated scenes, against the exact ground truth: the
//! superquadric masks against the rendered ids, and the paper's protocol end to end with the
//! classical baseline embedder.

use gazepick_core::matching::embed::ColourTexture;
use gazepick_core::robot::project::MaskOptions;
use gazepick_eval::identify::{identify_eval, run_scenes, scene_seeds, IdentifyEvalOptions};
use gazepick_eval::shape::mask_eval;
use gazepick_sim::catalog::Catalog;
use gazepick_sim::scene::World;
use gazepick_sim::spec::{SceneSpec, OCCLUSION200_SPEC};

#[test]
fn superquadric_masks_match_the_visible_pixels_over_50_seeds() -> anyhow::Result<()> {
    let spec = SceneSpec::parse(OCCLUSION200_SPEC, "occlusion200")?;
    let mut world = World::new(Catalog::builtin()?)?;
    let pool = spec.pool_indices(&world.catalog, "occlusion200")?;
    let rules = [("ours", MaskOptions::default()), ("paper", MaskOptions::paper())];
    let sums = mask_eval(&mut world, &spec, &pool, &scene_seeds(spec.seed, 50), &rules.map(|r| r.1))?;
    for ((name, _), s) in rules.iter().zip(&sums) {
        let (mean, kept) = (s.mean_iou(), s.occluder_kept());
        eprintln!(
            "{name}: mean IoU {mean:.3} over {} objects; occluder pixels kept {:.2} %",
            s.iou.len(),
            100.0 * kept
        );
        assert!(mean >= 0.8, "{name}: mean mask IoU {mean:.3} < 0.8");
        // Occluders' pixels inside an object's crop are black (a few boundary pixels aside).
        assert!(kept < 0.05, "{name}: {:.2} % of occluder pixels kept", 100.0 * kept);
        assert!(s.matched * 100 >= s.objects * 95, "only {} of {} visible objects found", s.matched, s.objects);
    }
    Ok(())
}

#[test]
fn the_paper_protocol_identifies_the_gazed_object_well_above_chance() -> anyhow::Result<()> {
    let spec = SceneSpec::parse(OCCLUSION200_SPEC, "occlusion200")?;
    let mut world = World::new(Catalog::builtin()?)?;
    let pool = spec.pool_indices(&world.catalog, "occlusion200")?;
    let embedder = ColourTexture::default();
    // Seed 7: not the scenes the baseline's options were chosen on (the first 40 of seed 2024).
    let seeds = run_scenes(7, 25, (0, 1));
    let r = identify_eval(&mut world, &spec, &pool, &seeds, &embedder, &IdentifyEvalOptions::default(), |_| ())?;
    let (pair, plain) = r.pair_metrics();
    eprintln!(
        "{} trials of {} planned ({} no trigger): top-1 {:.3} masked, {:.3} plain; pair F1 {:.3} at {:.3} (plain {:.3})",
        r.trials(),
        r.planned,
        r.no_trigger,
        r.top1(),
        r.top1_no_mask(),
        pair.f1,
        pair.threshold,
        plain.f1
    );
    assert_eq!(r.planned, 100);
    assert!(r.trials() >= 85, "only {} of 100 trials had a trigger during the dwell", r.trials());
    // Four objects per table: chance is 0.25; the baseline measured 0.552 here (docs/BENCHMARKS.md).
    assert!(r.top1() >= 0.40, "top-1 {:.3}", r.top1());
    assert!(pair.f1 > 0.0 && (0.1..=2.0).contains(&pair.threshold));
    // One positive pair per trial and one negative per other object with a crop.
    assert_eq!(
        r.pairs.iter().filter(|p| p.same).count(),
        r.outcomes.iter().filter(|o| o.target_estimate.is_some()).count()
    );
    Ok(())
}

#[test]
fn masks_map_unregistered_depth_into_another_colour_camera() -> anyhow::Result<()> {
    use gazepick_core::base::camera::CameraModel;
    use gazepick_core::robot::estimate::{estimate_scene, EstimateOptions};
    use gazepick_core::robot::project::{depth_in_camera, estimate_masks};
    use gazepick_eval::shape::{mask_iou, matched_estimate};
    use gazepick_sim::render::Outputs;
    // A Kinect-class pair: the colour camera 25 mm to the side of the depth camera, with its own
    // intrinsics and resolution (800x600). Depth stays the sim's; masks go to the colour image.
    let spec = SceneSpec::parse(OCCLUSION200_SPEC, "occlusion200")?;
    let mut world = World::new(Catalog::builtin()?)?;
    let pool = spec.pool_indices(&world.catalog, "occlusion200")?;
    let colour = CameraModel::pinhole(800, 600, 680.0, 681.0, 401.3, 298.2)?;
    let mut ious = Vec::new();
    for seed in scene_seeds(11, 8) {
        let scene = world.generate(&spec, &pool, seed)?;
        let cloud = scene.cloud()?;
        let est = estimate_scene(&cloud, &EstimateOptions::default())?;
        let mut l = scene.layout.clone();
        l.camera = colour;
        l.base_from_camera =
            scene.layout.base_from_camera * glam::DAffine3::from_translation(glam::DVec3::new(0.025, 0.0, 0.0));
        let frame = world.renderer.render(&World::view(&l), &world.draw_items(&l, None), Outputs::IDS)?;
        let camera_from_base = l.base_from_camera.inverse();
        let depth = depth_in_camera(&est, &cloud, &colour, &camera_from_base);
        assert_eq!((depth.cloud.width, depth.cloud.height), (800, 600));
        let masks = estimate_masks(&est, &colour, &camera_from_base, Some(&depth), &MaskOptions::default())?;
        for o in scene.truth.objects.iter().filter(|o| o.visible_px > 500) {
            let Some(e) = matched_estimate(&est, o.superquadric.center_m) else { continue };
            let Some(m) = masks.iter().find(|m| m.id == e.id) else { continue };
            ious.push(mask_iou(&frame.ids, 800, o.id, m));
        }
    }
    let mean = ious.iter().sum::<f64>() / ious.len().max(1) as f64;
    eprintln!("unregistered colour camera: mean IoU {mean:.3} over {} objects", ious.len());
    assert!(ious.len() >= 25, "{} objects scored", ious.len());
    // Upsampling 640x480 depth into 800x600 colour leaves holes (projection rule there), and the
    // 25 mm baseline shows the colour camera edges the depth camera never saw.
    assert!(mean >= 0.8, "mean IoU {mean:.3}");
    Ok(())
}
