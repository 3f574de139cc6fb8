use gazepick_core::estimate::{estimate_scene, EstimateOptions};
use gazepick_core::synthetic::{fit_errors, fit_views, render_cloud};
fn env(k: &str, d: f64) -> f64 {
    std::env::var(k).ok().and_then(|s| s.parse().ok()).unwrap_or(d)
}
fn main() {
    let views = fit_views();
    let mut o = EstimateOptions::default();
    o.fit.huber_m = env("HUBER", o.fit.huber_m);
    o.fit.free_space_weight = env("FSW", o.fit.free_space_weight);
    o.fit.free_space_margin_m = env("MARGIN", o.fit.free_space_margin_m);
    o.fit.shape_bounds.0 = env("EMIN", o.fit.shape_bounds.0);
    o.fit.max_iterations = env("ITERS", o.fit.max_iterations as f64) as usize;
    o.probes.ring_m = env("RING", o.probes.ring_m);
    o.probes.top_rim_m = env("RIM", o.probes.top_rim_m);
    o.fit.contact_weight = env("CONTACT", o.fit.contact_weight);
    o.probes.per_ray = env("PERRAY", o.probes.per_ray as f64) as usize;
    let (mut ax, mut ce, mut yw, mut ny, mut worst, mut it) = (0.0, 0.0, 0.0, 0, 0.0f64, 0);
    let mut worst_c = (0.0f64, String::new());
    for v in &views {
        let cloud = render_cloud(&v.scene, 7).unwrap();
        let est = estimate_scene(&cloud, &o).unwrap();
        let ob = &est.objects[0];
        let e = fit_errors(&ob.superquadric, &v.scene.objects[0]);
        ax += e.axes_m;
        ce += e.center_m;
        if let Some(y) = e.yaw_rad {
            yw += y;
            ny += 1;
        }
        worst = worst.max(e.surface_m);
        it += ob.iterations;
        if e.center_m > worst_c.0 {
            worst_c = (e.center_m, v.label.clone());
        }
        if std::env::var("V").is_ok() {
            println!(
                "{:<28} ax {:.1} c {:.1} y {:?} s {:.1} it {}",
                v.label,
                e.axes_m * 1e3,
                e.center_m * 1e3,
                e.yaw_rad.map(|y| y.to_degrees()),
                e.surface_m * 1e3,
                ob.iterations
            );
        }
    }
    let n = views.len() as f64;
    println!(
        "axes {:.2} mm centre {:.2} mm yaw {:.2} deg worst surf {:.1} mm iters {:.1} worst centre {:.1} {}",
        ax / n * 1e3,
        ce / n * 1e3,
        (yw / ny as f64).to_degrees(),
        worst * 1e3,
        it as f64 / n,
        worst_c.0 * 1e3,
        worst_c.1
    );
}
