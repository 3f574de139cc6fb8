//! Folding a new robot view into the views before it ([`Fusion::add_view`]), on one core: the
//! built-in synthetic table (four objects) seen from the demo's eye and turned by -20 and +20
//! degrees round the table, the third view folded into the first two. The baseline in the same
//! run is the single-view estimate of the same cloud (what a robot that does not fuse spends per
//! frame); the target is a fold of at most 15 ms.

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use gazepick_core::robot::estimate::{estimate_scene, EstimateOptions};
use gazepick_core::robot::fusion::{Fusion, FusionOptions};
use gazepick_core::robot::synthetic::{demo_scene, look_at, render_cloud, SyntheticScene};
use glam::{DQuat, DVec3};

/// The demo scene from its eye turned by `deg` about the vertical through the table's middle.
fn turned(deg: f64) -> SyntheticScene {
    let mut s = demo_scene();
    let target = DVec3::new(0.85, 0.0, s.table_height_m);
    let eye = s.base_from_camera.translation;
    let eye = target + DQuat::from_rotation_z(deg.to_radians()) * (eye - target);
    s.base_from_camera = look_at(eye, target).expect("pose");
    s
}

fn bench_fusion(c: &mut Criterion) {
    let clouds: Vec<_> = [0.0, -20.0, 20.0]
        .iter()
        .enumerate()
        .map(|(k, &deg)| render_cloud(&turned(deg), k as u64 + 1).expect("render"))
        .collect();
    let two_views = || {
        let mut f = Fusion::new(FusionOptions::default()).expect("options");
        for (k, cloud) in clouds[..2].iter().enumerate() {
            f.add_view(k as i64 + 1, cloud.clone(), &|| 0.0).expect("view");
        }
        (f, clouds[2].clone())
    };
    let start = std::time::Instant::now();
    let now_ms = || start.elapsed().as_secs_f64() * 1e3;
    let (mut segment_ms, mut fold_ms, mut call_ms) = (0.0, 0.0, 0.0);
    for _ in 0..10 {
        let (mut f, third) = two_views();
        let t = now_ms();
        let folded = f.add_view(3, third, &now_ms).expect("third view");
        call_ms += (now_ms() - t) / 10.0;
        (segment_ms, fold_ms) = (segment_ms + folded.segment_ms / 10.0, fold_ms + folded.fold_ms / 10.0);
        if fold_ms == folded.fold_ms / 10.0 {
            eprintln!("fusion: {} objects tracked, {} seen in the third view", folded.objects, folded.seen);
        }
    }
    eprintln!("fusion: the third view segmented in {segment_ms:.1} ms, matched and every object refitted in {fold_ms:.1} ms; the call {call_ms:.1} ms (mean of 10)");
    let mut group = c.benchmark_group("fusion");
    group.sample_size(20);
    group.bench_function("single_view_estimate (baseline)", |b| {
        b.iter(|| estimate_scene(&clouds[2], &EstimateOptions::default()).expect("estimate"))
    });
    group.bench_function("fold_third_view", |b| {
        b.iter_batched(two_views, |(mut f, cloud)| f.add_view(3, cloud, &|| 0.0).expect("fold"), BatchSize::LargeInput)
    });
    group.finish();
}

criterion_group!(benches, bench_fusion);
criterion_main!(benches);
