//! Run the robot-side stage on a PCD file and print the plane and every object.
//!
//! ```sh
//! cargo run --release -p gazepick-core --example estimate_pcd -- ../shared/data/pcl/milk_cartoon_all_small_clorox.pcd
//! ```
use gazepick_core::io::pcd::read_pcd;
use gazepick_core::robot::estimate::{estimate_scene, EstimateOptions};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args().nth(1).ok_or("usage: estimate_pcd FILE.pcd")?;
    let cloud = read_pcd(&std::fs::read(&path)?)?;
    let est = estimate_scene(&cloud, &EstimateOptions::default())?;
    println!("plane {:?}, {} inliers", est.plane.plane, est.plane.inliers);
    for o in &est.objects {
        let s = &o.superquadric;
        println!(
            "object {}: {} points, centre {:.3?} m, size {:.3?} m, shape {:.2?}, top {:.3} m",
            o.id, o.points, s.center_m, s.size_m, s.shape, o.height_m
        );
    }
    Ok(())
}
