//! `gazepick generate`: scenes from a spec, as MCAP logs + PNG previews + a JSON index.

use std::io::Write;
use std::path::{Path, PathBuf};

mod wearer;

pub use wearer::first_trial;
use wearer::trials;

use crate::output::{write_atomic, OutputDir};
use anyhow::{bail, Context, Result};
use gazepick_core::base::file::{read_text_capped, MAX_TEXT_BYTES};
use gazepick_sim::catalog::Catalog;
use gazepick_sim::dataset::{pools, scene_crops, split_of};
use gazepick_sim::egocam::Egocam;
use gazepick_sim::scene::Scene;
use gazepick_sim::scene::{scene_seed, World};
use gazepick_sim::spec::SceneSpec;

/// A spec, the catalog and the pool, loaded and checked.
pub struct Loaded {
    pub spec: SceneSpec,
    pub spec_file: String,
    pub world: World,
    pub pool: Vec<usize>,
}

/// Load `--spec` (default: the embedded `scenes/default.toml`) and `--catalog` (default: the
/// embedded `scenes/catalog.toml`), and start the renderer.
pub fn load(spec: Option<&Path>, catalog: Option<&Path>) -> Result<Loaded> {
    match spec {
        None => load_text(gazepick_sim::spec::DEFAULT_SPEC, "scenes/default.toml", catalog),
        Some(p) => {
            let text = read_text_capped(p, MAX_TEXT_BYTES, "scene spec")?;
            load_text(&text, &p.display().to_string(), catalog)
        }
    }
}

/// Load a spec text (named `file` in errors) and the catalog.
pub fn load_text(text: &str, file: &str, catalog: Option<&Path>) -> Result<Loaded> {
    let spec = SceneSpec::parse(text, file)?;
    let catalog = match catalog {
        Some(p) => Catalog::from_file(p)?,
        None => Catalog::builtin()?,
    };
    let pool = spec.pool_indices(&catalog, file)?;
    let world = World::new(catalog).context("starting the renderer")?;
    Ok(Loaded { spec, spec_file: file.into(), world, pool })
}

/// `i/N`: this process renders scenes with `index % N == i`.
pub fn parse_shard(s: &str) -> Result<(usize, usize)> {
    let (i, n) = s.split_once('/').with_context(|| format!("--shard {s:?}: expected i/N"))?;
    let (i, n): (usize, usize) = (i.trim().parse().context("--shard i")?, n.trim().parse().context("--shard N")?);
    if n == 0 || i >= n {
        bail!("--shard {s:?}: need 0 <= i < N");
    }
    Ok((i, n))
}

/// The scenes of a run: spec, catalog, seeds, output and shard (shared by `generate` and
/// `dataset`).
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Scene spec TOML (default: the embedded scenes/default.toml; for `dataset`,
    /// scenes/dataset.toml).
    #[arg(long)]
    pub spec: Option<PathBuf>,
    /// Object catalog TOML (default: the embedded scenes/catalog.toml).
    #[arg(long)]
    pub catalog: Option<PathBuf>,
    /// First seed (default: the spec's `seed`).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Scenes (default: the spec's `count`).
    #[arg(long)]
    pub count: Option<usize>,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// `i/N`: only scenes with index % N == i (for batch systems; merge the indices).
    #[arg(long)]
    pub shard: Option<String>,
    /// Replace the files of an earlier run in `--out` (this shard's), and remove those of them
    /// this run does not write, so the folder matches its index. Without it a folder holding
    /// such files is refused.
    #[arg(long)]
    pub overwrite: bool,
}

/// `--count` within [`gazepick_sim::spec::MAX_SCENES`].
fn checked_count(count: usize) -> Result<usize> {
    let max = gazepick_sim::spec::MAX_SCENES;
    if count > max {
        bail!("--count {count}: at most {max} scenes in one run; shard larger batches (--shard i/N)");
    }
    Ok(count)
}

/// The scene index in a generated file name (`scene_00012.mcap`, `scene_00012_pupil`,
/// `crops/000012_03_robot_plain.png`): the digits after `prefix` up to the first non-digit.
fn scene_index_of(name: &str, prefix: &str) -> Option<usize> {
    let rest = name.strip_prefix(prefix)?;
    let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
    (!digits.is_empty() && rest.len() > digits.len()).then(|| digits.parse().ok()).flatten()
}

