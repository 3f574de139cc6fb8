//! The whole depth-to-superquadrics stage on one core: the real PCL frame (when
//! `../shared/data` is present) and the built-in synthetic scene, ours against the paper's
//! pipeline in the same run.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use gazepick_core::io::pcd::read_pcd;
use gazepick_core::robot::estimate::{estimate_scene, EstimateOptions};
use gazepick_core::robot::synthetic::{demo_scene, render_cloud};

fn bench_scene(c: &mut Criterion) {
    let mut group = c.benchmark_group("scene");
    group.sample_size(20);
    let pcl = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../shared/data/pcl/milk_cartoon_all_small_clorox.pcd");
    let mut clouds = vec![("demo", render_cloud(&demo_scene(), 1).expect("render"))];
    match std::fs::read(&pcl) {
        Ok(bytes) => clouds.push(("pcl_tabletop", read_pcd(&bytes).expect("pcd"))),
        Err(e) => eprintln!("*** PCL scene NOT benchmarked: {}: {e} ***", pcl.display()),
    }
    for (name, cloud) in &clouds {
        group.throughput(Throughput::Elements(cloud.points.len() as u64));
        group.bench_function(format!("{name}/ours"), |b| {
            b.iter(|| estimate_scene(cloud, &EstimateOptions::default()).expect("estimate"))
        });
        group.bench_function(format!("{name}/paper"), |b| {
            b.iter(|| estimate_scene(cloud, &EstimateOptions::paper()).expect("estimate"))
        });
    }
    group.finish();
}

criterion_group!(benches, bench_scene);
criterion_main!(benches);
