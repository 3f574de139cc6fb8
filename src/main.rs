//! `gazepick`: the command-line tool.
//!
//! Exit codes: 0 success, 1 any error (printed as `Error: ...` with its causes to stderr),
//! 2 bad command-line usage (clap); `run` adds 3 (no trigger answered) and 4 (no object on the
//! table).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use gazepick_core::base::camera::CameraModel;
use gazepick_core::base::cloud::{cloud_from_depth, DepthImage, PointCloud};
use gazepick_core::base::file::{read_capped, MAX_IMAGE_BYTES, MAX_PCD_BYTES, MAX_TEXT_BYTES};
use gazepick_core::io::pcd::read_pcd;
use gazepick_core::robot::estimate::{estimate_scene_timed, EstimateOptions, SceneEstimate};
use gazepick_core::robot::synthetic;
use glam::DAffine3;

mod annotate;
mod eval;
mod eval_identify;
mod generate;
mod inspect;
mod output;
mod report;
mod run;

#[derive(Parser)]
#[command(name = "gazepick", version, about = "Gaze-based object identification for human-robot interaction")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the pipeline on the built-in tabletop scene and compare with its ground truth.
    Demo {
        /// Noise seed of the rendered depth (with --sim or --gaze: the scene seed).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Generate the scene with the simulation world (scenes/default.toml: rapier3d layout,
        /// wgpu render, Xtion sensor model) instead of the built-in ray-cast scene.
        #[arg(long)]
        sim: bool,
        /// The whole method: generate an occluded scene (scenes/occlusion200.toml), let a
        /// simulated wearer gaze at each object in turn, and print which object the robot picks
        /// each time, with its pose and shape, against the ground truth.
        #[arg(long, conflicts_with = "sim")]
        gaze: bool,
        /// Print JSON instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Identify the gazed object in a log: robot depth + RGB and glasses video + gaze (an MCAP
    /// log as `generate --wearer` writes). Prints, per trigger, the chosen object, its pose and
    /// shape, the confidence and the latency. Exit 3: no trigger answered; 4: no object on the
    /// table.
    Run(run::RunArgs),
    /// Estimate the table plane and every object's superquadric from a PCD file or a depth PNG.
    Estimate {
        /// A `.pcd` file, a 16-bit depth PNG in millimetres (then --camera-info is required), or an
        /// MCAP robot log (ROS 1 or ROS 2; the first frame with TF to the base frame, or --at).
        input: PathBuf,
        /// MCAP: the depth frame nearest this time, seconds after the log's first depth frame.
        #[arg(long)]
        at: Option<f64>,
        /// MCAP: depth topic (default: Tiago's /xtion/depth_registered/image_raw, then
        /// /xtion/depth/image_raw, then any 16UC1/32FC1 image topic).
        #[arg(long)]
        depth_topic: Option<String>,
        /// MCAP: the robot frame the output is expressed in.
        #[arg(long, default_value = "base_link")]
        base_frame: String,
        /// ROS CameraInfo as JSON (fields `width`, `height`, `K`/`k`, `D`/`d`, `distortion_model`), or
        /// as `.yaml`: a ROS calibration file (`image_width`, `camera_matrix`, ...) or a message dump.
        #[arg(long)]
        camera_info: Option<PathBuf>,
        /// `base_from_camera` as JSON: `{"translation_m": [x,y,z], "rotation_xyzw": [x,y,z,w]}`.
        /// Without it the output is in the camera's optical frame.
        #[arg(long)]
        pose: Option<PathBuf>,
        /// Use the paper's hull extrusion + Eq. 2 instead of our free-space fit.
        #[arg(long)]
        paper: bool,
        /// Keep object points outside the table's convex hull too.
        #[arg(long)]
        no_table_hull: bool,
        /// Print JSON (the stable interface, see docs/FORMATS.md) instead of a table.
        #[arg(long)]
        json: bool,
    },
    /// Time the stage on an input: median milliseconds of each step over `--repeat` runs, as JSON.
    /// Set RAYON_NUM_THREADS=1 for one core.
    Bench {
        /// A `.pcd` file (or a depth PNG with --camera-info).
        input: PathBuf,
        /// ROS CameraInfo as JSON or YAML, for a depth PNG.
        #[arg(long)]
        camera_info: Option<PathBuf>,
        /// Runs.
        #[arg(long, default_value_t = 30)]
        repeat: usize,
    },
    /// Generate scenes from a spec: one MCAP log (ROS 2) and one PNG preview per scene, and a JSON
    /// index. Deterministic per seed; `--shard i/N` renders every N-th scene for batch systems.
    Generate(generate::Args),
    /// Export the matching network's crop dataset: robot crops (plain and masked) and glasses
    /// crops around the gaze point, per object instance and trial, with splits by scene and
    /// held-out objects (`[dataset]` in the spec; scenes/dataset.toml is the paper-sized one).
    Dataset(generate::DatasetArgs),
    /// Stretch a log that `generate --wearer` wrote to any length: its robot frame repeated at
    /// `--robot-hz`, its wearer trial repeated back to back (a long recording for memory and
    /// throughput checks; see docs/BENCHMARKS.md).
    Stretch(generate::StretchArgs),
    /// Summarise an input like `mcap info`: an MCAP log (topics, types, counts, rates, time range,
    /// camera models, TF frames), a PCD, or a Pupil Labs folder (native or Cloud export).
    Inspect {
        /// `.mcap`, `.pcd`, or a recording folder.
        input: PathBuf,
        /// Print JSON.
        #[arg(long)]
        json: bool,
    },
    /// Measure accuracy on generated views.
    Eval {
        #[command(subcommand)]
        what: eval::EvalCommand,
    },
}

