//! Print resting heights of objects (development aid).
use gazepick_sim::{catalog::Catalog, scene::{scene_seed, World}, spec::SceneSpec};
use glam::DVec3;
fn main() -> anyhow::Result<()> {
    let spec = SceneSpec::parse(gazepick_sim::spec::DEFAULT_SPEC, "d")?;
    let mut w = World::new(Catalog::builtin()?)?;
    let pool = spec.pool_indices(&w.catalog, "d")?;
    let s = w.generate(&spec, &pool, scene_seed(spec.seed, 5))?;
    for o in &s.truth.objects {
        let sq = o.superquadric;
        let up = sq.rotation * DVec3::Z;
        println!("{} z {:.4} a3 {:.4} table {:.4} tilt {:.2}° bottom {:.4}", o.name, sq.center_m.z, sq.size_m[2], s.layout.table.height_m, up.z.acos().to_degrees(), sq.center_m.z - sq.size_m[2]);
    }
    Ok(())
}
