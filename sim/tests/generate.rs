//! Scene generation: determinism, the spec's constraints on 100 seeds, bounded failure.

use gazepick_core::base::rng::SplitMix64;
use gazepick_sim::catalog::Catalog;
use gazepick_sim::layout::{self, TIPPED_RAD};
use gazepick_sim::scene::{scene_seed, World};
use gazepick_sim::spec::{SceneSpec, DEFAULT_SPEC, OCCLUSION200_SPEC};
use glam::DVec3;

fn world() -> anyhow::Result<World> {
    Ok(World::new(Catalog::builtin()?)?)
}

/// Settled poses of the default spec's scene with seed 7, hashed (`layout::pose_hash`); the same
/// in release and debug builds here. rapier3d's
/// `enhanced-determinism`, libm trigonometry and our own seeded RNG make this the same on every
/// platform; a deliberate change to layouts changes it (update it then, and say so).
const GOLDEN_POSE_HASH_SEED_7: &str = "5930c7f6925454c7";

#[test]
fn same_seed_same_scene() -> anyhow::Result<()> {
    let mut w = world()?;
    let spec = SceneSpec::parse(DEFAULT_SPEC, "default")?;
    let pool = spec.pool_indices(&w.catalog, "default")?;
    let a = w.generate(&spec, &pool, 7)?;
    let b = w.generate(&spec, &pool, 7)?;
    assert_eq!(a.truth.pose_hash, b.truth.pose_hash);
    assert_eq!(a.truth.id_hash, b.truth.id_hash);
    assert_eq!(a.depth_mm, b.depth_mm);
    assert_eq!(a.rgb, b.rgb);
    let c = w.generate(&spec, &pool, 8)?;
    assert_ne!(a.truth.pose_hash, c.truth.pose_hash);
    assert_ne!(a.truth.id_hash, c.truth.id_hash);
    // Physics alone, from a fresh catalog: bit-identical poses.
    let assets = layout::build_assets(&w.catalog);
    let mut rng = SplitMix64::new(99);
    let mut l1 = loop {
        if let Ok(l) = layout::propose(&spec, &w.catalog, &assets, &pool, &mut rng) {
            break l;
        }
    };
    let mut l2 = l1.clone();
    let _ = layout::settle(&mut l1, &spec, &w.catalog, &assets);
    let _ = layout::settle(&mut l2, &spec, &w.catalog, &w.assets);
    assert_eq!(layout::pose_hash(&l1), layout::pose_hash(&l2));
    assert_eq!(a.truth.pose_hash, GOLDEN_POSE_HASH_SEED_7);
    Ok(())
}

fn check_constraints(spec_text: &str, name: &str, seeds: u64) -> anyhow::Result<()> {
    let mut w = world()?;
    let spec = SceneSpec::parse(spec_text, name)?;
    let pool = spec.pool_indices(&w.catalog, name)?;
    let [lo, hi] = spec.objects.visible_fraction;
    for i in 0..seeds {
        let s = w.generate(&spec, &pool, scene_seed(spec.seed, i))?;
        let t = &s.layout.table;
        assert_eq!(s.truth.objects.len(), spec.objects.count);
        let mut occluded = 0;
        for (k, o) in s.truth.objects.iter().enumerate() {
            let sq = o.superquadric;
            // Standing upright on the table, not on another object, not off its edge.
            let up = sq.rotation * DVec3::Z;
            assert!(up.z > TIPPED_RAD.cos(), "scene {i}: {} tilted {:.1}°", o.name, up.z.acos().to_degrees());
            let bottom = sq.center_m.z - sq.size_m[2] * up.z;
            assert!(
                (bottom - t.height_m).abs() < 0.006,
                "scene {i}: {} bottom {:.4} vs table {:.4}",
                o.name,
                bottom,
                t.height_m
            );
            let rel = sq.center_m.truncate() - t.center_m;
            assert!(rel.x.abs() < t.half_m.x && rel.y.abs() < t.half_m.y, "scene {i}: {} off the table", o.name);
            assert!(
                o.visible_fraction >= lo && o.visible_fraction <= hi,
                "scene {i}: {} visible {}",
                o.name,
                o.visible_fraction
            );
            occluded += usize::from(o.visible_fraction < spec.objects.occluded_below);
            assert_eq!(o.id, k as u32 + 1);
            let b = o.unoccluded_bbox_px.ok_or_else(|| anyhow::anyhow!("no box"))?;
            assert!(b[0] > 0 && b[1] > 0 && b[2] < s.frame.width_px && b[3] < s.frame.height_px);
            for p in &s.layout.objects[k + 1..] {
                let gap = layout::gap_m(&w.assets, &s.layout.objects[k], p).unwrap_or(0.0);
                assert!(gap >= spec.objects.min_gap_m, "scene {i}: {} and {} {gap:.4} m apart", o.name, p.name);
            }
        }
        assert!(occluded >= spec.objects.min_occluded, "scene {i}: {occluded} occluded");
    }
    Ok(())
}

#[test]
fn constraints_hold_on_100_seeds_of_the_default_spec() -> anyhow::Result<()> {
    check_constraints(DEFAULT_SPEC, "default", 100)
}

#[test]
fn constraints_hold_on_100_seeds_of_occlusion200() -> anyhow::Result<()> {
    check_constraints(OCCLUSION200_SPEC, "occlusion200", 100)
}

