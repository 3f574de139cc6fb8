//! Scene generation speed on this machine's wgpu adapter (lavapipe where there is no GPU).
//!
//! - `render_depth`: one 640x480 depth + id image of a generated layout, by the wgpu renderer
//!   against the baseline, the core's CPU ray caster (`synthetic::SyntheticScene::render`) on
//!   the same superquadrics, table and camera.
//! - `scene`: a whole occlusion200 scene (layout attempts, physics, renders, sensor model) and
//!   the same plus the MCAP log, in scenes per second.
use std::io::Cursor;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use gazepick_core::robot::synthetic::{Room, SyntheticScene};
use gazepick_sim::catalog::Catalog;
use gazepick_sim::render::Outputs;
use gazepick_sim::scene::{scene_seed, World};
use gazepick_sim::spec::{SceneSpec, OCCLUSION200_SPEC};

fn benches(c: &mut Criterion) {
    let spec = SceneSpec::parse(OCCLUSION200_SPEC, "occlusion200").expect("spec");
    let mut world = World::new(Catalog::builtin().expect("catalog")).expect("renderer");
    let pool = spec.pool_indices(&world.catalog, "occlusion200").expect("pool");
    let scene = world.generate(&spec, &pool, scene_seed(spec.seed, 0)).expect("scene");
    let layout = scene.layout.clone();

    let mut g = c.benchmark_group("render_depth");
    g.throughput(Throughput::Elements(1));
    let view = World::view(&layout);
    let items = world.draw_items(&layout, None);
    g.bench_function("wgpu (depth, ids, rgb)", |b| {
        b.iter(|| world.renderer.render(&view, &items, Outputs::ALL).expect("render"))
    });
    let t = &layout.table;
    let ray = SyntheticScene {
        table_height_m: t.height_m,
        table_center_m: t.center_m,
        table_half_m: t.half_m,
        objects: (0..layout.objects.len()).filter_map(|k| layout.superquadric(&world.catalog, k)).collect(),
        names: layout.objects.iter().map(|o| o.name.clone()).collect(),
        camera: layout.camera,
        base_from_camera: layout.base_from_camera,
        noise_scale: 0.0,
        room: Some(Room::around_table(t.height_m, t.height_m)),
    };
    g.sample_size(10);
    g.bench_function("baseline: core ray caster (depth, ids)", |b| b.iter(|| ray.render(1).expect("ray cast")));
    g.finish();

    let mut g = c.benchmark_group("scene");
    g.throughput(Throughput::Elements(1));
    g.sample_size(20);
    let mut i = 0u64;
    g.bench_function("occlusion200 scene", |b| {
        b.iter(|| {
            i += 1;
            world.generate(&spec, &pool, scene_seed(spec.seed, i)).expect("scene")
        })
    });
    g.bench_function("occlusion200 scene + MCAP", |b| {
        b.iter(|| {
            i += 1;
            let s = world.generate(&spec, &pool, scene_seed(spec.seed, i)).expect("scene");
            let mut out = Cursor::new(Vec::with_capacity(2 << 20));
            gazepick_sim::record::write_scene(&mut out, &s, 0).expect("mcap");
            out.into_inner().len()
        })
    });
    g.finish();
}

criterion_group!(generate, benches);
criterion_main!(generate);
