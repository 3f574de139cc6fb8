//! Stacked objects through the core's estimate with `stacks.enabled` (`estimate --split-stacks`),
//! on seeded scenes of scenes/stacked.toml that were not used to choose its thresholds (seed
//! 4242), against the exact truth: asserted floors, and nothing split on occlusion200's scenes
//! that was not split without it.

use gazepick_core::robot::estimate::EstimateOptions;
use gazepick_eval::shape::shape_eval;
use gazepick_sim::catalog::Catalog;
use gazepick_sim::scene::World;
use gazepick_sim::spec::{SceneSpec, OCCLUSION200_SPEC, STACKED_SPEC};

fn opts(split: bool) -> EstimateOptions {
    let mut o = EstimateOptions::default();
    o.stacks.enabled = split;
    o
}

#[test]
fn stacks_are_split_and_fitted_and_single_objects_are_not_split() -> anyhow::Result<()> {
    let mut world = World::new(Catalog::builtin()?)?;
    let spec = SceneSpec::parse(STACKED_SPEC, "stacked.toml")?;
    let pool = spec.pool_indices(&world.catalog, "stacked.toml")?;
    let split = shape_eval(&mut world, &spec, &pool, 4242, 16, &opts(true), |_| {})?;
    let whole = shape_eval(&mut world, &spec, &pool, 4242, 16, &opts(false), |_| {})?;
    let role = |r: &gazepick_eval::shape::ShapeReport, name: &str| r.by_role.get(name).cloned().unwrap_or_default();
    for name in ["carried", "carrying"] {
        let (s, w) = (role(&split, name), role(&whole, name));
        eprintln!(
            "{name}: one {}/{} split ({:.1} mm over {}), {}/{} whole ({:.1} mm over {})",
            s.one,
            s.objects,
            s.shape_error_m * 1e3,
            s.found,
            w.one,
            w.objects,
            w.shape_error_m * 1e3,
            w.found
        );
        assert!(s.objects >= 16, "{name}: {} objects", s.objects);
        // Floors below the 200-scene figures (docs/BENCHMARKS.md), so seeds can vary.
        assert!(s.one_share() >= 0.75, "{name}: {:.2} found as one", s.one_share());
        assert!(w.one_share() <= 0.2, "{name}: {:.2} found as one without splitting", w.one_share());
        assert!(s.shape_error_m <= 0.009, "{name}: {:.1} mm", s.shape_error_m * 1e3);
        assert!(s.found > w.found, "{name}: {} found split, {} whole", s.found, w.found);
    }
    // Objects on the table alone stay whole.
    let (s, w) = (role(&split, "alone"), role(&whole, "alone"));
    assert!(s.one + 1 >= w.one, "alone: {} one split, {} whole", s.one, w.one);

    let occ = SceneSpec::parse(OCCLUSION200_SPEC, "occlusion200")?;
    let pool = occ.pool_indices(&world.catalog, "occlusion200")?;
    let split = shape_eval(&mut world, &occ, &pool, 4242, 16, &opts(true), |_| {})?;
    let whole = shape_eval(&mut world, &occ, &pool, 4242, 16, &opts(false), |_| {})?;
    let (s, w) = (role(&split, "alone"), role(&whole, "alone"));
    assert_eq!(
        (s.one, s.split, s.merged),
        (w.one, w.split, w.merged),
        "occlusion200: splitting changed single objects"
    );
    assert!((split.mean_shape_error_m - whole.mean_shape_error_m).abs() < 1e-4);
    Ok(())
}
