//! Generate one scene of the default spec and write a contact sheet (RGB | depth | ids).
//!
//! `cargo run -p gazepick-sim --example one_scene -- [SEED] [OUT.png]`
use gazepick_sim::{catalog::Catalog, preview, scene::World, spec::SceneSpec};

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let seed: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(1);
    let out = args.next().unwrap_or_else(|| "scene.png".into());
    let spec = SceneSpec::parse(gazepick_sim::spec::DEFAULT_SPEC, "scenes/default.toml")?;
    let mut world = World::new(Catalog::builtin()?)?;
    println!("adapter: {}", world.renderer.adapter);
    let pool = spec.pool_indices(&world.catalog, "scenes/default.toml")?;
    let t = std::time::Instant::now();
    let scene = world.generate(&spec, &pool, seed)?;
    println!(
        "generated in {:.1} ms after {} attempts, pose hash {}",
        t.elapsed().as_secs_f64() * 1e3,
        scene.truth.attempts,
        scene.truth.pose_hash
    );
    for o in &scene.truth.objects {
        println!("{:>2} {:<14} visible {:.2} box {:?}", o.id, o.name, o.visible_fraction, o.bbox_px);
    }
    let (w, h) = (scene.frame.width_px, scene.frame.height_px);
    std::fs::write(&out, preview::contact_sheet(w, h, &scene.rgb, &scene.depth_mm, &scene.frame.ids, 1)?)?;
    println!("wrote {out}");
    Ok(())
}