/// `gazepick generate` arguments.
#[derive(Debug, clap::Args)]
pub struct Args {
    #[command(flatten)]
    pub run: RunArgs,
    /// Skip the MCAP logs (previews and index only).
    #[arg(long)]
    pub no_mcap: bool,
    /// Also write each scene's clean robot renders, raw little-endian, row-major:
    /// `scene_NNNNN_ids.u32` (instance ids), `scene_NNNNN_depth.f32` (depth along the optical
    /// axis, m, 0 where nothing) and `scene_NNNNN_rgb.u8` (RGB8), before the sensor model: what
    /// the page's own renders are compared with (docs/FORMATS.md). With --wearer also the
    /// glasses frame in the middle of the first trial's dwell, before JPEG coding:
    /// `scene_NNNNN_wearer_ids.u32` and `scene_NNNNN_wearer_rgb.u8`.
    #[arg(long)]
    pub clean_renders: bool,
    /// Add a wearer trial per scene (`[wearer]` in the spec): glasses video, gaze and trial truth
    /// in the MCAP, a preview strip, and with --pupil a Pupil Cloud export.
    #[arg(long)]
    pub wearer: bool,
    /// Target object of the trials (index in the scene, 0-based; default: drawn from the seed).
    #[arg(long)]
    pub target: Option<usize>,
    /// Also write each trial as a Pupil Cloud "Timeseries + Scene Video" export
    /// (`scene_NNNNN_pupil/`: gaze.csv, world_timestamps.csv, fixations.csv, blinks.csv,
    /// scene_camera.json, frames/*.png).
    #[arg(long, requires = "wearer")]
    pub pupil: bool,
    /// A session: the wearer makes this many picks one after the other in each log (objects in
    /// a seeded random order, the next object after the last; one calibration offset for the
    /// whole session), each pick its own `/gazepick/trial`. 1: one trial (at --target).
    #[arg(long, default_value_t = 1, requires = "wearer", conflicts_with_all = ["pupil", "target"],
          value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=64))]
    pub picks: usize,
    /// Render every n-th glasses frame only (1: all 30 Hz frames; frames cost ~0.3-0.7 s each
    /// on a software renderer).
    #[arg(long, default_value_t = 1, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..))]
    pub frame_step: usize,
    /// Write the glasses' pose on /tf at every gaze sample (200 Hz, as a head tracker fused with
    /// the glasses' IMU would) instead of at every scene frame (30 Hz): a live node then need
    /// not wait up to a frame for the pose after a gaze sample (docs/BENCHMARKS.md, "Live").
    #[arg(long, requires = "wearer")]
    pub pose_at_gaze: bool,
    /// Robot views per log: the scene's own and `N - 1` more, 1 s apart, from the robot turned
    /// round the table by up to `--head-sweep` degrees either side (its camera pose on /tf per
    /// view; `estimate --views` fuses them).
    #[arg(long, default_value_t = 1, value_parser = clap::builder::RangedU64ValueParser::<usize>::new().range(1..=16))]
    pub views: usize,
    /// See `--views`, degrees.
    #[arg(long, default_value_t = 20.0)]
    pub head_sweep: f64,
}

/// The robot's extra views of `scene` (`--views`, `--head-sweep`), after `stamp_ns` 1 s apart.
fn robot_views(l: &mut Loaded, scene: &Scene, args: &Args) -> Result<Vec<gazepick_sim::views::SceneView>> {
    if args.views <= 1 {
        return Ok(Vec::new());
    }
    let poses = gazepick_sim::views::sweep_poses(&scene.layout, args.head_sweep, args.views)
        .context("the robot camera does not look down at the table: no views round it")?;
    let mut views = Vec::new();
    for (k, pose) in poses.into_iter().enumerate().skip(1) {
        let mut rng = gazepick_sim::views::view_rng(scene.truth.seed, k);
        views.push(l.world.render_view(&l.spec, scene, pose, &mut rng)?);
    }
    Ok(views)
}

/// `gazepick dataset` arguments.
#[derive(Debug, clap::Args)]
pub struct DatasetArgs {
    #[command(flatten)]
    pub run: RunArgs,
}

