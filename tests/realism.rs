//! `gazepick realism` end to end: the real PCL frame against generated scenes, the fit, a
//! depth PNG with its camera info (issue 28).

use gazepick_core::base::cloud::{DepthData, DepthImage};
use serde_json::Value;

mod common;
use common::{fails_with, gazepick, shared_data, stdout_json};

/// `gazepick realism` on the real PCL frame against generated scenes (issue 28): the figures
/// measured on 2026-12-18 come back; the clean sensor is cleaner than the real one, the `xtion`
/// preset is within the issue's targets of it on 20 seeded scenes; `--fit` finds the physical
/// layout's baselines and writes a block a spec takes.
#[test]
fn realism_measures_the_real_frame_and_generated_ones() {
    let Some(dir) = shared_data("pcl", "milk_cartoon_all_small_clorox.pcd") else { return };
    let pcd = dir.join("milk_cartoon_all_small_clorox.pcd");
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let clean = root.join("scenes/occlusion200-clean.toml");
    let xtion = root.join("scenes/occlusion200.toml");
    let measure = |spec: &std::path::Path, count: &str| {
        let run = gazepick(&[
            "realism",
            pcd.to_str().unwrap_or_default(),
            "--spec",
            spec.to_str().unwrap_or_default(),
            "--count",
            count,
            "--json",
        ]);
        assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
        stdout_json(&run)
    };
    let out = measure(&clean, "2");
    let rows = &out["frames"];
    let f = |i: usize, k: &str| rows[i]["realism"][k].as_f64().unwrap_or(f64::NAN);
    // The real Kinect-class frame: 78.6 % valid, 89.7 % over the table; the registration
    // border; bands beside object edges on both sides, the far-left (projector) ones wider.
    assert!((f(0, "valid_fraction") - 0.786).abs() < 0.005, "{}", rows[0]);
    assert!((f(0, "table_region_valid_fraction") - 0.897).abs() < 0.01, "{}", rows[0]);
    // Inside the registration border (the table's region of the real frame reaches into it).
    assert!((f(0, "registered_region_valid_fraction") - 0.924).abs() < 0.01, "{}", rows[0]);
    assert_eq!(rows[0]["realism"]["border_px"], serde_json::json!([23, 20, 33, 17]));
    let edge = |r: &Value, side: &str| r["realism"][side]["object_edges"]["median_gap_px"].as_f64().unwrap_or(f64::NAN);
    assert_eq!((edge(&rows[0], "far_left"), edge(&rows[0], "far_right")), (5.0, 3.0), "{}", rows[0]);
    assert!(rows[0]["realism"]["plane_noise"].as_array().is_some_and(|b| b.len() >= 3), "{}", rows[0]);
    // The clean sensor: cleaner than the real one.
    for i in [1, 2] {
        assert!(f(i, "valid_fraction") > 0.95, "{}", rows[i]);
    }
    // The realistic Xtion on its 20 tuning scenes: valid fraction within 5 points, object-edge
    // bands within 1 px of the real frame's on each side.
    let out = measure(&xtion, "20");
    let mean = &out["generated_mean"];
    let m = |k: &str| mean[k].as_f64().unwrap_or(f64::NAN);
    assert!((m("valid_fraction") - 0.786).abs() < 0.05, "{mean}");
    assert!((m("far_left_object_edge_gap_px") - 5.0).abs() <= 1.0, "{mean}");
    assert!((m("far_right_object_edge_gap_px") - 3.0).abs() <= 1.0, "{mean}");
    // Like content: the table's region inside the registration border within 5 points; the
    // plane's noise (robust: the real floor's offsets and the simulated table's front face are
    // not noise) within 25 % in each band from 0.4 to 1.6 m.
    assert!((m("registered_region_valid_fraction") - f(0, "registered_region_valid_fraction")).abs() < 0.05, "{mean}");
    let real_bands = out["frames"][0]["realism"]["plane_noise"].as_array().cloned().unwrap_or_default();
    let generated_bands = mean["plane_noise"].as_array().cloned().unwrap_or_default();
    let mut compared = 0;
    for real in real_bands.iter().filter(|b| b["to_m"].as_f64().is_some_and(|t| t < 1.7)) {
        let from = real["from_m"].as_f64();
        let generated = generated_bands.iter().find(|b| b["from_m"].as_f64() == from).expect("the band is generated");
        let ratio =
            generated["robust_mm"].as_f64().unwrap_or(f64::NAN) / real["robust_mm"].as_f64().unwrap_or(f64::NAN);
        assert!((ratio - 1.0).abs() <= 0.25, "{real} against {generated}");
        compared += 1;
    }
    assert_eq!(compared, 4, "{real_bands:?}");
    // --fit: the baselines of a Kinect v1's layout (projector 5 cm, IR camera 2.5 cm from the
    // colour camera), within 10 %; into a new file a spec takes, never over an existing one.
    let tmp = tempfile::tempdir().expect("tmp");
    let block = tmp.path().join("sensor.toml");
    let fit = |out: &std::path::Path| {
        gazepick(&["realism", pcd.to_str().unwrap_or_default(), "--fit", "--out", out.to_str().unwrap_or_default()])
    };
    let run = fit(&block);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let text = std::fs::read_to_string(&block).expect("block");
    let spec: gazepick_sim::spec::SceneSpec =
        gazepick_sim::spec::SceneSpec::parse(&text, "sensor.toml").expect("the block is a spec");
    let s = &spec.sensor;
    assert!((s.shadow_baseline_m - 0.05).abs() < 0.005, "{text}");
    assert!((s.occlusion_baseline_m - 0.025).abs() < 0.0025 + 0.002, "{text}");
    assert_eq!(s.border_px, [23, 20, 33, 17]);
    // The frame's own table regenerated through the fitted noise: within 25 % in every band.
    let run = gazepick(&["realism", pcd.to_str().unwrap_or_default(), "--fit", "--json"]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let noise = &stdout_json(&run)["fit"]["noise"];
    let bands = noise["bands_mm"].as_array().cloned().unwrap_or_default();
    assert!(bands.len() >= 4, "{noise}");
    for b in &bands {
        let (real, regenerated) = (b[2].as_f64().unwrap_or(f64::NAN), b[3].as_f64().unwrap_or(f64::NAN));
        assert!((regenerated / real - 1.0).abs() <= 0.25, "{noise}");
    }
    let again = fit(&block);
    assert!(!again.status.success() && String::from_utf8_lossy(&again.stderr).contains("exists"));
    assert_eq!(std::fs::read_to_string(&block).expect("block"), text, "the first fit is kept");
    frame_as_png_gives_the_same_figures(&pcd, f(0, "valid_fraction"));
    fails_with(&["realism", "/nonexistent.pcd"], &["/nonexistent.pcd"]);
    fails_with(&["realism", pcd.to_str().unwrap_or_default(), "--fit", "--preset", "kinect9"], &["kinect9"]);
}

/// The real frame as a depth PNG with its camera info: the same figures as the PCD.
fn frame_as_png_gives_the_same_figures(pcd: &std::path::Path, valid_fraction: f64) {
    let frame = gazepick_core::io::log::RobotFrame::from_organized_cloud(
        &gazepick_core::io::pcd::read_pcd(&std::fs::read(pcd).expect("read")).expect("pcd"),
        "pcd",
    )
    .expect("frame");
    let mm: Vec<u16> = (0..frame.depth.width_px as usize * frame.depth.height_px as usize)
        .map(|i| frame.depth.depth_m(i).map_or(0, |z| (z * 1000.0).round() as u16))
        .collect();
    let tmp = tempfile::tempdir().expect("tmp");
    let png = tmp.path().join("depth.png");
    let png_bytes = DepthImage::new(frame.depth.width_px, frame.depth.height_px, DepthData::Millimetres(mm))
        .expect("img")
        .to_png_mm()
        .expect("png");
    std::fs::write(&png, png_bytes).expect("write");
    let c = frame.camera;
    let info = tmp.path().join("ci.json");
    std::fs::write(
        &info,
        format!(
            r#"{{"width":{},"height":{},"distortion_model":"plumb_bob","d":[0,0,0,0,0],"k":[{},0,{},0,{},{},0,0,1]}}"#,
            c.width_px, c.height_px, c.fx, c.cx, c.fy, c.cy
        ),
    )
    .expect("write");
    let run = gazepick(&[
        "realism",
        png.to_str().unwrap_or_default(),
        "--camera-info",
        info.to_str().unwrap_or_default(),
        "--json",
    ]);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let as_png = stdout_json(&run);
    let valid = as_png["frames"][0]["realism"]["valid_fraction"].as_f64().unwrap_or(f64::NAN);
    assert!((valid - valid_fraction).abs() < 1e-9, "{as_png}");
    fails_with(&["realism", png.to_str().unwrap_or_default()], &["--camera-info"]);
}
