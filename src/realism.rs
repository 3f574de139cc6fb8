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
use gazepick_core::robot::realism::{measure, Realism, RealismOptions, Steps};
use gazepick_sim::sensor::fit::{fit_sensor, sensor_block, Fitted};
use gazepick_sim::spec::SensorSpec;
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
    /// Fit a sensor model to the first real input (shadow and occlusion baselines, edge
    /// fattening, border; the rest from `--preset`) and print its `[sensor]` block for a spec.
    #[arg(long)]
    pub fit: bool,
    /// The preset the fit starts from (`xtion`, `clean`, `d435`).
    #[arg(long, default_value = "xtion")]
    pub preset: String,
    /// Write the fitted `[sensor]` block to this new file instead of printing it.
    #[arg(long, requires = "fit")]
    pub out: Option<PathBuf>,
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
        _ if crate::inputs::is_log(path) => crate::inputs::log_frame(path, None)?,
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
    let mut first_real: Option<(DepthImage, CameraModel)> = None;
    for path in &args.inputs {
        let (depth, camera) = real_frame(path, args.camera_info.as_deref())?;
        draw(rows.len(), &depth)?;
        rows.push((path.display().to_string(), measure(&depth, &camera, &opts)?));
        first_real.get_or_insert((depth, camera));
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
    let generated: Vec<&Realism> = rows.iter().skip(args.inputs.len()).map(|(_, r)| r).collect();
    let mean = (!generated.is_empty()).then(|| RealismMean::of(&generated));
    let fitted = if args.fit { Some(fit(args, first_real.as_ref(), &rows)?) } else { None };
    if args.json {
        let v: Vec<_> = rows.iter().map(|(name, r)| json!({"input": name, "realism": r})).collect();
        let mut out = json!({"frames": v, "generated_mean": mean});
        if let Some((f, _)) = &fitted {
            let noise = f
                .noise
                .as_ref()
                .map(|n| json!({"axial_noise_m": n.axial_noise_m, "bands": n.bands, "residual": n.residual, "bands_mm": n.bands_mm}));
            out["fit"] = json!({"sensor": f.sensor, "noise": noise});
        }
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        print_table(&rows, mean.as_ref());
    }
    if let Some((f, block)) = fitted {
        match &args.out {
            Some(path) => {
                let inputs: Vec<&std::path::Path> = args.inputs.iter().map(PathBuf::as_path).collect();
                crate::output::check_output(path, &inputs)?;
                if path.exists() {
                    anyhow::bail!("--out {}: it exists; name a new file (a fit never replaces one)", path.display());
                }
                crate::output::write_atomic(path, |f| Ok(std::io::Write::write_all(f, block.as_bytes())?))?;
                eprintln!("wrote the fitted [sensor] block to {}", path.display());
            }
            None if !args.json => {
                let noise = f.noise.as_ref().map_or("noise: the preset's (no plane band to fit)".to_string(), |n| {
                    let bands: Vec<String> = n
                        .bands_mm
                        .iter()
                        .map(|[from, to, real, sim]| format!("{from:.1}-{to:.1} m {real:.2} -> {sim:.2}"))
                        .collect();
                    format!(
                        "noise over {} plane bands, {:.0} % RMS off; robust mm, real -> regenerated: {}",
                        n.bands,
                        100.0 * n.residual,
                        bands.join(", ")
                    )
                });
                println!(
                    "\n# fitted to {} (shadows, edge fattening, border; {noise}; the rest from --preset {})",
                    rows[0].0, args.preset
                );
                print!("{block}");
            }
            None => {}
        }
    }
    Ok(())
}

/// Fit the sensor to the first real input: the spec and its `[sensor]` block.
fn fit(args: &Args, first: Option<&(DepthImage, CameraModel)>, rows: &[(String, Realism)]) -> Result<(Fitted, String)> {
    let (Some((depth, camera)), Some((_, real))) = (first, rows.first()) else {
        anyhow::bail!("--fit needs a real input (a PCD, a log or a depth PNG)");
    };
    let base = SensorSpec::preset(&args.preset)
        .with_context(|| format!("--preset {:?}: one of {}", args.preset, SensorSpec::PRESETS.join(", ")))?;
    let f = fit_sensor(depth, camera, real, &base);
    let block = sensor_block(&f.sensor);
    Ok((f, block))
}

/// The mean of the generated scenes' figures.
#[derive(Debug, serde::Serialize)]
struct RealismMean {
    scenes: usize,
    valid_fraction: f64,
    table_region_valid_fraction: f64,
    registered_region_valid_fraction: f64,
    far_left_object_edge_gap_px: f64,
    far_right_object_edge_gap_px: f64,
    far_left_gap_slope: f64,
    far_right_gap_slope: f64,
    flying_fraction: f64,
    /// Per band, the means over the scenes that have it.
    plane_noise: Vec<BandMean>,
}

/// One range band's plane noise, averaged over the scenes that have it.
#[derive(Debug, Default, serde::Serialize)]
struct BandMean {
    from_m: f32,
    to_m: f32,
    rms_mm: f64,
    robust_mm: f64,
    mean_mm: f64,
    scenes: usize,
}