pub fn run(args: &Args) -> Result<()> {
    if !(args.head_sweep.is_finite() && (0.0..=90.0).contains(&args.head_sweep)) {
        bail!("--head-sweep {}: must be 0-90 degrees", args.head_sweep);
    }
    let RunArgs { spec, catalog, seed, count, out, shard, overwrite } = &args.run;
    let (out, no_mcap, shard) = (out.as_path(), args.no_mcap, shard.as_deref());
    let mut l = load(spec.as_deref(), catalog.as_deref())?;
    let seed = &seed.unwrap_or(l.spec.seed);
    let ego = args.wearer.then(|| Egocam::new(l.spec.wearer.profile.camera()));
    let count = checked_count(count.unwrap_or(l.spec.count))?;
    let (shard_i, shard_n) = shard.map(parse_shard).transpose()?.unwrap_or((0, 1));
    let indices: Vec<usize> = (0..count).filter(|i| i % shard_n == shard_i).collect();
    let index_name = if shard_n > 1 { format!("index-{shard_i}-of-{shard_n}.json") } else { "index.json".into() };
    // Ours: this shard's scene files and its index (top level only).
    let ours = |rel: &Path| {
        let name = rel.to_string_lossy();
        rel.components().count() == 1
            && (name == index_name.as_str() || scene_index_of(&name, "scene_").is_some_and(|i| i % shard_n == shard_i))
    };
    let mut dir = OutputDir::prepare(out, ours, *overwrite)?;
    let bar = crate::progress(indices.len() as u64, "generating");
    let index_path = dir.path(&index_name);
    let mut entries = Vec::new();
    let started = std::time::Instant::now();
    let mut result = Ok(());
    for &i in &indices {
        let s = scene_seed(*seed, i as u64);
        let scene = match l.world.generate(&l.spec, &l.pool, s) {
            Ok(sc) => sc,
            Err(e) => {
                result = Err(anyhow::Error::new(e).context(format!("scene {i} of {}", l.spec_file)));
                break;
            }
        };
        let stem = format!("scene_{i:05}");
        // Stamps: scene i at 1 s + i * 1 s, so logs can be merged and stay ordered.
        let stamp_ns = 1_000_000_000 * (i as i64 + 1);
        let glasses = match &ego {
            Some(ego) => match trials(&mut l, ego, &scene, args, stamp_ns, &stem, &mut dir) {
                Ok(g) => Some(g),
                Err(e) => {
                    result = Err(e.context(format!("scene {i}: wearer trial")));
                    break;
                }
            },
            None => None,
        };
        let mcap = dir.path(format!("{stem}.mcap"));
        let png = dir.path(format!("{stem}.png"));
        let views = match robot_views(&mut l, &scene, args) {
            Ok(v) => v,
            Err(e) => {
                result = Err(e.context(format!("scene {i}: robot views")));
                break;
            }
        };
        if !no_mcap {
            write_atomic(&mcap, |f| {
                let mut w = std::io::BufWriter::new(f);
                let logs: Vec<gazepick_sim::record::GlassesLog<'_>> = glasses
                    .iter()
                    .flatten()
                    .map(|(t, frames)| gazepick_sim::record::GlassesLog {
                        trial: t,
                        frames,
                        jpeg_quality: 90,
                        pose_at_gaze: args.pose_at_gaze,
                    })
                    .collect();
                let views: Vec<gazepick_sim::record::RobotView<'_>> = views
                    .iter()
                    .enumerate()
                    .map(|(k, view)| gazepick_sim::record::RobotView {
                        stamp_ns: stamp_ns + 1_000_000_000 * (k as i64 + 1),
                        view,
                    })
                    .collect();
                gazepick_sim::record::write_log_with_views(&mut w, &scene, stamp_ns, &logs, &views)?;
                w.flush()?;
                Ok(())
            })?;
        }
        if args.clean_renders {
            for (suffix, bytes) in gazepick_sim::preview::clean_renders(&scene.frame) {
                write_atomic(&dir.path(format!("{stem}_{suffix}")), |f| Ok(f.write_all(&bytes)?))?;
            }
        }
        let (w, h) = (scene.frame.width_px, scene.frame.height_px);
        let sheet = gazepick_sim::preview::contact_sheet(w, h, &scene.rgb, &scene.depth_mm, &scene.frame.ids, 2)?;
        write_atomic(&png, |f| Ok(f.write_all(&sheet)?))?;
        entries.push(serde_json::json!({
            "index": i,
            "seed": s,
            "mcap": (!no_mcap).then(|| format!("{stem}.mcap")),
            "preview": format!("{stem}.png"),
            "attempts": scene.truth.attempts,
            "pose_hash": scene.truth.pose_hash,
            "trial": glasses.as_ref().and_then(|g| g.first()).map(|(t, frames)| serde_json::json!({
                "target": t.target, "target_name": t.target_name, "seed": t.seed,
                "dwell_ns": t.dwell_ns, "samples": t.samples.len(), "frames": frames.len(),
                "pupil": args.pupil.then(|| format!("{stem}_pupil")),
            })),
            "picks": glasses.as_ref().filter(|g| g.len() > 1).map(|g| g.iter().map(|(t, frames)| serde_json::json!({
                "target": t.target, "target_name": t.target_name, "seed": t.seed, "start_ns": t.start_ns,
                "dwell_ns": t.dwell_ns, "frames": frames.len(), "calibration_offset_deg": t.calibration_offset_deg,
            })).collect::<Vec<_>>()),
            "objects": scene.truth.objects.iter().map(|o| serde_json::json!({
                "id": o.id, "name": o.name, "visible_fraction": o.visible_fraction, "bbox_px": o.bbox_px,
            })).collect::<Vec<_>>(),
        }));
        bar.inc(1);
    }
    bar.finish_and_clear();
    // The index lists what was written, also when a later scene failed.
    let index = serde_json::json!({
        "spec": l.spec.name,
        "spec_file": l.spec_file,
        "seed": seed,
        "count": count,
        "shard": [shard_i, shard_n],
        "adapter": l.world.renderer.adapter,
        "seconds": started.elapsed().as_secs_f64(),
        "scenes": entries,
        "complete": result.is_ok(),
    });
    write_atomic(&index_path, |f| Ok(f.write_all(serde_json::to_string_pretty(&index)?.as_bytes())?))?;
    if *overwrite {
        dir.remove_stale(ours)?;
    }
    result?;
    let secs = started.elapsed().as_secs_f64();
    eprintln!(
        "wrote {} scenes to {} in {:.1} s ({:.2} scenes/s) on {}",
        entries.len(),
        out.display(),
        secs,
        entries.len() as f64 / secs.max(1e-9),
        l.world.renderer.adapter
    );
    Ok(())
}

