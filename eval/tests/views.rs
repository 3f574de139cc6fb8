//! Views from a robot turning round the table, fused (`eval shape --views 3 --head-sweep 20`),
//! on occlusion200 scenes of the test seed 4242, against the single view of the same scenes:
//! one view through the fusion is the single-view protocol exactly, three views halve the error
//! of the objects less than half visible in the first and lower everyone's.

use gazepick_core::robot::estimate::EstimateOptions;
use gazepick_core::robot::fusion::FusionOptions;
use gazepick_eval::shape::{shape_eval, ShapeReport};
use gazepick_eval::views::views_shape_eval;
use gazepick_sim::catalog::Catalog;
use gazepick_sim::scene::World;
use gazepick_sim::spec::{SceneSpec, OCCLUSION200_SPEC};

const SCENES: usize = 16;

#[test]
fn three_views_refine_the_hidden_objects_and_one_view_is_the_single_view_protocol() -> anyhow::Result<()> {
    let mut world = World::new(Catalog::builtin()?)?;
    let spec = SceneSpec::parse(OCCLUSION200_SPEC, "occlusion200.toml")?;
    let pool = spec.pool_indices(&world.catalog, "occlusion200.toml")?;
    let fusion = FusionOptions::default();
    let single = shape_eval(&mut world, &spec, &pool, 4242, SCENES, &EstimateOptions::default(), |_| {})?;
    let one = views_shape_eval(&mut world, &spec, &pool, 4242, SCENES, &fusion, 1, 20.0, |_| {})?;
    let three = views_shape_eval(&mut world, &spec, &pool, 4242, SCENES, &fusion, 3, 20.0, |_| {})?;
    assert_eq!(one.mean_shape_error_m, single.mean_shape_error_m);
    assert_eq!((one.missed, one.spurious), (single.missed, single.spurious));
    let band = |r: &ShapeReport| r.by_visibility.get("visible 0-50 %").cloned().unwrap_or_default();
    let (b1, b3) = (band(&single), band(&three));
    eprintln!(
        "mean {:.2} -> {:.2} mm; visible < 50 %: {:.2} mm over {} -> {:.2} mm over {}; missed {} -> {}",
        single.mean_shape_error_m * 1e3,
        three.mean_shape_error_m * 1e3,
        b1.shape_error_m * 1e3,
        b1.found,
        b3.shape_error_m * 1e3,
        b3.found,
        single.missed,
        three.missed
    );
    assert!(b1.objects >= 4, "only {} objects under half visible", b1.objects);
    assert!(b3.found >= b1.found);
    assert!(b3.shape_error_m < 0.6 * b1.shape_error_m, "hidden objects: {b1:?} -> {b3:?}");
    assert!(three.mean_shape_error_m < 0.9 * single.mean_shape_error_m);
    assert!(three.missed <= single.missed && three.spurious <= single.spurious + 2);
    let v = three.views.as_ref().expect("views summary");
    assert_eq!((v.views, v.folded), (3, 2 * SCENES));
    Ok(())
}
