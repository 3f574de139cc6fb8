//! `gazepick`: the command-line tool.
//!
//! Exit codes: 0 success, 1 any error (printed as `Error: ...` with its causes to stderr),
//! 2 bad command-line usage (clap); `run` adds 3 (no trigger answered) and 4 (no object on the
//! table).

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use gazepick_core::base::cloud::PointCloud;
use gazepick_core::robot::estimate::{estimate_scene_timed, EstimateOptions, SceneEstimate};
use gazepick_core::robot::synthetic;

/// mimalloc, not the system allocator: glibc's heap grew with a log's length (its mmap threshold
/// rises after the first large free, and depth and colour frames then fragment the heap: 386 MB
/// peak on a 600 s log against 211 MB on 60 s; docs/DECISIONS.md, streaming).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

mod annotate;
mod estimate_views;
mod eval;
mod eval_identify;
mod eval_merge;
mod eval_shard;
mod eval_wearer;
mod generate;
mod inputs;
mod inspect;
mod live;
mod merge;
mod output;
mod realism;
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
    /// The live node: ROS 2 over Zenoh as rmw_zenoh lays it out (no ROS install). Reads the
    /// robot's depth, colour, camera infos and TF and the glasses' scene images and gaze from the
    /// domain, runs the same pipeline as `run`, and publishes /gazepick/answer (JSON),
    /// /gazepick/selected_object (PoseStamped of a pick) and /gazepick/objects (MarkerArray).
    Live(live::node::LiveArgs),
    /// Publish a log's ROS 2 messages over Zenoh on rmw_zenoh's keys at the recorded rate (to try
    /// `live` without a robot).
    Play(live::play::PlayArgs),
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
        /// Split clusters of objects standing on each other at their support surface and fit
        /// each part on its own support (`supported_by` in the JSON). Off by default: it splits
        /// 2 of occlusion200's 800 single objects that it should not (docs/BENCHMARKS.md).
        #[arg(long)]
        split_stacks: bool,
        /// A log of a robot that moves its head or base: fuse its frames into one estimate
        /// (`all`, or the first N frames with TF), each frame put in the base frame through its
        /// own TF; a frame without TF is skipped with a warning. The objects are refitted on the
        /// points and the free space of every view (`generate --views` writes such logs).
        #[arg(long, conflicts_with_all = ["at", "pose", "camera_info"])]
        views: Option<estimate_views::ViewCount>,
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
    /// Merge the shard indexes of one `generate --shard i/N` or `dataset --shard i/N` run in a
    /// folder into the index one process writes (checked: one run, every shard once, complete).
    Merge(merge::MergeArgs),
    /// Stretch a log that `generate --wearer` wrote to any length: its robot frame repeated at
    /// `--robot-hz`, its wearer trial repeated back to back (a long recording for memory and
    /// throughput checks; see docs/BENCHMARKS.md).
    Stretch(generate::StretchArgs),
    /// How depth frames fail, real and simulated side by side: valid fraction (overall and over
    /// the table), invalid gaps beside depth steps by side against the projector baseline's
    /// prediction, plane noise by range, flying pixels (organized PCDs, logs, generated scenes).
    Realism(realism::Args),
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

/// A reader that went away (`gazepick inspect LOG | head`) ends the output: exit as a shell
/// tool does on SIGPIPE (141), without a panic message. Rust ignores SIGPIPE, so `println!`
/// panics on the closed pipe instead; every other panic reports as before.
fn quiet_on_closed_stdout() {
    let report = std::panic::take_hook();
    std::panic::set_hook(Box::new(move |info| {
        let message = info
            .payload()
            .downcast_ref::<String>()
            .map(String::as_str)
            .or_else(|| info.payload().downcast_ref::<&str>().copied())
            .unwrap_or("");
        if message.starts_with("failed printing to stdout") && message.contains("Broken pipe") {
            std::process::exit(141);
        }
        report(info);
    }));
}

