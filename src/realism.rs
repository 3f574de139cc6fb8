//! `gazepick realism`: how depth frames fail, real and simulated side by side
//! ([`gazepick_core::robot::realism`]): an organized PCD, a robot log's first frame, a depth PNG
//! with its camera info, and
//! generated scenes of a spec (before the sensor model is made like the real one, issue 28).

use std::path::PathBuf;

use anyhow::{Context, Result};
use gazepick_core::base::camera::CameraModel;
use gazepick_core::base::cloud::{DepthData, DepthImage};
use gazepick_core::base::file::{read_capped, MAX_IMAGE_BYTES, MAX_PCD_BYTES};
use gazepick_core::io::log::RobotFrame;
use gazepick_core::robot::realism::{measure, Realism, RealismOptions};
use serde_json::json;

/// `gazepick realism`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Real frames: organized `.pcd` files, `.mcap` robot logs (their first depth frame), or
    /// 16-bit depth PNGs in millimetres (with `--camera-info`).
    pub inputs: Vec<PathBuf>,
    /// The camera of the depth PNGs: ROS CameraInfo as JSON or YAML.
    #[arg(long)]
    pub camera_info: Option<PathBuf>,
    /// Also this many generated scenes of `--spec` (0: none).
    #[arg(long, default_value_t = 0)]
    pub count: usize,
    /// The spec of the generated scenes (default: the embedded scenes/default.toml).
    #[arg(long)]
    pub spec: Option<PathBuf>,
    /// Seed of the first generated scene.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
    /// Also draw each frame's depth into this new folder (`NN.png`, the rows' order; invalid
    /// pixels black): where a sensor fails, to look at.
    #[arg(long)]
    pub draw: Option<PathBuf>,
}

/// The depth and camera of a real input.
fn real_frame(path: &std::path::Path, camera_info: Option<&std::path::Path>) -> Result<(DepthImage, CameraModel)> {
    let name = path.display().to_string();
    let frame = match path.extension().and_then(|e| e.to_str()).map(str::to_ascii_lowercase).as_deref() {
        Some("pcd") => {
            let cloud = gazepick_core::io::pcd::read_pcd(&read_capped(path, MAX_PCD_BYTES, "PCD")?)
                .with_context(|| format!("reading PCD {name}"))?;
            RobotFrame::from_organized_cloud(&cloud, &name)?
        }
        Some("mcap") => crate::inputs::log_frame(path, None)?,
        Some("png") => {
            let info = camera_info.with_context(|| format!("{name}: a depth PNG needs --camera-info"))?;
            let camera = crate::inputs::load_camera_info(info)?;
            let depth = DepthImage::from_png_mm(&read_capped(path, MAX_IMAGE_BYTES, "depth PNG")?)
                .with_context(|| format!("reading depth PNG {name}"))?;
            if (depth.width_px, depth.height_px) != (camera.width_px, camera.height_px) {
                anyhow::bail!(
                    "{name} is {}x{} px but {} says {}x{}",
                    depth.width_px,
                    depth.height_px,
                    info.display(),
                    camera.width_px,
                    camera.height_px
                );
            }
            return Ok((depth, camera));
        }
        _ => anyhow::bail!("{name}: expected an organized .pcd, an .mcap robot log or a depth .png"),
    };
    Ok((frame.depth, frame.camera))
}

/// Measure every input and generated scene; print them side by side.
pub fn run(args: &Args) -> Result<()> {
    let opts = RealismOptions::default();
    let mut rows: Vec<(String, Realism)> = Vec::new();
    if let Some(dir) = &args.draw {
        // Refuses a folder that holds drawings already (`NN.png`).
        let drawing = |p: &std::path::Path| p.extension().is_some_and(|e| e == "png") && p.components().count() == 1;
        crate::output::OutputDir::prepare(dir, drawing, false)?;
    }
    let draw = |k: usize, depth: &DepthImage| -> Result<()> {
        let Some(dir) = &args.draw else { return Ok(()) };
        let mm: Vec<u16> = (0..depth.width_px as usize * depth.height_px as usize)
            .map(|i| depth.depth_m(i).map_or(0, |z| (z * 1000.0).round().clamp(1.0, 65535.0) as u16))
            .collect();
        let png = gazepick_sim::preview::png_rgb(
            depth.width_px,
            depth.height_px,
            &gazepick_sim::preview::depth_colors(&mm, 400, 3000),
        )?;
        let path = dir.join(format!("{k:02}.png"));
        std::fs::write(&path, png).with_context(|| format!("writing {}", path.display()))
    };
    for path in &args.inputs {
        let (depth, camera) = real_frame(path, args.camera_info.as_deref())?;
        draw(rows.len(), &depth)?;
        rows.push((path.display().to_string(), measure(&depth, &camera, &opts)?));
    }
    if args.count > 0 {
        let mut l = crate::generate::load(args.spec.as_deref(), None)?;
        for i in 0..args.count {
            let seed = gazepick_sim::scene::scene_seed(args.seed, i as u64);
            let scene = l.world.generate(&l.spec, &l.pool, seed)?;
            let camera = scene.layout.camera;
            let depth = DepthImage::new(camera.width_px, camera.height_px, DepthData::Millimetres(scene.depth_mm))?;
            draw(rows.len(), &depth)?;
            rows.push((format!("{} seed {seed}", l.spec_file), measure(&depth, &camera, &opts)?));
        }
    }
    if args.json {
        let v: Vec<_> = rows.iter().map(|(name, r)| json!({"input": name, "realism": r})).collect();
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    println!(
        "{:<48} {:>6} {:>6} | {:>22} | {:>22} | {:>7} | plane noise mm by range",
        "input", "valid", "table", "far right: n gap% med th", "far left: n gap% med th", "flying"
    );
    for (name, r) in &rows {
        let side = |s: &gazepick_core::robot::realism::Steps| {
            format!(
                "{:>5} {:>4.0} {:>4.1} {:>4.1}",
                s.count,
                100.0 * s.with_gap as f64 / s.count.max(1) as f64,
                s.median_gap_px,
                s.median_theory_px
            )
        };
        let noise: Vec<String> =
            r.plane_noise.iter().map(|b| format!("{:.1}-{:.1} m: {:.2}", b.from_m, b.to_m, b.rms_mm)).collect();
        println!(
            "{:<48} {:>5.1}% {:>5.1}% | {:>22} | {:>22} | {:>6.3}% | {}",
            name,
            100.0 * r.valid_fraction,
            100.0 * r.table_region_valid_fraction,
            side(&r.far_right),
            side(&r.far_left),
            100.0 * r.flying_fraction,
            noise.join(", ")
        );
    }
    Ok(())
}
