//! `gazepick generate`: scenes from a spec, as MCAP logs + PNG previews + a JSON index.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{bail, Context, Result};
use gazepick_sim::catalog::Catalog;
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
    let (spec, spec_file) = match spec {
        Some(p) => (SceneSpec::from_file(p)?, p.display().to_string()),
        None => {
            (SceneSpec::parse(gazepick_sim::spec::DEFAULT_SPEC, "scenes/default.toml")?, "scenes/default.toml".into())
        }
    };
    let catalog = match catalog {
        Some(p) => Catalog::from_file(p)?,
        None => Catalog::builtin()?,
    };
    let pool = spec.pool_indices(&catalog, &spec_file)?;
    let world = World::new(catalog).context("starting the renderer")?;
    Ok(Loaded { spec, spec_file, world, pool })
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

/// Write `bytes` to `path` through a temporary file and a rename: a crash never leaves a
/// truncated file under the final name.
fn write_atomic(path: &Path, write: impl FnOnce(&mut std::fs::File) -> Result<()>) -> Result<()> {
    let tmp = path.with_extension("partial");
    let mut f = std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
    write(&mut f).with_context(|| format!("writing {}", tmp.display()))?;
    f.sync_all().ok();
    std::fs::rename(&tmp, path).with_context(|| format!("renaming {} to {}", tmp.display(), path.display()))?;
    Ok(())
}

#[allow(clippy::too_many_arguments)]
pub fn run(
    spec: Option<PathBuf>,
    catalog: Option<PathBuf>,
    seed: Option<u64>,
    count: Option<usize>,
    out: &Path,
    shard: Option<&str>,
    no_mcap: bool,
) -> Result<()> {
    let mut l = load(spec.as_deref(), catalog.as_deref())?;
    let seed = seed.unwrap_or(l.spec.seed);
    let count = count.unwrap_or(l.spec.count);
    let (shard_i, shard_n) = shard.map(parse_shard).transpose()?.unwrap_or((0, 1));
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let indices: Vec<usize> = (0..count).filter(|i| i % shard_n == shard_i).collect();
    let bar = crate::progress(indices.len() as u64, "generating");
    let index_name = if shard_n > 1 { format!("index-{shard_i}-of-{shard_n}.json") } else { "index.json".into() };
    let index_path = out.join(index_name);
    let mut entries = Vec::new();
    let started = std::time::Instant::now();
    let mut result = Ok(());
    for &i in &indices {
        let s = scene_seed(seed, i as u64);
        let scene = match l.world.generate(&l.spec, &l.pool, s) {
            Ok(sc) => sc,
            Err(e) => {
                result = Err(anyhow::Error::new(e).context(format!("scene {i} of {}", l.spec_file)));
                break;
            }
        };
        let stem = format!("scene_{i:05}");
        let mcap = out.join(format!("{stem}.mcap"));
        let png = out.join(format!("{stem}.png"));
        // Stamps: scene i at 1 s + i * 1 s, so logs can be merged and stay ordered.
        let stamp_ns = 1_000_000_000 * (i as i64 + 1);
        if !no_mcap {
            write_atomic(&mcap, |f| {
                let mut w = std::io::BufWriter::new(f);
                gazepick_sim::record::write_scene(&mut w, &scene, stamp_ns)?;
                w.flush()?;
                Ok(())
            })?;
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
    });
    write_atomic(&index_path, |f| Ok(f.write_all(serde_json::to_string_pretty(&index)?.as_bytes())?))?;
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
