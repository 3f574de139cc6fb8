//! Superquadric fit time per object, ours against the paper's pipeline (hull extrusion + Eq. 2)
//! in the same run, on generated partial views (one core: the `parallel` feature is off here).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use gazepick_core::robot::estimate::{estimate_scene, fit_cluster, EstimateOptions};
use gazepick_core::robot::probes::{probe_rays, Seen};
use gazepick_core::robot::synthetic::{fit_views, render_cloud};
use glam::DVec3;

/// The object's points and every other point in the plane frame, and the sensor there.
fn cluster_of(label: &str) -> (Vec<DVec3>, Vec<DVec3>, DVec3) {
    let view = fit_views().into_iter().find(|v| v.label == label).expect("view");
    let cloud = render_cloud(&view.scene, 1).expect("render");
    let est = estimate_scene(&cloud, &EstimateOptions::default()).expect("estimate");
    let obj = &est.objects[0];
    let to_plane = |i: usize| est.plane_from_input.transform_point3(cloud.points[i].as_dvec3());
    let member: std::collections::BTreeSet<u32> = obj.indices.iter().copied().collect();
    let pts: Vec<DVec3> = obj.indices.iter().map(|&i| to_plane(i as usize)).collect();
    // The stage gives the probes every second pixel of every second row; do the same.
    let w = cloud.width as usize;
    let others: Vec<DVec3> = (0..cloud.points.len())
        .filter(|&i| {
            (i % w).is_multiple_of(2)
                && (i / w).is_multiple_of(2)
                && cloud.points[i].is_finite()
                && !member.contains(&(i as u32))
        })
        .map(to_plane)
        .collect();
    (pts, others, est.plane_from_input.transform_point3(cloud.sensor_origin.as_dvec3()))
}

fn bench_fit(c: &mut Criterion) {
    let mut group = c.benchmark_group("fit_object");
    group.sample_size(20);
    for (label, keep) in [
        ("cereal1/yaw60/el45", None),
        ("tomato-sauce/yaw60/el45", None),
        ("jam1/yaw15/el30", None),
        // The reference size: a cluster of ~1000 points (every k-th point of one view).
        ("jam1/yaw15/el30", Some(1000)),
    ] {
        let (mut pts, others, sensor) = cluster_of(label);
        if let Some(n) = keep {
            let k = pts.len().div_ceil(n);
            pts = pts.into_iter().step_by(k).collect();
        }
        // The stage computes the rays once per frame, not per object.
        let rays = probe_rays(sensor, others.iter().map(|p| (1, *p)));
        group.throughput(Throughput::Elements(1));
        for (name, opts) in [("ours", EstimateOptions::default()), ("paper", EstimateOptions::paper())] {
            let id = BenchmarkId::new(name, format!("{label} ({} pts)", pts.len()));
            group.bench_with_input(id, &pts, |b, pts| {
                b.iter(|| {
                    fit_cluster(pts, &Seen { sensor, rays: &rays, occluders: &[], index: None }, 0, &opts).expect("fit")
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, bench_fit);
criterion_main!(benches);
