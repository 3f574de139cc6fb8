//! Time the pieces of scene generation (development aid).
use gazepick_sim::{catalog::Catalog, layout, render::Outputs, scene::World, spec::SceneSpec};
use std::time::Instant;

fn main() -> anyhow::Result<()> {
    let spec = SceneSpec::parse(gazepick_sim::spec::OCCLUSION200_SPEC, "occ")?;
    let mut world = World::new(Catalog::builtin()?)?;
    let pool = spec.pool_indices(&world.catalog, "occ")?;
    let mut rng = gazepick_core::base::rng::SplitMix64::new(5);
    let (mut tp, mut ts, mut n) = (0.0, 0.0, 0);
    let mut ok = None;
    for _ in 0..50 {
        let t = Instant::now();
        let Ok(mut l) = layout::propose(&spec, &world.catalog, &world.assets, &pool, &mut rng) else { continue };
        tp += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let r = layout::settle(&mut l, &spec, &world.catalog, &world.assets);
        ts += t.elapsed().as_secs_f64();
        n += 1;
        if r.is_ok() {
            ok = Some(l);
        }
    }
    println!("propose {:.2} ms, settle {:.2} ms (n {n})", tp / n as f64 * 1e3, ts / n as f64 * 1e3);
    let l = ok.ok_or_else(|| anyhow::anyhow!("none"))?;
    let view = World::view(&l);
    let items = world.draw_items(&l, None);
    for (name, out) in [("all", Outputs::ALL), ("ids", Outputs::IDS)] {
        let t = Instant::now();
        for _ in 0..10 {
            world.renderer.render(&view, &items, out)?;
        }
        println!("render {name}: {:.2} ms", t.elapsed().as_secs_f64() * 100.0);
    }
    let solo = world.draw_items(&l, Some(0));
    let t = Instant::now();
    for _ in 0..10 {
        world.renderer.render(&view, &solo, Outputs::IDS)?;
    }
    println!("render solo ids: {:.2} ms", t.elapsed().as_secs_f64() * 100.0);
    let mut small = view;
    small.camera = gazepick_core::base::camera::CameraModel::pinhole(
        160,
        120,
        l.camera.fx / 4.0,
        l.camera.fy / 4.0,
        l.camera.cx / 4.0,
        l.camera.cy / 4.0,
    )?;
    let t = Instant::now();
    for _ in 0..10 {
        world.renderer.render(&small, &solo, Outputs::IDS)?;
    }
    println!("render solo ids 160x120: {:.2} ms", t.elapsed().as_secs_f64() * 100.0);
    Ok(())
}
