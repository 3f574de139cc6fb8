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

/// A jar on a milk carton behind a cereal box: from the demo's eye the box hides the carton
/// whole and the jar's top shows over it; turned by `deg`, the carton is seen beside the box.
fn hidden_stack(deg: f64) -> (SyntheticScene, [Superquadric; 2]) {
    let mut s = demo_scene();
    let h = s.table_height_m;
    let (a, e) = table1("cereal1").expect("cereal1");
    let cereal = Superquadric::upright(a, e, DVec3::new(0.8, 0.0, h + a[2]), std::f64::consts::FRAC_PI_2);
    let (a, e) = table1("milk1").expect("milk1");
    let carton = Superquadric::upright(a, e, DVec3::new(0.97, 0.07, h + a[2]), 0.2);
    let top = h + 2.0 * a[2];
    let (a, e) = table1("jam1").expect("jam1");
    let jar = Superquadric::upright(a, e, DVec3::new(0.97, 0.07, top + a[2]), 0.0);
    s.objects = vec![cereal, carton, jar];
    s.names = ["cereal1", "milk1", "jam1"].iter().map(|n| n.to_string()).collect();
    let target = DVec3::new(0.85, 0.0, h);
    let eye = DVec3::new(0.1, 0.0, 1.25);
    let turned = target + DQuat::from_rotation_z(deg.to_radians()) * (eye - target);
    s.base_from_camera = look_at(turned, target).expect("pose");
    (s, [carton, jar])
}

/// Fused with stacks split, views `(deg, stamp)` in that order of arrival.
fn fused_stack(order: &[(f64, i64)]) -> Fusion {
    let mut opts = FusionOptions::default();
    opts.estimate.stacks.enabled = true;
    let mut f = Fusion::new(opts).expect("options");
    for &(deg, stamp) in order {
        let cloud = render_cloud(&hidden_stack(deg).0, stamp as u64).expect("cloud");
        f.add_view(stamp, cloud, &|| 0.0).expect("view");
    }
    f
}

/// The first view sees the jar's top over the box and nothing of the carton: one object from
/// the table up to the jar's top. The view turned one way sees the carton beside the box, the
/// jar on it: the track is split at the carton's top, in every view; the view turned the other
/// way sees them merged again, and its part is shared between the two tracks.
#[test]
fn a_later_view_that_sees_a_stack_splits_the_track() {
    let (_, [carton, jar]) = hidden_stack(0.0);
    let one = fused_stack(&[(0.0, 1)]).estimate_in(1).expect("held");
    assert_eq!(one.objects.len(), 2, "the box and the merged stack");
    assert!(error_of(&one, &jar) > 0.03, "merged: {:.1} mm", error_of(&one, &jar) * 1e3);
    for order in [&[(0.0, 1), (-30.0, 2)][..], &[(0.0, 1), (-30.0, 2), (30.0, 3)]] {
        let est = fused_stack(order).estimate_in(1).expect("held");
        assert_eq!(est.objects.len(), 3, "{} views", order.len());
        let (ec, ej) = (error_of(&est, &carton), error_of(&est, &jar));
        assert!(ec < 0.006 && ej < 0.006, "{} views: carton {:.1} mm, jar {:.1} mm", order.len(), ec * 1e3, ej * 1e3);
        let on = est.nearest(jar.center_m).and_then(|e| e.supported_by);
        assert_eq!(on, est.nearest(carton.center_m).map(|e| e.id), "the jar stands on the carton");
        // The first view's points of the merged object are the jar's now (the carton was hidden).
        let jar_in_first = est.nearest(jar.center_m).map_or(0, |e| e.indices.len());
        assert!(jar_in_first > 1000, "{jar_in_first} of the first view's points");
    }
    let three = fused_stack(&[(0.0, 1), (-30.0, 2), (30.0, 3)]).estimate_in(1).expect("held");
    let shuffled = fused_stack(&[(30.0, 3), (-30.0, 2), (0.0, 1)]).estimate_in(1).expect("held");
    assert_same_objects(&three, &shuffled);
}