/// `gazepick dataset`: crops of every scene, `index.jsonl` and `dataset.json`.
pub fn dataset(args: &DatasetArgs) -> Result<()> {
    let args = &args.run;
    let mut l = match &args.spec {
        Some(p) => load(Some(p), args.catalog.as_deref())?,
        None => load_text(gazepick_sim::spec::DATASET_SPEC, "scenes/dataset.toml", args.catalog.as_deref())?,
    };
    let seed = args.seed.unwrap_or(l.spec.seed);
    let count = checked_count(args.count.unwrap_or(l.spec.count))?;
    let (shard_i, shard_n) = args.shard.as_deref().map(parse_shard).transpose()?.unwrap_or((0, 1));
    let (train_pool, test_pool) = pools(&l.spec, &l.world.catalog, &l.pool, &l.spec_file)?;
    let out = args.out.as_path();
    let ego = Egocam::new(l.spec.wearer.profile.camera());
    let indices: Vec<usize> = (0..count).filter(|i| i % shard_n == shard_i).collect();
    let suffix = if shard_n > 1 { format!("-{shard_i}-of-{shard_n}") } else { String::new() };
    let (index_name, summary_name) = (format!("index{suffix}.jsonl"), format!("dataset{suffix}.json"));
    // Ours: this shard's crops and its index and summary.
    let ours = |rel: &Path| {
        let name = rel.to_string_lossy();
        name == index_name.as_str()
            || name == summary_name.as_str()
            || scene_index_of(&name, "crops/").is_some_and(|i| i % shard_n == shard_i)
    };
    let mut dir = OutputDir::prepare(out, ours, args.overwrite)?;
    std::fs::create_dir_all(out.join("crops")).with_context(|| format!("creating {}", out.display()))?;
    let bar = crate::progress(indices.len() as u64, "dataset");
    let index_path = dir.path(&index_name);
    let mut lines = String::new();
    let mut counts = std::collections::BTreeMap::<String, usize>::new();
    let mut stats = gazepick_sim::dataset::SceneStats::default();
    let started = std::time::Instant::now();
    let mut result = Ok(());
    for &i in &indices {
        let s = scene_seed(seed, i as u64);
        let split = split_of(&l.spec.dataset, s);
        let pool = if split == gazepick_sim::dataset::Split::Test { &test_pool } else { &train_pool };
        let step = (|| -> Result<()> {
            let scene = l.world.generate(&l.spec, pool, s)?;
            let stamp_ns = 1_000_000_000 * (i as i64 + 1);
            let (crops, st) = scene_crops(&mut l.world, &ego, &l.spec, &scene, i, split, stamp_ns)?;
            stats.trials += st.trials;
            stats.not_visible += st.not_visible;
            stats.gaze_outside += st.gaze_outside;
            for c in crops {
                let png = gazepick_sim::preview::png_rgb(c.width_px, c.height_px, &c.rgb)?;
                let path = dir.path(&c.record.file);
                std::fs::write(&path, png).with_context(|| format!("writing {}", path.display()))?;
                let camera = serde_json::to_value(c.record.camera)?;
                let key = format!("{}/{}/{}", split.name(), camera.as_str().unwrap_or("?"), c.record.variant);
                *counts.entry(key).or_default() += 1;
                lines.push_str(&serde_json::to_string(&c.record)?);
                lines.push('\n');
            }
            Ok(())
        })();
        if let Err(e) = step {
            result = Err(e.context(format!("scene {i} (seed {s}) of {}", l.spec_file)));
            break;
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    // The index lists every crop written, also when a later scene failed.
    write_atomic(&index_path, |f| Ok(f.write_all(lines.as_bytes())?))?;
    let summary = serde_json::json!({
        "spec": l.spec.name,
        "spec_file": l.spec_file,
        "seed": seed,
        "count": count,
        "shard": [shard_i, shard_n],
        "held_out": l.spec.dataset.held_out,
        "splits": l.spec.dataset.splits,
        "crops": counts,
        "trials": stats,
        "adapter": l.world.renderer.adapter,
        "seconds": started.elapsed().as_secs_f64(),
        "complete": result.is_ok(),
    });
    let summary_path = dir.path(&summary_name);
    write_atomic(&summary_path, |f| Ok(f.write_all(serde_json::to_string_pretty(&summary)?.as_bytes())?))?;
    if args.overwrite {
        dir.remove_stale(ours)?;
    }
    result?;
    let total: usize = counts.values().sum();
    eprintln!(
        "wrote {total} crops from {} scenes to {} in {:.1} s ({:?}; {} trials, {} targets not visible, {} gaze outside)",
        indices.len(),
        out.display(),
        started.elapsed().as_secs_f64(),
        counts,
        stats.trials,
        stats.not_visible,
        stats.gaze_outside
    );
    Ok(())
}

/// `gazepick stretch`.
#[derive(Debug, clap::Args)]
pub struct StretchArgs {
    /// A log of `gazepick generate --wearer` (one scene, one trial).
    pub input: PathBuf,
    /// The long log to write (not overwritten without `--overwrite`).
    pub out: PathBuf,
    /// Its length, s.
    #[arg(long, default_value_t = 60.0)]
    pub seconds: f64,
    /// Robot frames (depth, colour, camera infos) per second.
    #[arg(long, default_value_t = 30.0)]
    pub robot_hz: f64,
    /// Replace `out` when it exists.
    #[arg(long)]
    pub overwrite: bool,
}

/// Write the stretched log through a temporary file, then say what it holds.
pub fn stretch(args: &StretchArgs) -> Result<()> {
    crate::output::check_output(&args.out, &[args.input.as_path()])?;
    if args.out.exists() && !args.overwrite {
        anyhow::bail!("{} exists: pass --overwrite to replace it", args.out.display());
    }
    let input = gazepick_core::base::file::read_mcap(&args.input)?;
    let mut stats = None;
    crate::output::write_atomic(&args.out, |file| {
        let out = std::io::BufWriter::new(file);
        stats = Some(gazepick_sim::record_long::stretch_log(&input, out, args.seconds, args.robot_hz)?);
        Ok(())
    })
    .with_context(|| format!("stretching {}", args.input.display()))?;
    if let Some(s) = stats {
        println!(
            "wrote {}: {:.0} s, {} robot frames, {} trials, {} messages",
            args.out.display(),
            args.seconds,
            s.robot_frames,
            s.trials,
            s.messages
        );
    }
    Ok(())
}
