//! Mask IoU of the core's superquadric masks against the rendered ids, ours and the paper's rule:
//! `cargo run --release -p gazepick-eval --example mask_iou -- [SCENES] [SPEC]`.

use gazepick_core::robot::project::MaskOptions;
use gazepick_eval::identify::scene_seeds;
use gazepick_eval::shape::mask_eval;
use gazepick_sim::catalog::Catalog;
use gazepick_sim::scene::World;
use gazepick_sim::spec::SceneSpec;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().map(|a| a.parse()).transpose()?.unwrap_or(50);
    let path = args.next().unwrap_or_else(|| "scenes/occlusion200.toml".into());
    let spec = SceneSpec::parse(&std::fs::read_to_string(&path)?, &path)?;
    let mut world = World::new(Catalog::builtin()?)?;
    let pool = spec.pool_indices(&world.catalog, &path)?;
    let rules = [("depth_consistent", MaskOptions::default()), ("paper", MaskOptions::paper())];
    let sums = mask_eval(&mut world, &spec, &pool, &scene_seeds(spec.seed, n), &rules.map(|r| r.1))?;
    println!("{n} scenes of {path}: {} visible objects, {} matched", sums[0].objects, sums[0].matched);
    for ((name, _), s) in rules.iter().zip(&sums) {
        println!(
            "{name:>17}: mean IoU {:.3} over {} objects ({} below 0.8); occluder pixels kept {:.2} % of {}",
            s.mean_iou(),
            s.iou.len(),
            s.iou.iter().filter(|x| **x < 0.8).count(),
            100.0 * s.occluder_kept(),
            s.occluder_px
        );
    }
    Ok(())
}