#[test]
fn unmeetable_visibility_ends_after_the_attempt_budget() -> anyhow::Result<()> {
    let mut w = world()?;
    // Valid ranges, but four objects that must all be nearly fully visible while three are hidden.
    let spec = SceneSpec::parse(
        "name = \"hard\"\nmax_attempts = 25\n[objects]\ncount = 4\nvisible_fraction = [0.97, 1.0]\nmin_occluded = 3\noccluded_below = 0.98\n",
        "hard.toml",
    )?;
    let pool = spec.pool_indices(&w.catalog, "hard.toml")?;
    let e = w.generate(&spec, &pool, 1).map(|_| ()).map_err(|e| e.to_string());
    let m = e.err().unwrap_or_default();
    assert!(m.contains("25 attempts") && m.contains("spec hard"), "{m}");
    assert!(m.contains("too few occluded") || m.contains("visibility"), "{m}");
    Ok(())
}

#[test]
fn empty_tables_and_crowded_tables_generate_and_estimate() -> anyhow::Result<()> {
    use gazepick_core::robot::estimate::{estimate_scene, EstimateOptions};
    let mut w = world()?;
    let empty = SceneSpec::parse("name = \"empty\"\n[objects]\ncount = 0\nmin_occluded = 0\n", "empty.toml")?;
    let pool = empty.pool_indices(&w.catalog, "empty.toml")?;
    let s = w.generate(&empty, &pool, 1)?;
    assert!(s.truth.objects.is_empty());
    assert!(s.frame.ids.iter().all(|&id| id == 0 || id >= gazepick_sim::render::ID_ROOM));
    let est = estimate_scene(&s.cloud()?, &EstimateOptions::default())?;
    assert!(est.objects.is_empty(), "{} objects on an empty table", est.objects.len());

    let crowded = SceneSpec::parse(
        "name = \"crowded\"\n[table]\ndepth_m = [1.0, 1.2]\nwidth_m = [1.6, 1.8]\n[camera]\ndistance_m = [0.5, 1.5]\n\
         tilt_deg = [-50.0, -35.0]\n[objects]\ncount = 10\narea_m = [0.6, 0.9]\nmin_occluded = 2\n\
         visible_fraction = [0.2, 1.0]\n",
        "crowded.toml",
    )?;
    let pool = crowded.pool_indices(&w.catalog, "crowded.toml")?;
    let s = w.generate(&crowded, &pool, 4)?;
    assert_eq!(s.truth.objects.len(), 10);
    let ids: std::collections::BTreeSet<u32> = s.truth.objects.iter().map(|o| o.id).collect();
    assert_eq!(ids, (1..=10).collect());
    let est = estimate_scene(&s.cloud()?, &EstimateOptions::default())?;
    let found = s
        .truth
        .objects
        .iter()
        .filter(|o| {
            est.nearest(o.superquadric.center_m)
                .is_some_and(|e| e.superquadric.center_m.distance(o.superquadric.center_m) < 0.05)
        })
        .count();
    assert!(found >= 9, "{found} of 10 found on a crowded table");
    Ok(())
}

/// The layout alone (no renderer: what the browser runs) replays a generated scene's kept attempt
/// to the same settled poses.
#[test]
fn replaying_the_kept_attempt_gives_the_scenes_pose_hash() -> anyhow::Result<()> {
    let mut w = world()?;
    let mut most = 0;
    let cases = [(DEFAULT_SPEC, "default", 7), (DEFAULT_SPEC, "default", scene_seed(11, 0))]
        .into_iter()
        .chain((0..6).map(|i| (OCCLUSION200_SPEC, "occlusion200", scene_seed(1, i))));
    for (text, name, seed) in cases {
        let spec = SceneSpec::parse(text, name)?;
        let pool = spec.pool_indices(&w.catalog, name)?;
        let scene = w.generate(&spec, &pool, seed)?;
        let layout = layout::replay_attempt(&spec, &w.catalog, &w.assets, &pool, seed, scene.truth.attempts)
            .map_err(|r| anyhow::anyhow!("{name} seed {seed}: {}", r.name()))?;
        assert_eq!(
            format!("{:016x}", layout::pose_hash(&layout)),
            scene.truth.pose_hash,
            "{name} seed {seed}, attempt {}",
            scene.truth.attempts
        );
        most = most.max(scene.truth.attempts);
    }
    // Some scene kept a later attempt: the replay skips rejected proposals, not just the first.
    assert!(most > 1, "every scene kept its first attempt; pick seeds with a rejection");
    Ok(())
}

/// The clean sensor of the figures before issue 28 (`[sensor] preset = "clean"`) gives the same
/// poses, ids and depth as then, bit for bit, on the software renderer (Mesa lavapipe) that CI and
/// this machine use: old figures stay reproducible. Depth and ids are renderer output, so another
/// GPU may differ in a few edge pixels; the pose hash is platform-independent.
#[test]
fn the_clean_preset_reproduces_the_old_sensor() -> anyhow::Result<()> {
    let mut w = world()?;
    let text = DEFAULT_SPEC.replacen("preset = \"xtion\"", "preset = \"clean\"", 1);
    assert_ne!(text, DEFAULT_SPEC, "the default spec names its sensor preset");
    let spec = SceneSpec::parse(&text, "default")?;
    let pool = spec.pool_indices(&w.catalog, "default")?;
    let s = w.generate(&spec, &pool, 7)?;
    let depth_hash = format!("{:016x}", layout::fnv1a(s.depth_mm.iter().flat_map(|v| v.to_le_bytes())));
    assert_eq!(s.truth.pose_hash, GOLDEN_POSE_HASH_SEED_7);
    assert_eq!(s.truth.id_hash, "79e4bca85ed2d746");
    assert_eq!(depth_hash, "675ede0d7c00d3c6");
    Ok(())
}
