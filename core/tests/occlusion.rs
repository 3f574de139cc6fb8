//! Partial occlusion: a box standing behind another object that hides up to half of it from
//! the camera, at several lateral offsets and yaws. The hidden part must not bias the rear
//! object's fit much, and the rays to the occluder must not cut into it. The hardest case here,
//! sugar1 48 % hidden behind a milk carton with part of its top cut off, ends 16 mm off in the
//! centre (nothing sees its far half); the mean stays under 3 mm.

use gazepick_core::base::camera::CameraModel;
use gazepick_core::robot::estimate::{estimate_scene, EstimateOptions};
use gazepick_core::robot::superquadric::Superquadric;
use gazepick_core::robot::synthetic::{fit_errors, ids, look_at, render_cloud, table1, Room, SyntheticScene};
use glam::{DAffine3, DVec2, DVec3};

fn scene(rear: &str, front: &str, offset_m: f64, yaw_rad: f64) -> SyntheticScene {
    let (ar, er) = table1(rear).expect("rear");
    let (af, ef) = table1(front).expect("front");
    let objects = vec![
        Superquadric::upright(ar, er, DVec3::new(0.97, offset_m, ar[2]), yaw_rad),
        Superquadric::upright(af, ef, DVec3::new(0.76, 0.0, af[2]), 0.4),
    ];
    let eye = DVec3::new(0.1, 0.0, 0.45);
    SyntheticScene {
        table_height_m: 0.0,
        table_center_m: DVec2::new(0.9, 0.0),
        table_half_m: DVec2::new(0.5, 0.6),
        objects,
        names: vec![rear.into(), front.into()],
        camera: CameraModel::xtion(),
        base_from_camera: look_at(eye, DVec3::new(0.85, 0.0, 0.05)).unwrap_or(DAffine3::IDENTITY),
        noise_scale: 1.0,
        room: Some(Room::around_table(0.0, 0.75)),
    }
}

/// Fraction of the rear object's pixels that the front one hides.
fn hidden_fraction(s: &SyntheticScene) -> f64 {
    let all = s.render(0).expect("render").ids;
    let mut alone = s.clone();
    alone.objects.truncate(1);
    let solo = alone.render(0).expect("render").ids;
    let rear = ids::OBJECT0;
    let seen_alone = solo.iter().filter(|&&i| i == rear).count();
    let seen = all.iter().filter(|&&i| i == rear).count();
    1.0 - seen as f64 / seen_alone.max(1) as f64
}

#[test]
fn a_box_partly_hidden_behind_another_object_is_still_fitted() {
    let (mut centre, mut axes, mut n, mut worst) = (0.0, 0.0, 0, 0.0f64);
    let mut hidden_max = 0.0f64;
    let mut well_hidden = 0;
    for (k, (rear, front)) in
        [("cereal1", "milk1"), ("cereal2", "sugar2"), ("milk1", "sugar1"), ("sugar1", "milk1")].into_iter().enumerate()
    {
        for (j, (offset, yaw)) in [(0.06, 0.3), (0.08, 1.2), (-0.08, 2.0)].into_iter().enumerate() {
            let s = scene(rear, front, offset, yaw);
            let hidden = hidden_fraction(&s);
            hidden_max = hidden_max.max(hidden);
            well_hidden += usize::from(hidden > 0.25);
            let cloud = render_cloud(&s, 10 * k as u64 + j as u64).expect("render");
            let est = estimate_scene(&cloud, &EstimateOptions::default()).expect("estimate");
            assert_eq!(est.objects.len(), 2, "{rear} behind {front}: {} objects", est.objects.len());
            let gt = &s.objects[0];
            let o = est.nearest(gt.center_m).expect("objects");
            let e = fit_errors(&o.superquadric, gt);
            eprintln!(
                "{rear:<8} behind {front:<13} offset {offset:+.2} yaw {yaw:.1}: {:3.0} % hidden, centre {:4.1} mm, axes {:4.1} mm, surface {:4.1} mm",
                hidden * 100.0,
                e.center_m * 1e3,
                e.axes_m * 1e3,
                e.surface_m * 1e3
            );
            centre += e.center_m;
            axes += e.axes_m;
            worst = worst.max(e.surface_m);
            n += 1;
        }
    }
    let (centre, axes) = (centre / n as f64, axes / n as f64);
    eprintln!(
        "mean centre {:.2} mm, axes {:.2} mm, worst surface {:.1} mm, up to {:.0} % hidden",
        centre * 1e3,
        axes * 1e3,
        worst * 1e3,
        hidden_max * 100.0
    );
    assert!(well_hidden >= n / 2, "the scenes must really occlude: {well_hidden} of {n} over 25 %");
    assert!(centre <= 0.005 && axes <= 0.003 && worst <= 0.01, "centre {centre} axes {axes} worst {worst}");
}
