//! Run the stage on the PCL tabletop frame in ../shared/data/pcl and print what it finds.
use gazepick_core::estimate::{estimate_scene_timed, EstimateOptions};
use gazepick_core::pcd::read_pcd;
fn main() {
    let path = std::env::args().nth(1).unwrap_or_else(|| "../shared/data/pcl/milk_cartoon_all_small_clorox.pcd".into());
    let bytes = std::fs::read(&path).expect("read");
    let cloud = read_pcd(&bytes).expect("pcd");
    let mut opts = EstimateOptions::default();
    opts.within_table_hull = std::env::var("HULL").is_ok();
    let start = std::time::Instant::now();
    let n: usize = std::env::var("N").ok().and_then(|s| s.parse().ok()).unwrap_or(1);
    let mut est = None;
    for _ in 0..n {
        est = Some(estimate_scene_timed(&cloud, &opts, &|| start.elapsed().as_secs_f64() * 1e3).expect("estimate"));
    }
    let est = est.expect("ran");
    println!("plane {:?} inliers {} timing {:?}", est.plane.plane, est.plane.inliers, est.timing);
    for o in &est.objects {
        let s = &o.superquadric;
        println!(
            "{} pts {} c {:.3?} size {:.3?} shape {:.2?} top {:.3} rms {:.4}",
            o.id, o.points, s.center_m, s.size_m, s.shape, o.height_m, o.rms_m
        );
    }
}
