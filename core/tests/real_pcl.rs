//! The real PCL tabletop frame (`../shared/data/pcl/`, Kinect-class 640x480, camera coordinates):
//! floor found, the three standing objects one cluster each, and the carton measured against
//! `milk.pcd`, which holds exactly the carton's points.

use std::path::PathBuf;

use gazepick_core::io::pcd::read_pcd;
use gazepick_core::robot::estimate::{estimate_scene, plane_frame, EstimateOptions, ObjectEstimate};
use gazepick_core::robot::hull::{convex_hull, min_area_rect};
use glam::{DVec2, Vec3};

/// `../shared/data`, or `GAZEPICK_SHARED_DATA`. Absent data fails under CI and is reported loudly
/// elsewhere (a user's clone has no `../shared`).
fn shared_data() -> Option<PathBuf> {
    let dir = std::env::var_os("GAZEPICK_SHARED_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data"));
    if dir.join("pcl/milk.pcd").is_file() {
        return Some(dir);
    }
    let msg = format!("real-data test NOT RUN: {} is missing (set GAZEPICK_SHARED_DATA)", dir.display());
    assert!(std::env::var_os("CI").is_none(), "{msg}");
    eprintln!("\n*** {msg} ***\n");
    None
}

fn load(dir: &std::path::Path, name: &str) -> gazepick_core::base::cloud::PointCloud {
    let path = dir.join("pcl").join(name);
    let bytes = std::fs::read(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    read_pcd(&bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

#[test]
fn pcl_tabletop_floor_clusters_and_carton() {
    check_tabletop(&EstimateOptions::default());
}

/// Splitting stacks on (`estimate --split-stacks`): nothing in the real tabletop stands on
/// anything, and the carton's gable top, a dense layer with something above it (split off its
/// body before the walls test), stays on its carton.
#[test]
fn pcl_tabletop_with_stack_splitting_is_the_same_tabletop() {
    let mut opts = EstimateOptions::default();
    opts.stacks.enabled = true;
    check_tabletop(&opts);
    let Some(dir) = shared_data() else { return };
    let scene = load(&dir, "milk_cartoon_all_small_clorox.pcd");
    let split = estimate_scene(&scene, &opts).expect("estimate");
    let whole = estimate_scene(&scene, &EstimateOptions::default()).expect("estimate");
    assert!(split.objects.iter().all(|o| o.supported_by.is_none()));
    assert_eq!(split.objects.len(), whole.objects.len());
}

fn check_tabletop(opts: &EstimateOptions) {
    let Some(dir) = shared_data() else { return };
    let scene = load(&dir, "milk_cartoon_all_small_clorox.pcd");
    let milk = load(&dir, "milk.pcd");
    assert_eq!((scene.width, scene.height), (640, 480));
    assert_eq!(milk.points.len(), 13_704);
    assert!(scene.colors.is_some(), "rgba decoded");

    let est = estimate_scene(&scene, opts).expect("estimate");
    // The floor: most of the frame, seen from above (camera at the origin is on the normal's side).
    let plane = est.plane.plane;
    assert!(est.plane.inliers > 30_000, "floor inliers {}", est.plane.inliers);
    assert!(plane.height_m(Vec3::ZERO) > 0.3, "camera above the floor: {plane:?}");

    // The carton's cluster: the one holding most of milk.pcd's points (identical coordinates).
    let key = |p: &Vec3| (p.x.to_bits(), p.y.to_bits(), p.z.to_bits());
    let milk_set: std::collections::BTreeSet<_> = milk.points.iter().filter(|p| p.is_finite()).map(key).collect();
    let share =
        |o: &ObjectEstimate| o.indices.iter().filter(|&&i| milk_set.contains(&key(&scene.points[i as usize]))).count();
    let carton = est.objects.iter().max_by_key(|o| share(o)).expect("objects");
    let held = share(carton);
    assert!(
        held as f64 >= 0.95 * milk_set.len() as f64,
        "carton cluster holds {held} of {} milk points",
        milk_set.len()
    );
    assert!(
        carton.points as f64 <= 1.1 * milk_set.len() as f64,
        "carton merged with something: {} points",
        carton.points
    );
    for o in &est.objects {
        if o.id != carton.id {
            assert!(share(o) < 100, "carton split: cluster {} holds {} milk points", o.id, share(o));
        }
    }

    // The detergent bottle and the bleach jug: the two other large clusters, each whole.
    let mut big: Vec<&ObjectEstimate> = est.objects.iter().filter(|o| o.id != carton.id && o.points > 5000).collect();
    big.sort_by_key(|o| o.points);
    assert_eq!(
        big.len(),
        2,
        "expected detergent + jug besides the carton, got {:?}",
        est.objects.iter().map(|o| o.points).collect::<Vec<_>>()
    );
    let pfi = plane_frame(&plane, scene.sensor_origin);
    for b in &big {
        // A sane fit: it explains the points (RMS under 1 cm) and its footprint is not smaller
        // than the part of the object the camera saw (the minimum-area rectangle of the points).
        let foot: Vec<DVec2> =
            b.indices.iter().map(|&i| pfi.transform_point3(scene.points[i as usize].as_dvec3()).truncate()).collect();
        let seen = min_area_rect(&convex_hull(&foot)).expect("rect");
        let s = &b.superquadric_in_plane;
        eprintln!(
            "cluster {} ({} points): fit sides {:.3} x {:.3} m, seen {:.3} x {:.3} m, rms {:.4} m",
            b.id,
            b.points,
            2.0 * s.size_m[0],
            2.0 * s.size_m[1],
            2.0 * seen.half.x,
            2.0 * seen.half.y,
            b.rms_m
        );
        assert!(b.rms_m < 0.01, "cluster {}: rms {}", b.id, b.rms_m);
        assert!(
            s.size_m[0] >= 0.8 * seen.half.x && s.size_m[1] >= 0.8 * seen.half.y,
            "cluster {}: fit smaller than seen",
            b.id
        );
        // No split: no other cluster of any size within 10 cm of its centre on the floor.
        for o in &est.objects {
            if o.id != b.id {
                let d = (o.superquadric_in_plane.center_m - b.superquadric_in_plane.center_m).truncate().length();
                assert!(d > 0.10, "cluster {} is {d:.3} m from cluster {}: a split?", o.id, b.id);
            }
        }
    }

    // Carton shape against milk.pcd measured on the fitted floor.
    let q: Vec<_> = milk.points.iter().filter(|p| p.is_finite()).map(|p| pfi.transform_point3(p.as_dvec3())).collect();
    let mut h: Vec<f64> = q.iter().map(|p| p.z).collect();
    h.sort_by(f64::total_cmp);
    let top_measured = h[(h.len() - 1) * 995 / 1000]; // robust top (99.5th percentile)
    let foot: Vec<DVec2> = q.iter().map(|p| p.truncate()).collect();
    let rect = min_area_rect(&convex_hull(&foot)).expect("rect");
    let sides_measured = [2.0 * rect.half.x, 2.0 * rect.half.y];
    let s = &carton.superquadric_in_plane;
    let sides_fit = [2.0 * s.size_m[0], 2.0 * s.size_m[1]];
    eprintln!(
        "carton: top fit {:.3} m vs measured {top_measured:.3} m; sides fit {:.3?} vs measured {:.3?}",
        carton.height_m, sides_fit, sides_measured
    );
    assert!((carton.height_m - top_measured).abs() <= 0.01, "height {} vs {top_measured}", carton.height_m);
    for k in 0..2 {
        assert!(
            (sides_fit[k] - sides_measured[k]).abs() <= 0.02,
            "side {k}: {} vs {}",
            sides_fit[k],
            sides_measured[k]
        );
    }
}

/// The organized cloud as a robot frame (what the browser demo does with a dropped PCD): the
/// fitted camera is the Kinect's (fx = fy = 525, c = (319.5, 239.5)), and the pipeline's robot
/// side (depth -> cloud -> estimate -> masks) finds the objects `estimate_scene` finds on the
/// cloud itself, where it finds them.
#[test]
fn pcl_cloud_as_a_robot_frame_runs_the_pipeline() {
    use gazepick_core::io::log::RobotFrame;
    use gazepick_core::pipeline::{robot_estimates, RunOptions};
    let Some(dir) = shared_data() else { return };
    let scene = load(&dir, "milk_cartoon_all_small_clorox.pcd");
    let frame = RobotFrame::from_organized_cloud(&scene, "milk_cartoon_all_small_clorox.pcd").expect("frame");
    let c = frame.camera;
    eprintln!("fitted camera: fx {} fy {} cx {} cy {}", c.fx, c.fy, c.cx, c.cy);
    assert!((c.fx - 525.0).abs() < 0.5 && (c.fy - 525.0).abs() < 0.5, "{c:?}");
    assert!((c.cx - 319.5).abs() < 0.5 && (c.cy - 239.5).abs() < 0.5, "{c:?}");
    assert_eq!(frame.rgb.as_ref().map(|i| (i.width, i.height)), Some((640, 480)));

    let direct = estimate_scene(&scene, &EstimateOptions::default()).expect("estimate");
    let (est, images, warnings) =
        robot_estimates(std::slice::from_ref(&frame), "pcd", &RunOptions::default(), &|| 0.0).expect("pipeline");
    assert_eq!((est.len(), images.len()), (1, 1));
    assert!(warnings.iter().any(|w| w.contains("camera frame")), "no-TF warning: {warnings:?}");
    let e = &est[0];
    assert_eq!(e.objects.len(), direct.objects.len(), "objects via the frame vs on the cloud");
    for o in &e.objects {
        let d = direct
            .objects
            .iter()
            .map(|n| n.superquadric.center_m.distance(o.superquadric.center_m))
            .fold(f64::INFINITY, f64::min);
        assert!(d < 0.005, "object {} is {d} m from the nearest direct estimate", o.id);
    }
    assert_eq!(e.masks.len(), e.objects.len(), "a mask per object");
}