impl RealismMean {
    fn of(rows: &[&Realism]) -> Self {
        let mean = |f: &dyn Fn(&Realism) -> Option<f64>| {
            let v: Vec<f64> = rows.iter().filter_map(|r| f(r)).collect();
            v.iter().sum::<f64>() / v.len().max(1) as f64
        };
        let mut bands: Vec<BandMean> = Vec::new();
        for b in rows.iter().flat_map(|r| &r.plane_noise) {
            let i = match bands.iter().position(|x| x.from_m == b.from_m) {
                Some(i) => i,
                None => {
                    bands.push(BandMean { from_m: b.from_m, to_m: b.to_m, ..BandMean::default() });
                    bands.len() - 1
                }
            };
            let x = &mut bands[i];
            (x.rms_mm, x.robust_mm, x.mean_mm, x.scenes) =
                (x.rms_mm + b.rms_mm, x.robust_mm + b.robust_mm, x.mean_mm + b.mean_mm, x.scenes + 1);
        }
        for b in &mut bands {
            let n = b.scenes as f64;
            (b.rms_mm, b.robust_mm, b.mean_mm) = (b.rms_mm / n, b.robust_mm / n, b.mean_mm / n);
        }
        bands.sort_by(|a, b| a.from_m.total_cmp(&b.from_m));
        let edge = |s: &Steps| (s.object_edges.count > 0).then_some(s.object_edges.median_gap_px);
        Self {
            scenes: rows.len(),
            valid_fraction: mean(&|r| Some(r.valid_fraction)),
            table_region_valid_fraction: mean(&|r| Some(r.table_region_valid_fraction)),
            registered_region_valid_fraction: mean(&|r| Some(r.registered_region_valid_fraction)),
            far_left_object_edge_gap_px: mean(&|r| edge(&r.far_left)),
            far_right_object_edge_gap_px: mean(&|r| edge(&r.far_right)),
            far_left_gap_slope: mean(&|r| r.far_left.gap_line.map(|l| l[0])),
            far_right_gap_slope: mean(&|r| r.far_right.gap_line.map(|l| l[0])),
            flying_fraction: mean(&|r| Some(r.flying_fraction)),
            plane_noise: bands,
        }
    }
}

fn print_table(rows: &[(String, Realism)], mean: Option<&RealismMean>) {
    let band = |from_m: f32, to_m: f32, rms_mm: f64, robust_mm: f64| {
        format!("{from_m:.1}-{to_m:.1} m: {rms_mm:.2} ({robust_mm:.2})")
    };
    println!(
        "{:<44} {:>6} {:>6} {:>6} | {:>15} | {:>21} | {:>21} | {:>7} | plane noise mm by range: rms (robust)",
        "input",
        "valid",
        "table",
        "inside",
        "border l t r b",
        "far left: edges med th k",
        "far right: edges med th k",
        "flying"
    );
    let side = |s: &Steps| {
        let k = s.gap_line.map_or("-".to_string(), |l| format!("{:.2}", l[0]));
        format!(
            "{:>5} {:>4.1} {:>4.1} {:>5}",
            s.object_edges.count, s.object_edges.median_gap_px, s.object_edges.median_theory_px, k
        )
    };
    for (name, r) in rows {
        let noise: Vec<String> = r.plane_noise.iter().map(|b| band(b.from_m, b.to_m, b.rms_mm, b.robust_mm)).collect();
        let [l, t, rt, b] = r.border_px;
        println!(
            "{:<44} {:>5.1}% {:>5.1}% {:>5.1}% | {:>3} {:>3} {:>3} {:>3} | {:>21} | {:>21} | {:>6.3}% | {}",
            name,
            100.0 * r.valid_fraction,
            100.0 * r.table_region_valid_fraction,
            100.0 * r.registered_region_valid_fraction,
            l,
            t,
            rt,
            b,
            side(&r.far_left),
            side(&r.far_right),
            100.0 * r.flying_fraction,
            noise.join(", ")
        );
    }
    if let Some(m) = mean {
        let noise: Vec<String> = m.plane_noise.iter().map(|b| band(b.from_m, b.to_m, b.rms_mm, b.robust_mm)).collect();
        println!(
            "{:<44} {:>5.1}% {:>5.1}% {:>5.1}% | {:>15} | {:>10.1} {:>10.2} | {:>10.1} {:>10.2} | {:>6.3}% | {}",
            format!("mean of {} generated", m.scenes),
            100.0 * m.valid_fraction,
            100.0 * m.table_region_valid_fraction,
            100.0 * m.registered_region_valid_fraction,
            "",
            m.far_left_object_edge_gap_px,
            m.far_left_gap_slope,
            m.far_right_object_edge_gap_px,
            m.far_right_gap_slope,
            100.0 * m.flying_fraction,
            noise.join(", ")
        );
    }
    println!("table: valid over the table's region; inside: the same inside the registration border");
    println!("edges: steps predicted 8-16 px at a 7.5 cm baseline (count, median gap, median prediction); k: gap per predicted px");
}
