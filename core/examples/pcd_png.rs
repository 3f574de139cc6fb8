//! Write the colours of an organized PCD as a PNG, with cluster ids tinted (debug aid).
use gazepick_core::estimate::{estimate_scene, EstimateOptions};
use gazepick_core::pcd::read_pcd;
fn main() {
    let args: Vec<String> = std::env::args().collect();
    let cloud = read_pcd(&std::fs::read(&args[1]).expect("read")).expect("pcd");
    let est = estimate_scene(&cloud, &EstimateOptions { within_table_hull: false, ..Default::default() }).expect("est");
    let (w, h) = (cloud.width, cloud.height);
    let mut rgb: Vec<u8> = cloud.colors.clone().expect("colours").into_iter().flatten().collect();
    let tints = [
        [255u8, 0, 0],
        [0, 255, 0],
        [0, 0, 255],
        [255, 255, 0],
        [255, 0, 255],
        [0, 255, 255],
        [255, 128, 0],
        [128, 0, 255],
    ];
    for o in &est.objects {
        for &i in &o.indices {
            let t = tints[o.id % tints.len()];
            for c in 0..3 {
                let v = &mut rgb[i as usize * 3 + c];
                *v = ((*v as u16 + t[c] as u16) / 2) as u8;
            }
        }
        println!("id {} tint {:?} points {}", o.id, tints[o.id % tints.len()], o.points);
    }
    let f = std::fs::File::create(&args[2]).expect("out");
    let mut e = png::Encoder::new(f, w, h);
    e.set_color(png::ColorType::Rgb);
    e.set_depth(png::BitDepth::Eight);
    e.write_header().expect("hdr").write_image_data(&rgb).expect("write");
}
