use gazepick_core::estimate::{estimate_scene, plane_frame, EstimateOptions};
use gazepick_core::hull::{convex_hull, min_area_rect};
use gazepick_core::pcd::read_pcd;
fn main() {
    let scene = read_pcd(&std::fs::read("../shared/data/pcl/milk_cartoon_all_small_clorox.pcd").unwrap()).unwrap();
    let milk = read_pcd(&std::fs::read("../shared/data/pcl/milk.pcd").unwrap()).unwrap();
    let est = estimate_scene(&scene, &EstimateOptions::default()).unwrap();
    let pfi = plane_frame(&est.plane.plane, scene.sensor_origin);
    let q: Vec<glam::DVec3> =
        milk.points.iter().filter(|p| p.is_finite()).map(|p| pfi.transform_point3(p.as_dvec3())).collect();
    let mut h: Vec<f64> = q.iter().map(|p| p.z).collect();
    h.sort_by(f64::total_cmp);
    println!(
        "milk pts {} height min {:.3} p50 {:.3} p99 {:.3} p995 {:.3} max {:.3}",
        q.len(),
        h[0],
        h[h.len() / 2],
        h[h.len() * 99 / 100],
        h[h.len() * 995 / 1000],
        h[h.len() - 1]
    );
    for band in [0.0, 0.012, 0.03] {
        let foot: Vec<glam::DVec2> = q.iter().filter(|p| p.z > band).map(|p| p.truncate()).collect();
        let r = min_area_rect(&convex_hull(&foot)).unwrap();
        println!("band>{band}: rect sides {:.3} {:.3}", 2.0 * r.half.x, 2.0 * r.half.y);
    }
}
