//! End to end on the paper's §6.1 protocol: 50 scenes of scenes/occlusion200.toml are generated,
//! written as MCAP, read back by the core's log reader, turned into clouds in base_link and
//! estimated; every object's superquadric is compared with the exact ground truth (the paper's
//! Table 1: shape error per category). Targets: mean <= 4 mm, every category <= 8 mm (the paper
//! reports 5-15 mm, about 8 mm on average).

use std::collections::BTreeMap;
use std::io::Cursor;

use gazepick_core::base::cloud::cloud_from_depth;
use gazepick_core::io::log::{read_robot_log, LogOptions};
use gazepick_core::robot::estimate::{estimate_scene, EstimateOptions};
use gazepick_eval::shape::{score_scene, CategoryStats};
use gazepick_sim::catalog::Catalog;
use gazepick_sim::scene::{scene_seed, World};
use gazepick_sim::spec::{SceneSpec, OCCLUSION200_SPEC};

const SCENES: u64 = 50;

#[test]
fn table1_shape_errors_on_50_occluded_scenes_through_mcap() -> anyhow::Result<()> {
    let spec = SceneSpec::parse(OCCLUSION200_SPEC, "scenes/occlusion200.toml")?;
    let mut world = World::new(Catalog::builtin()?)?;
    let pool = spec.pool_indices(&world.catalog, "scenes/occlusion200.toml")?;
    let mut per_category: BTreeMap<String, CategoryStats> = BTreeMap::new();
    let (mut objects, mut missed) = (0, 0);
    let mut errors = Vec::new();
    for i in 0..SCENES {
        let scene = world.generate(&spec, &pool, scene_seed(spec.seed, i))?;
        let mut log = Cursor::new(Vec::new());
        gazepick_sim::record::write_scene(&mut log, &scene, 1_000_000_000)?;
        let frames = read_robot_log(log.get_ref(), &LogOptions::default())?.frames;
        let f = frames.first().ok_or_else(|| anyhow::anyhow!("scene {i}: no frame"))?;
        let base_from_camera = f.base_from_camera.ok_or_else(|| anyhow::anyhow!("scene {i}: no TF"))?;
        let cloud = cloud_from_depth(&f.depth, &f.camera, &base_from_camera)?;
        let est = estimate_scene(&cloud, &EstimateOptions::default())?;
        objects += scene.truth.objects.len();
        missed += score_scene(&scene, &est, &mut per_category, &mut Default::default()).0;
    }
    let mut lines = Vec::new();
    for (name, c) in &per_category {
        let e = gazepick_eval::shape::mean_errors(c);
        lines.push(format!("{name:<13} n {:>2}/{:>2} shape error {:.2} mm", c.found, c.objects, e * 1e3));
        errors.push((name.clone(), e, c.found));
    }
    let all: Vec<f64> = per_category.values().flat_map(|c| c.errors().iter().copied()).collect();
    let mean = all.iter().sum::<f64>() / all.len().max(1) as f64;
    println!(
        "{}\nmean {:.2} mm over {} of {objects} objects ({missed} missed)",
        lines.join("\n"),
        mean * 1e3,
        all.len()
    );
    assert_eq!(per_category.len(), 12, "all 12 Table 1 objects appear in 50 scenes");
    assert!(missed * 50 <= objects, "{missed} of {objects} objects missed (more than 2 %)");
    assert!(mean <= 0.004, "mean shape error {:.2} mm > 4 mm", mean * 1e3);
    for (name, e, found) in errors {
        assert!(found > 0 && e <= 0.008, "{name}: shape error {:.2} mm > 8 mm ({found} found)", e * 1e3);
    }
    Ok(())
}
