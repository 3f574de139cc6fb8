//! The fusion against the single view and across arrival orders, on the synthetic table.

use super::*;
use crate::robot::estimate::estimate_scene;
use crate::robot::superquadric::{surface_distance, Superquadric};
use crate::robot::synthetic::{demo_scene, look_at, render_cloud, table1, SyntheticScene};
use glam::DQuat;

/// The demo table with sugar1 mostly behind cereal1, seen from the demo's eye turned by
/// `deg` about the vertical through the table's middle.
fn hidden_sugar(deg: f64) -> SyntheticScene {
    let mut s = demo_scene();
    let h = s.table_height_m;
    let (a, e) = table1("cereal1").expect("cereal1");
    s.objects[0] = Superquadric::upright(a, e, DVec3::new(0.85, 0.0, h + a[2]), std::f64::consts::FRAC_PI_2);
    let (a, e) = table1("sugar1").expect("sugar1");
    s.objects[1] = Superquadric::upright(a, e, DVec3::new(1.0, 0.12, h + a[2]), 0.3);
    let target = DVec3::new(0.85, 0.03, h);
    let eye = DVec3::new(0.1, 0.0, 1.25);
    let turned = target + DQuat::from_rotation_z(deg.to_radians()) * (eye - target);
    s.base_from_camera = look_at(turned, target).expect("pose");
    s
}

fn error_of(est: &SceneEstimate, truth: &Superquadric) -> f64 {
    est.nearest(truth.center_m).map_or(f64::INFINITY, |e| surface_distance(&e.superquadric, truth, 1500))
}

fn fused(order: &[(f64, i64)]) -> (Fusion, SceneEstimate) {
    let mut f = Fusion::new(FusionOptions::default()).expect("options");
    for &(deg, stamp) in order {
        let cloud = render_cloud(&hidden_sugar(deg), stamp as u64).expect("cloud");
        f.add_view(stamp, cloud, &|| 0.0).expect("view");
    }
    let est = f.estimate_in(1).expect("first view held");
    (f, est)
}

#[test]
fn one_view_fused_is_the_single_view_estimate() {
    let cloud = render_cloud(&hidden_sugar(0.0), 1).expect("cloud");
    let single = estimate_scene(&cloud, &EstimateOptions::default()).expect("estimate");
    let (_, est) = fused(&[(0.0, 1)]);
    assert_same_objects(&single, &est);
}

/// The same objects, superquadric and point indices alike.
fn assert_same_objects(a: &SceneEstimate, b: &SceneEstimate) {
    assert_eq!(a.objects.len(), b.objects.len());
    for (a, b) in a.objects.iter().zip(&b.objects) {
        assert_eq!(a.superquadric, b.superquadric);
        assert_eq!(a.indices, b.indices);
    }
}

#[test]
fn turned_views_refine_the_hidden_object_and_order_does_not_matter() {
    let scene = hidden_sugar(0.0);
    let sugar = scene.objects[1];
    let (_, one) = fused(&[(0.0, 1)]);
    let (f, three) = fused(&[(0.0, 1), (-25.0, 2), (25.0, 3)]);
    let (e1, e3) = (error_of(&one, &sugar), error_of(&three, &sugar));
    eprintln!("hidden sugar: {:.2} mm in one view, {:.2} mm in three", e1 * 1e3, e3 * 1e3);
    assert!(e3 < 0.6 * e1, "hidden sugar: {:.1} mm in one view, {:.1} mm in three", e1 * 1e3, e3 * 1e3);
    // Every object still found, none twice.
    assert_eq!(three.objects.len(), scene.objects.len(), "{:?}", f.views_per_object());
    for o in &scene.objects {
        let e = error_of(&three, o);
        assert!(e < 0.006, "{:.1} mm for {o:?}", e * 1e3);
    }
    let (_, shuffled) = fused(&[(25.0, 3), (0.0, 1), (-25.0, 2)]);
    assert_same_objects(&three, &shuffled);
}

#[test]
fn views_beyond_the_limit_drop_the_oldest_and_bad_options_are_errors() {
    let opts = FusionOptions { max_views: 2, ..FusionOptions::default() };
    let mut f = Fusion::new(opts).expect("options");
    for (deg, stamp) in [(0.0, 1), (-25.0, 2), (25.0, 3)] {
        let folded = f.add_view(stamp, render_cloud(&hidden_sugar(deg), 7).expect("cloud"), &|| 0.0).expect("view");
        assert_eq!(folded.rebuilt, stamp == 3);
    }
    assert_eq!(f.stamps_ns(), vec![2, 3]);
    assert!(f.estimate_in(1).is_none());
    assert!(matches!(
        Fusion::new(FusionOptions { max_views: 0, ..FusionOptions::default() }),
        Err(Error::BadOption { name: "max_views", .. })
    ));
}