fn main() {
    #[cfg(target_os = "linux")]
    private_runtime_dir();
    quiet_on_closed_stdout();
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
        Command::Estimate {
            input,
            at,
            depth_topic,
            base_frame,
            camera_info,
            pose,
            paper,
            no_table_hull,
            split_stacks,
            views,
            json,
        } => {
            let log = inputs::LogSelect { at_s: at, depth_topic, base_frame };
            if let Some(count) = views {
                if !inputs::is_log(&input) {
                    anyhow::bail!("--views: {} is not a log (.mcap, .bag, .db3 or a rosbag2 folder)", input.display());
                }
                let mut opts = if paper { EstimateOptions::paper() } else { EstimateOptions::default() };
                opts.within_table_hull = !no_table_hull;
                opts.stacks.enabled = split_stacks;
                let fused = estimate_views::fuse_log(&input, &log, count, &opts)?;
                return print_fused(&fused, json);
            }
            let (cloud, frame) = inputs::load_cloud(&input, camera_info.as_deref(), pose.as_deref(), &log)?;
            let mut opts = if paper { EstimateOptions::paper() } else { EstimateOptions::default() };
            opts.within_table_hull = !no_table_hull;
            opts.stacks.enabled = split_stacks;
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
        Command::Live(args) => {
            let code = live::node::live(&args)?;
            if code != 0 {
                std::process::exit(code);
            }
            Ok(())
        }
        Command::Play(args) => {
            let code = live::play::play(&args)?;
            if code != 0 {
                std::process::exit(code);
            }
            Ok(())
        }
        Command::Generate(args) => generate::run(&args),
        Command::Stretch(args) => generate::stretch(&args),
        Command::Realism(args) => realism::run(&args),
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
        Command::Merge(args) => merge::merge(&args),
        Command::Bench { input, camera_info, repeat } => {
            let (cloud, _) = inputs::load_cloud(
                &input,
                camera_info.as_deref(),
                None,
                &inputs::LogSelect { base_frame: "base_link".into(), ..Default::default() },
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
/// `estimate --views` output: the estimate's JSON or table with the views used and skipped.
fn print_fused(fused: &estimate_views::Fused, json: bool) -> Result<()> {
    if json {
        let mut v = report::scene_json(&fused.estimate);
        v["frame"] = serde_json::Value::from(fused.frame.clone());
        if let Some(objects) = v["objects"].as_array_mut() {
            for (o, n) in objects.iter_mut().zip(&fused.views_per_object) {
                o["views"] = serde_json::Value::from(*n);
            }
        }
        v["views"] = serde_json::json!({
            "used_ns": fused.used_ns,
            "skipped": fused.skipped,
            "fold_ms": fused.fold_ms.iter().map(|m| (m * 1e3).round() / 1e3).collect::<Vec<_>>(),
        });
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!("frame: {}", fused.frame);
        println!("views fused: {} ({} skipped without TF)", fused.used_ns.len(), fused.skipped.len());
        print!("{}", report::scene_table(&fused.estimate));
    }
    Ok(())
}

pub(crate) fn timed_estimate(cloud: &PointCloud, opts: &EstimateOptions) -> Result<SceneEstimate> {
    let start = Instant::now();
    Ok(estimate_scene_timed(cloud, opts, &|| start.elapsed().as_secs_f64() * 1e3)?)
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
    // As `gazepick run` answers by default: the glasses localised against the robot's objects.
    opts.run.localize = Some(gazepick_core::glasses::localize::LocateOptions::default());
    let t0 = Instant::now();
    let stamp_ns = gazepick_eval::identify::scene_stamp_ns(0);
    let mut robot = robot_side(&scene, &embedder, &opts, stamp_ns)?;
    let robot_ms = t0.elapsed().as_secs_f64() * 1e3;
    let rays = gazepick_sim::wearer::SceneRays::new(&scene.layout, &l.world.assets)?;
    let egocam = gazepick_sim::egocam::Egocam::new(l.spec.wearer.profile.camera());
    let ctx = TrialContext {
        scene: &scene,
        stamp_ns,
        rays: &rays,
        egocam: &egocam,
        wearer: &l.spec.wearer,
        session_offset_deg: None,
    };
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
    let (mut right, mut scored, mut picked, mut picked_right) = (0, 0, 0, 0);
    let mut rows = Vec::new();
    for (k, obj) in t.objects.iter().enumerate() {
        // Each object is gazed at by another wearer (their own calibration offset).
        robot.main.reset_gaze_offset();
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
                picked += usize::from(o.picked);
                picked_right += usize::from(o.picked && ok);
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
                    "probability": o.probability,
                    "action": if o.picked { "pick" } else { "ask" },
                    "trigger_delay_ms": o.trigger_delay_ms,
                    "superquadric": est.map(|e| e.superquadric),
                }));
                format!(
                    "wearer looks at {:<13} from {:>4.0} deg around the table -> trigger {:.0} ms into the dwell, {} crops -> best object {} ({}){}; {}, {}",
                    obj.name,
                    s.trial.azimuth_deg,
                    o.trigger_delay_ms,
                    o.glasses_crops,
                    o.best_masked.map_or("-".into(), |i| i.to_string()),
                    name_of(o.best_masked),
                    pose,
                    if ok { "right" } else { "wrong" },
                    match (o.picked, o.probability) {
                        (true, Some(p)) => format!("p {p:.2}: sure, picks it"),
                        (false, Some(p)) => format!("p {p:.2}: not sure, would ask"),
                        (true, None) => format!("confidence {:.2}: sure", o.confidence_masked),
                        (false, None) => format!("confidence {:.2}: unsure", o.confidence_masked),
                    }
                )
            }
        };
        if !json {
            println!("  {line}");
        }
    }
    if json {
        let v = serde_json::json!({"seed": seed, "objects": t.objects.len(), "scored": scored, "right": right, "picked": picked, "picked_right": picked_right, "trials": rows});
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        println!(
            "{right} of {scored} right; the robot would act on {picked} ({picked_right} of them right) and ask about {}. `gazepick eval identify` runs the paper's 800-trial protocol; `gazepick generate --wearer` writes such trials as MCAP logs for `gazepick run`.",
            scored - picked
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
