//! Mask IoU of the core's superquadric masks against the rendered ids, both mask modes:
//! `cargo run --release -p gazepick-sim --example mask_iou -- [SCENES] [SPEC]`.

use gazepick_core::estimate::{estimate_scene, EstimateOptions};
use gazepick_core::project::{estimate_masks, MaskOptions};
use gazepick_sim::catalog::Catalog;
use gazepick_sim::eval::{scene_cloud, score_masks};
use gazepick_sim::scene::{scene_seed, World};
use gazepick_sim::spec::SceneSpec;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().map(|a| a.parse()).transpose()?.unwrap_or(50);
    let path = args.next().unwrap_or_else(|| "scenes/occlusion200.toml".into());
    let spec = SceneSpec::parse(&std::fs::read_to_string(&path)?, &path)?;
    let mut world = World::new(Catalog::builtin()?)?;
    let pool = spec.pool_indices(&world.catalog, &path)?;
    let modes = [("depth_consistent", MaskOptions::default()), ("paper", MaskOptions::paper())];
    let mut ious = vec![Vec::new(); modes.len()];
    let mut occ = vec![(0u64, 0u64); modes.len()];
    let (mut objects, mut matched) = (0, 0);
    for i in 0..n {
        let scene = world.generate(&spec, &pool, scene_seed(spec.seed, i as u64))?;
        let cloud = scene_cloud(&scene)?;
        let est = estimate_scene(&cloud, &EstimateOptions::default())?;
        let camera_from_base = scene.layout.base_from_camera.inverse();
        for (k, (_, opts)) in modes.iter().enumerate() {
            let masks = estimate_masks(&est, &scene.layout.camera, &camera_from_base, Some(&cloud), opts)?;
            let s = score_masks(&scene, &est, &masks);
            if k == 0 {
                objects += s.objects;
                matched += s.matched;
            }
            ious[k].extend(s.iou);
            occ[k].0 += s.occluder_px;
            occ[k].1 += s.occluder_kept_px;
        }
    }
    println!("{n} scenes of {path}: {objects} visible objects, {matched} matched");
    for (k, (name, _)) in modes.iter().enumerate() {
        let v = &ious[k];
        let mean = v.iter().sum::<f64>() / v.len().max(1) as f64;
        let below = v.iter().filter(|x| **x < 0.8).count();
        println!(
            "{name:>17}: mean IoU {mean:.3} over {} objects ({below} below 0.8); occluder pixels kept {:.2} % of {}",
            v.len(),
            100.0 * occ[k].1 as f64 / occ[k].0.max(1) as f64,
            occ[k].0
        );
    }
    Ok(())
}