/// Mesa's Vulkan drivers (lavapipe, where there is no GPU) print "XDG_RUNTIME_DIR is invalid or
/// not set" on stderr for every device when the variable does not name a private directory of
/// ours, as in containers and CI. Give the process one (`$TMPDIR/gazepick-runtime-UID`, mode
/// 0700), before any thread starts.
#[cfg(target_os = "linux")]
fn private_runtime_dir() {
    use std::os::unix::fs::{DirBuilderExt, MetadataExt, PermissionsExt};
    let Ok(me) = std::fs::metadata("/proc/self").map(|m| m.uid()) else { return };
    let private = |p: &std::path::Path| {
        std::fs::metadata(p).is_ok_and(|m| m.is_dir() && m.uid() == me && m.permissions().mode() & 0o077 == 0)
    };
    if std::env::var_os("XDG_RUNTIME_DIR").is_some_and(|d| private(std::path::Path::new(&d))) {
        return;
    }
    let dir = std::env::temp_dir().join(format!("gazepick-runtime-{me}"));
    let _ = std::fs::DirBuilder::new().mode(0o700).create(&dir);
    if private(&dir) {
        std::env::set_var("XDG_RUNTIME_DIR", &dir);
    }
}

fn main() {
    #[cfg(target_os = "linux")]
    private_runtime_dir();
    let cli = Cli::parse();
    if let Err(e) = run(cli) {
        eprintln!("Error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Demo { seed, gaze: true, json, .. } => demo_gaze(seed, json),
        Command::Demo { seed, sim: false, json, .. } => demo(seed, json),
        Command::Demo { seed, sim: true, json, .. } => demo_sim(seed, json),
        Command::Estimate { input, at, depth_topic, base_frame, camera_info, pose, paper, no_table_hull, json } => {
            let log = LogSelect { at_s: at, depth_topic, base_frame };
            let (cloud, frame) = load_cloud(&input, camera_info.as_deref(), pose.as_deref(), &log)?;
            let mut opts = if paper { EstimateOptions::paper() } else { EstimateOptions::default() };
            opts.within_table_hull = !no_table_hull;
            let est = timed_estimate(&cloud, &opts).with_context(|| format!("estimating {}", input.display()))?;
            if json {
                let mut v = report::scene_json(&est);
                v["frame"] = serde_json::Value::from(frame);
                println!("{}", serde_json::to_string_pretty(&v)?);
            } else {
                println!("frame: {frame}");
                print!("{}", report::scene_table(&est));
            }
            Ok(())
        }
        Command::Eval { what } => eval::run(what),
        Command::Run(args) => {
            let code = run::run(&args)?;
            if code != 0 {
                std::process::exit(code);
            }
            Ok(())
        }
        Command::Generate(args) => generate::run(&args),
        Command::Stretch(args) => generate::stretch(&args),
        Command::Inspect { input, json } => {
            let v = inspect::inspect(&input)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&v)?);
            } else {
                inspect::print(&v);
            }
            Ok(())
        }
        Command::Dataset(args) => generate::dataset(&args),
        Command::Bench { input, camera_info, repeat } => {
            let (cloud, _) = load_cloud(
                &input,
                camera_info.as_deref(),
                None,
                &LogSelect { base_frame: "base_link".into(), ..Default::default() },
            )?;
            let opts = EstimateOptions::default();
            let mut runs = Vec::with_capacity(repeat.max(1));
            for _ in 0..repeat.max(1) {
                runs.push(timed_estimate(&cloud, &opts)?.timing);
            }
            let median = |f: fn(&gazepick_core::robot::estimate::Timing) -> f64| {
                let mut v: Vec<f64> = runs.iter().map(f).collect();
                v.sort_by(f64::total_cmp);
                v[v.len() / 2]
            };
            let out = serde_json::json!({
                "input": input.display().to_string(),
                "points": cloud.points.len(),
                "repeat": runs.len(),
                "median_ms": {
                    "prepare": median(|t| t.prepare_ms),
                    "plane": median(|t| t.plane_ms),
                    "cluster": median(|t| t.cluster_ms),
                    "fit": median(|t| t.fit_ms),
                    "total": median(|t| t.total_ms),
                },
            });
            println!("{}", serde_json::to_string_pretty(&out)?);
            Ok(())
        }
    }
}

