//! Per-object shape errors on occlusion200 scenes (development aid).
use gazepick_core::estimate::{estimate_scene, EstimateOptions};
use gazepick_sim::{catalog::Catalog, eval::scene_cloud, scene::{scene_seed, World}, spec::SceneSpec};

fn main() -> anyhow::Result<()> {
    let n: usize = std::env::args().nth(1).map(|s| s.parse()).transpose()?.unwrap_or(20);
    let spec = SceneSpec::parse(gazepick_sim::spec::OCCLUSION200_SPEC, "occ")?;
    let mut world = World::new(Catalog::builtin()?)?;
    let pool = spec.pool_indices(&world.catalog, "occ")?;
    for i in 0..n {
        let scene = world.generate(&spec, &pool, scene_seed(spec.seed, i as u64))?;
        let est = estimate_scene(&scene_cloud(&scene)?, &EstimateOptions::default())?;
        for o in &scene.truth.objects {
            let gt = o.superquadric;
            let near = est.objects.iter().min_by(|a, b| a.superquadric.center_m.distance(gt.center_m).total_cmp(&b.superquadric.center_m.distance(gt.center_m)));
            match near {
                Some(e) => {
                    let sq = e.superquadric;
                    let err = gazepick_core::superquadric::surface_distance(&sq, &gt, 1500);
                    let c = sq.center_m.distance(gt.center_m);
                    let flag = if c > 0.05 { "MISS" } else if err > 0.006 { "BAD" } else { "" };
                    println!("{i:>3} {:<13} vis {:.2} err {:>5.1} mm  c {:>5.1} mm  a {:>5.1} {:>5.1} {:>5.1} (gt {:>5.1} {:>5.1} {:>5.1}) e {:.2} {:.2} yaw {:>6.1} gt {:>6.1} pts {} {flag}",
                        o.name, o.visible_fraction, err * 1e3, c * 1e3, sq.size_m[0]*1e3, sq.size_m[1]*1e3, sq.size_m[2]*1e3, gt.size_m[0]*1e3, gt.size_m[1]*1e3, gt.size_m[2]*1e3, sq.shape[0], sq.shape[1], e.yaw_rad.to_degrees(), o.yaw_rad.to_degrees().rem_euclid(180.0), e.points);
                }
                None => println!("{i:>3} {:<13} no estimate", o.name),
            }
        }
        if est.objects.is_empty() {
            let mut o = EstimateOptions::default();
            o.within_table_hull = false;
            let e2 = estimate_scene(&scene_cloud(&scene)?, &o)?;
            println!("    without table hull: {} estimates", e2.objects.len());
        }
        println!("    {} estimates, plane {:?}", est.objects.len(), est.plane.plane);
    }
    Ok(())
}
