use gazepick_core::estimate::{estimate_scene, EstimateOptions};
use gazepick_core::synthetic::{fit_errors, fit_views, render_cloud};
fn main() {
    let views = fit_views();
    let which: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(0);
    let fsw: f64 = std::env::args().nth(2).and_then(|s| s.parse().ok()).unwrap_or(1.0);
    let v = &views[which];
    let mut scene = v.scene.clone();
    scene.noise_scale = std::env::var("NOISE").ok().and_then(|s| s.parse().ok()).unwrap_or(1.0);
    let cloud = render_cloud(&scene, 7).unwrap();
    let mut o = EstimateOptions::default();
    o.fit.free_space_weight = fsw;
    let est = estimate_scene(&cloud, &o).unwrap();
    let gt = &v.scene.objects[0];
    println!("{} gt {:?} {:?} c {:?} yaw {}", v.label, gt.size_m, gt.shape, gt.center_m, gt.yaw_rad());
    for ob in &est.objects {
        let s = &ob.superquadric;
        println!(
            "est {:?} {:?} c {:?} yaw {} rms {} it {} pts {}",
            s.size_m,
            s.shape,
            s.center_m,
            s.yaw_rad(),
            ob.rms_m,
            ob.iterations,
            ob.points
        );
        println!("{:?}", fit_errors(s, gt));
        let pts: Vec<glam::DVec3> = ob.indices.iter().map(|&i| cloud.points[i as usize].as_dvec3()).collect();
        let cost = |q: &gazepick_core::superquadric::Superquadric| {
            let v: Vec<f64> = pts.iter().map(|p| q.radial_distance(*p)).collect();
            let h = 0.006;
            v.iter().map(|r| if r.abs() < h { r * r } else { 2.0 * h * r.abs() - h * h }).sum::<f64>() / v.len() as f64
        };
        println!("mean huber cost est {:.3e} gt {:.3e}", cost(s), cost(gt));
    }
}
#[allow(dead_code)]
fn unused() {}