/// A progress bar on stderr; hidden when stderr is not a terminal.
pub(crate) fn progress(len: u64, what: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::new(len);
    bar.set_style(
        indicatif::ProgressStyle::with_template(&format!(
            "{{bar:40}} {{pos}}/{{len}} {what} {{msg}} [{{elapsed}}, eta {{eta}}]"
        ))
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    bar
}

/// Run the stage with the process clock.
pub(crate) fn timed_estimate(cloud: &PointCloud, opts: &EstimateOptions) -> Result<SceneEstimate> {
    let start = Instant::now();
    Ok(estimate_scene_timed(cloud, opts, &|| start.elapsed().as_secs_f64() * 1e3)?)
}

/// A small input file (a pose, a camera info), capped at [`MAX_TEXT_BYTES`].
fn read(path: &Path) -> Result<Vec<u8>> {
    Ok(read_capped(path, MAX_TEXT_BYTES, "small input file")?)
}

#[derive(serde::Deserialize)]
struct PoseFile {
    translation_m: [f64; 3],
    rotation_xyzw: [f64; 4],
}

fn load_pose(path: &Path) -> Result<DAffine3> {
    let p: PoseFile =
        serde_json::from_slice(&read(path)?).with_context(|| format!("parsing pose {}", path.display()))?;
    // The rule TF messages follow too.
    gazepick_core::base::linalg::rigid_from_parts(p.translation_m, p.rotation_xyzw)
        .map_err(|why| anyhow::anyhow!("{}: {why}", path.display()))
}

/// ROS camera calibration YAML (camera_calibration_parsers: `image_width`, `camera_matrix.data`,
/// `distortion_coefficients.data`, ...).
#[derive(serde::Deserialize)]
struct CalibrationYaml {
    image_width: u32,
    image_height: u32,
    #[serde(default)]
    distortion_model: String,
    camera_matrix: YamlMatrix,
    distortion_coefficients: Option<YamlMatrix>,
}

#[derive(serde::Deserialize)]
struct YamlMatrix {
    data: Vec<f64>,
}

/// A camera from `--camera-info`: CameraInfo as JSON, or as YAML (a ROS calibration file or a
/// `ros2 topic echo --once .../camera_info` dump).
fn load_camera_info(path: &Path) -> Result<CameraModel> {
    let bytes = read(path)?;
    let ext = path.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    let ctx = || format!("reading camera info {}", path.display());
    if ext != "yaml" && ext != "yml" {
        return CameraModel::from_camera_info_json(&bytes).with_context(ctx);
    }
    let info = if let Ok(cal) = serde_yaml_ng::from_slice::<CalibrationYaml>(&bytes) {
        let k: [f64; 9] = cal.camera_matrix.data.as_slice().try_into().map_err(|_| {
            anyhow::anyhow!(
                "{}: camera_matrix.data has {} values, expected 9",
                path.display(),
                cal.camera_matrix.data.len()
            )
        })?;
        gazepick_core::base::camera::CameraInfo {
            width: cal.image_width,
            height: cal.image_height,
            distortion_model: cal.distortion_model,
            d: cal.distortion_coefficients.map(|m| m.data).unwrap_or_default(),
            k,
        }
    } else {
        serde_yaml_ng::from_slice::<gazepick_core::base::camera::CameraInfo>(&bytes)
            .with_context(|| format!("{}: neither a ROS calibration file nor a CameraInfo message", path.display()))?
    };
    CameraModel::from_camera_info(&info).with_context(ctx)
}

/// Which frame of an MCAP log to use.
#[derive(Debug, Default)]
struct LogSelect {
    at_s: Option<f64>,
    depth_topic: Option<String>,
    base_frame: String,
}

/// The robot frame of an MCAP log as a cloud in the base frame (or `pose`'s frame), and the name
/// of that frame.
fn cloud_from_log(input: &Path, pose: Option<DAffine3>, sel: &LogSelect) -> Result<(PointCloud, String)> {
    let opts = gazepick_core::io::log::LogOptions {
        depth_topic: sel.depth_topic.clone(),
        base_frame: sel.base_frame.clone(),
        ..Default::default()
    };
    let (frame, first, stream) = pick_log_frame(input, opts, sel.at_s)?;
    for w in gazepick_core::pipeline::tf_warnings(stream.tf(), &input.display().to_string()) {
        eprintln!("warning: {w}");
    }
    let base_frame = stream.base_frame();
    let (base_from_camera, name) = match (pose, frame.base_from_camera) {
        (Some(p), _) => (p, POSE_FRAME.to_string()),
        (None, Some(t)) => (t, base_frame.clone()),
        (None, None) => {
            eprintln!(
                "warning: {}: no TF from {:?} to {:?} at {:.3} s (TF frames: {:?}); the output is in the camera frame",
                input.display(),
                frame.frame_id,
                base_frame,
                (frame.stamp_ns - first) as f64 * 1e-9,
                stream.tf().frames()
            );
            (DAffine3::IDENTITY, frame.frame_id.clone())
        }
    };
    let cloud = cloud_from_depth(&frame.depth, &frame.camera, &base_from_camera)
        .with_context(|| format!("{} at {} ns on {}", input.display(), frame.stamp_ns, frame.topic))?;
    Ok((cloud, name))
}

/// The robot frame of the log at `input` that `estimate` uses, read as a stream that stops once
/// it is found: with `at_s`, the frame nearest to that many seconds after the first; else the
/// first with TF to the base frame, or the first of all. Only the frames that could be the
/// answer are decoded. Also the first frame's stamp and the stream (its TF and base frame).
fn pick_log_frame(
    input: &Path,
    opts: gazepick_core::io::log::LogOptions,
    at_s: Option<f64>,
) -> Result<(gazepick_core::io::log::RobotFrame, i64, gazepick_core::io::log::RobotStream)> {
    use gazepick_core::io::log::{stream_robot_frames, RobotFrame};
    use gazepick_core::io::mcapread::Flow;
    if let Some(at) = at_s.filter(|a| !a.is_finite()) {
        bail!("--at {at}: not a time");
    }
    let (mut first, mut chosen, mut fallback): (Option<i64>, Option<RobotFrame>, Option<RobotFrame>) =
        (None, None, None);
    // `--at`: the first frame at least as near as the next one (stamps rise, so the nearest).
    let mut picked = false;
    let mut keep = |stamp: i64, next: Option<i64>| {
        let first = *first.get_or_insert(stamp);
        match at_s {
            Some(at) if !picked => {
                let want = first + (at * 1e9).round() as i64;
                picked = next.is_none_or(|n| (stamp - want).unsigned_abs() <= (n - want).unsigned_abs());
                picked
            }
            Some(_) => false,
            None => true,
        }
    };
    let mut take = |f: RobotFrame| {
        if at_s.is_some() || f.base_from_camera.is_some() {
            chosen = Some(f);
            return Ok(Flow::Stop);
        }
        fallback.get_or_insert(f);
        Ok(Flow::Go)
    };
    let source = gazepick_core::base::file::open_mcap(input)?;
    let stream = stream_robot_frames(source, &opts, &mut keep, &mut take)
        .with_context(|| format!("reading {}", input.display()))?;
    let frame = chosen.or(fallback).with_context(|| format!("{}: no depth frame", input.display()))?;
    let first = first.unwrap_or(frame.stamp_ns);
    Ok((frame, first, stream))
}

/// The frame name reported for results moved by `--pose`.
const POSE_FRAME: &str = "--pose";

/// The input as a cloud, and the name of the frame it is in: the log's base frame (or the
/// camera's without TF), `pcd` (the file's own frame) or `camera` (a depth PNG), `--pose` when
/// moved by `--pose`.
fn load_cloud(
    input: &Path,
    camera_info: Option<&Path>,
    pose: Option<&Path>,
    log: &LogSelect,
) -> Result<(PointCloud, String)> {
    let ext = input.extension().and_then(|e| e.to_str()).unwrap_or("").to_ascii_lowercase();
    let pose = pose.map(load_pose).transpose()?;
    let named = |own: &str| if pose.is_some() { POSE_FRAME.to_string() } else { own.to_string() };
    match ext.as_str() {
        "mcap" => cloud_from_log(input, pose, log),
        "pcd" => {
            let mut cloud = read_pcd(&read_capped(input, MAX_PCD_BYTES, "PCD")?)
                .with_context(|| format!("reading PCD {}", input.display()))?;
            if let Some(t) = pose {
                let t32 = glam::Affine3A::from_mat3_translation(t.matrix3.as_mat3(), t.translation.as_vec3());
                for p in &mut cloud.points {
                    *p = t32.transform_point3(*p);
                }
                cloud.sensor_origin = t32.transform_point3(cloud.sensor_origin);
            }
            Ok((cloud, named("pcd")))
        }
        "png" => {
            let info = camera_info.context("a depth PNG needs --camera-info")?;
            let cam = load_camera_info(info)?;
            let depth = DepthImage::from_png_mm(&read_capped(input, MAX_IMAGE_BYTES, "depth PNG")?)
                .with_context(|| format!("reading depth PNG {}", input.display()))?;
            let cloud = cloud_from_depth(&depth, &cam, &pose.unwrap_or(DAffine3::IDENTITY))
                .with_context(|| format!("{} with {}", input.display(), info.display()))?;
            Ok((cloud, named("camera")))
        }
        other => bail!("{}: unsupported input type {other:?} (expected .pcd, .png or .mcap)", input.display()),
    }
}

fn demo_sim(seed: u64, json: bool) -> Result<()> {
    let mut l = generate::load(None, None)?;
    let scene = l.world.generate(&l.spec, &l.pool, seed)?;
    let cloud = scene.cloud()?;
    let est = timed_estimate(&cloud, &EstimateOptions::default())?;
    if json {
        println!("{}", serde_json::to_string_pretty(&report::scene_json(&est))?);
        return Ok(());
    }
    let t = &scene.truth;
    println!(
        "Generated scene ({}, seed {seed}, {} layout attempts): {} objects on a {:.2} m table, Xtion at {:.2} m, rendered on {}",
        l.spec_file,
        t.attempts,
        t.objects.len(),
        scene.layout.table.height_m,
        scene.layout.base_from_camera.translation.z,
        l.world.renderer.adapter
    );
    print!("{}", report::scene_table(&est));
    println!("\nAgainst ground truth (nearest estimate to each true object):");
    println!(
        "{:<14} {:>8} {:>4} {:>10} {:>10} {:>10}",
        "object", "visible", "id", "centre_mm", "axes_mm", "surface_mm"
    );
    for o in &t.objects {
        let Some(e) = est.nearest(o.superquadric.center_m) else {
            println!("{:<14} {:>8.2}  (not found)", o.name, o.visible_fraction);
            continue;
        };
        let err = synthetic::fit_errors(&e.superquadric, &o.superquadric);
        println!(
            "{:<14} {:>8.2} {:>4} {:>10.1} {:>10.1} {:>10.1}",
            o.name,
            o.visible_fraction,
            e.id,
            err.center_m * 1e3,
            err.axes_m * 1e3,
            err.surface_m * 1e3
        );
    }
    Ok(())
}

/// `demo --gaze`: the paper's protocol on one generated scene, told as it happens.
fn demo_gaze(seed: u64, json: bool) -> Result<()> {
    use gazepick_core::matching::embed::Embedder;
    use gazepick_eval::identify::{gaze_trial, robot_side, IdentifyEvalOptions, TrialContext, TrialResult};
    let mut l =
        generate::load_text(gazepick_sim::spec::OCCLUSION200_SPEC, "scenes/occlusion200.toml (embedded)", None)?;
    let scene = l.world.generate(&l.spec, &l.pool, seed)?;
    // The committed Siamese model; it sees glasses crops whole and says "unsure" past its threshold.
    let embedder = crate::run::committed_model()?;
    let mut opts = IdentifyEvalOptions::default();
    opts.run.glasses_background = false;
    opts.run.identify.max_distance = embedder.card().threshold;
    let t0 = Instant::now();
    let stamp_ns = gazepick_eval::identify::scene_stamp_ns(0);
    let mut robot = robot_side(&scene, &embedder, &opts, stamp_ns)?;
    let robot_ms = t0.elapsed().as_secs_f64() * 1e3;
    let rays = gazepick_sim::wearer::SceneRays::new(&scene.layout, &l.world.assets)?;
    let egocam = gazepick_sim::egocam::Egocam::new(l.spec.wearer.profile.camera());
    let ctx = TrialContext { scene: &scene, stamp_ns, rays: &rays, egocam: &egocam, wearer: &l.spec.wearer };
    let estimated = robot.record.objects.clone();
    let t = &scene.truth;
    if !json {
        println!(
            "Generated scene ({}, seed {seed}): {} objects, {} of them partly hidden, rendered on {}",
            l.spec_file,
            t.objects.len(),
            t.objects.iter().filter(|o| o.visible_fraction < 0.999).count(),
            l.world.renderer.adapter
        );
        println!(
            "Robot: {} objects estimated, masked crops embedded in {robot_ms:.0} ms ({} embedder)",
            estimated.len(),
            embedder.name()
        );
    }
    let name_of = |id: Option<usize>| -> String {
        let Some(e) = id.and_then(|id| estimated.iter().find(|o| o.id == id)) else {
            return "-".into();
        };
        t.objects
            .iter()
            .min_by(|a, b| {
                let d =
                    |o: &gazepick_sim::scene::ObjectTruth| o.superquadric.center_m.distance(e.superquadric.center_m);
                d(a).total_cmp(&d(b))
            })
            .map_or("-".into(), |o| o.name.clone())
    };
    let (mut right, mut scored) = (0, 0);
    let mut rows = Vec::new();
    for (k, obj) in t.objects.iter().enumerate() {
        let r = gaze_trial(&mut l.world, &ctx, &mut robot, k, 0, &opts, false)?;
        let line = match &r {
            TrialResult::NotVisible => format!("{}: no standing point shows it to the wearer", obj.name),
            TrialResult::NoTrigger { .. } => format!("{}: no trigger fired during the dwell", obj.name),
            TrialResult::NoCrop { .. } => format!("{}: the gaze left the scene image", obj.name),
            TrialResult::Scored(s) => {
                scored += 1;
                let o = &s.outcome;
                let ok = o.target_estimate.is_some() && o.best_masked == o.target_estimate;
                right += usize::from(ok);
                let est = o.best_masked.and_then(|id| estimated.iter().find(|e| e.id == id));
                let pose = est.map_or(String::new(), |e| {
                    let c = e.superquadric.center_m;
                    let a = e.superquadric.size_m;
                    format!(
                        " at ({:.3}, {:.3}, {:.3}) m, {:.0} x {:.0} x {:.0} mm, yaw {:.0} deg",
                        c.x,
                        c.y,
                        c.z,
                        2e3 * a[0],
                        2e3 * a[1],
                        2e3 * a[2],
                        e.yaw_rad.to_degrees()
                    )
                });
                rows.push(serde_json::json!({
                    "target": obj.name,
                    "chosen": o.best_masked,
                    "chosen_name": name_of(o.best_masked),
                    "right": ok,
                    "unsure": o.unsure_masked,
                    "confidence": o.confidence_masked,
                    "trigger_delay_ms": o.trigger_delay_ms,
                    "superquadric": est.map(|e| e.superquadric),
                }));
                format!(
                    "wearer looks at {:<13} from {:>4.0} deg around the table -> trigger {:.0} ms into the dwell, {} crops -> robot picks object {} ({}){}{}; {}, confidence {:.2}",
                    obj.name,
                    s.trial.azimuth_deg,
                    o.trigger_delay_ms,
                    o.glasses_crops,
                    o.best_masked.map_or("-".into(), |i| i.to_string()),
                    name_of(o.best_masked),
                    pose,
                    if o.unsure_masked { " (unsure)" } else { "" },
                    if ok { "right" } else { "wrong" },
                    o.confidence_masked
                )
            }
        };
        if !json {
            println!("  {line}");
        }
    }
    if json {
        let v = serde_json::json!({"seed": seed, "objects": t.objects.len(), "scored": scored, "right": right, "trials": rows});
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{right} of {scored} right. `gazepick eval identify` runs the paper's 800-trial protocol; `gazepick generate --wearer` writes such trials as MCAP logs for `gazepick run`."
        );
    }
    Ok(())
}

