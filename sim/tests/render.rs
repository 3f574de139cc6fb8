//! The wgpu renderer against an independent reference: the core's analytic ray caster
//! (`gazepick_core::robot::synthetic`) on the same superquadrics, table and camera. Agreement checks the
//! projection conventions (pixel centres, intrinsics, optical frame), the linear depth and the
//! meshes at once.

use gazepick_core::base::cloud::DepthData;
use gazepick_core::robot::synthetic::{ids, SyntheticScene};
use gazepick_sim::catalog::Catalog;
use gazepick_sim::render::Outputs;
use gazepick_sim::scene::World;
use gazepick_sim::spec::{SceneSpec, DEFAULT_SPEC};

#[test]
fn wgpu_depth_and_ids_match_the_analytic_ray_caster() -> anyhow::Result<()> {
    let mut world = World::new(Catalog::builtin()?)?;
    let spec = SceneSpec::parse(DEFAULT_SPEC, "default")?;
    let pool = spec.pool_indices(&world.catalog, "default")?;
    for seed in [2, 5] {
        let scene = world.generate(&spec, &pool, seed)?;
        let l = &scene.layout;
        let objects_only: Vec<_> = world
            .draw_items(l, None)
            .into_iter()
            .filter(|d| matches!(d.mesh, gazepick_sim::render::MeshRef::Object(_)))
            .collect();
        let frame = world.renderer.render(&World::view(l), &objects_only, Outputs::ALL)?;
        let reference = SyntheticScene {
            table_height_m: -10.0, // no table: objects only, as rendered above
            table_center_m: l.table.center_m,
            table_half_m: l.table.half_m,
            objects: (0..l.objects.len()).filter_map(|k| l.superquadric(&world.catalog, k)).collect(),
            names: Vec::new(),
            camera: l.camera,
            base_from_camera: l.base_from_camera,
            noise_scale: 0.0,
            room: None,
        }
        .render(0)?;
        let DepthData::Metres(ref_depth) = &reference.depth.data else { anyhow::bail!("32FC1 expected") };
        let (mut both, mut agree_id, mut close, mut worst) = (0usize, 0usize, 0usize, 0.0f32);
        let (mut ours_px, mut ref_px) = (0usize, 0usize);
        for i in 0..frame.ids.len() {
            let ours = frame.ids[i];
            let theirs = reference.ids[i];
            let ours_obj = ours != 0;
            let ref_obj = theirs >= ids::OBJECT0;
            ours_px += usize::from(ours_obj);
            ref_px += usize::from(ref_obj);
            if ours_obj && ref_obj {
                both += 1;
                if u32::from(theirs - ids::OBJECT0) + 1 == ours {
                    agree_id += 1;
                    let d = (frame.depth_m[i] - ref_depth[i]).abs();
                    worst = worst.max(d);
                    close += usize::from(d < 0.001);
                }
            }
        }
        println!("seed {seed}: {both} common of {ours_px} / {ref_px} object pixels, ids agree {agree_id}, within 1 mm {close}, worst {worst:.4} m");
        // Silhouettes: the same pixels but for a few edge pixels (a half-pixel shift of the
        // projection would cost about 3 %).
        let union = ours_px.max(ref_px) as f64;
        assert!(both as f64 / union > 0.995, "seed {seed}: {both} common of {ours_px} / {ref_px} object pixels");
        assert!(agree_id as f64 / both as f64 > 0.995, "seed {seed}: ids agree on {agree_id} of {both}");
        // Depth: within 1 mm on 99 % of the common pixels (the rest are mesh chords at edges).
        assert!(close as f64 / agree_id as f64 > 0.99, "seed {seed}: {close} of {agree_id} within 1 mm, worst {worst}");
    }
    Ok(())
}
