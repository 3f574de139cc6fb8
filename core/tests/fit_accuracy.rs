//! Superquadric accuracy on the 48 generated partial views of `synthetic::fit_views` (box-,
//! cylinder- and jar-like objects with Table 1 sizes, four yaws, two elevations, Xtion axial noise
//! of 1.5-1.9 mm), through the whole stage: plane, cluster, fit.
//!
//! Targets (issue 2): mean semi-axis error <= 2 mm, mean centre error <= 5 mm, mean yaw error
//! <= 1.5 deg modulo symmetry, and no fit worse than 20 mm mean surface distance.

use gazepick_core::robot::estimate::{estimate_scene, EstimateOptions};
use gazepick_core::robot::synthetic::{fit_errors, fit_views, render_cloud};

#[test]
fn partial_views_meet_the_accuracy_targets() {
    let views = fit_views();
    assert_eq!(views.len(), 48);
    let (mut axes, mut centre, mut yaw, mut yaw_n, mut worst) = (0.0, 0.0, 0.0, 0usize, 0.0f64);
    for (k, view) in views.iter().enumerate() {
        let cloud = render_cloud(&view.scene, 100 + k as u64).expect("render");
        let est = estimate_scene(&cloud, &EstimateOptions::default()).expect("estimate");
        assert_eq!(est.objects.len(), 1, "{}: {} objects", view.label, est.objects.len());
        let e = fit_errors(&est.objects[0].superquadric, &view.scene.objects[0]);
        eprintln!(
            "{:<26} axes {:4.1} mm  centre {:4.1} mm  yaw {:>5}  surface {:4.1} mm",
            view.label,
            e.axes_m * 1e3,
            e.center_m * 1e3,
            e.yaw_rad.map_or("-".into(), |y| format!("{:.2}", y.to_degrees())),
            e.surface_m * 1e3
        );
        axes += e.axes_m;
        centre += e.center_m;
        if let Some(y) = e.yaw_rad {
            yaw += y;
            yaw_n += 1;
        }
        worst = worst.max(e.surface_m);
    }
    let n = views.len() as f64;
    let (axes, centre, yaw) = (axes / n, centre / n, (yaw / yaw_n as f64).to_degrees());
    eprintln!(
        "mean axes {:.2} mm, centre {:.2} mm, yaw {yaw:.2} deg over {yaw_n}, worst surface {:.1} mm",
        axes * 1e3,
        centre * 1e3,
        worst * 1e3
    );
    assert!(yaw_n >= 24, "yaw judged on {yaw_n} views only");
    assert!(axes <= 0.002, "mean semi-axis error {axes}");
    assert!(centre <= 0.005, "mean centre error {centre}");
    assert!(yaw <= 1.5, "mean yaw error {yaw} deg");
    assert!(worst <= 0.020, "worst surface distance {worst}");
}