fn demo(seed: u64, json: bool) -> Result<()> {
    let scene = synthetic::demo_scene();
    let cloud = synthetic::render_cloud(&scene, seed)?;
    let est = timed_estimate(&cloud, &EstimateOptions::default())?;
    if json {
        println!("{}", serde_json::to_string_pretty(&report::scene_json(&est))?);
        return Ok(());
    }
    println!(
        "Built-in scene: {} objects on a {:.2} m table, Xtion 640x480 at {:.2} m, seed {seed}",
        scene.objects.len(),
        scene.table_height_m,
        scene.base_from_camera.translation.z
    );
    print!("{}", report::scene_table(&est));
    println!("\nAgainst ground truth (nearest estimate to each true object):");
    println!("{:<14} {:>4} {:>10} {:>10} {:>10}", "object", "id", "centre_mm", "axes_mm", "surface_mm");
    for (name, gt) in scene.names.iter().zip(&scene.objects) {
        let Some(o) = est.nearest(gt.center_m) else {
            println!("{name:<14}  (not found)");
            continue;
        };
        let e = synthetic::fit_errors(&o.superquadric, gt);
        println!(
            "{:<14} {:>4} {:>10.1} {:>10.1} {:>10.1}",
            name,
            o.id,
            e.center_m * 1e3,
            e.axes_m * 1e3,
            e.surface_m * 1e3
        );
    }
    Ok(())
}
