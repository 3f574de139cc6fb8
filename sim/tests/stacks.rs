//! Stacks (`[stacks]`, scenes/stacked.toml): every scene has its stacks, each carried object
//! rests upright on its carrier's top, a stack that topples is rejected by reason, and the spec's
//! errors name their field.

use gazepick_core::base::rng::SplitMix64;
use gazepick_sim::catalog::Catalog;
use gazepick_sim::layout::{self, Reject, TIPPED_RAD};
use gazepick_sim::scene::{scene_seed, World};
use gazepick_sim::spec::{SceneSpec, OCCLUSION200_SPEC, STACKED_SPEC};
use glam::DVec3;

#[test]
fn stacked_scenes_have_settled_stacks_recorded_in_the_truth() -> anyhow::Result<()> {
    let mut w = World::new(Catalog::builtin()?)?;
    let spec = SceneSpec::parse(STACKED_SPEC, "stacked.toml")?;
    let pool = spec.pool_indices(&w.catalog, "stacked.toml")?;
    let roles = spec.stack_roles(&w.catalog);
    let mut stacks = 0;
    let mut toppled = 0;
    for i in 0..6 {
        let s = w.generate(&spec, &pool, scene_seed(spec.seed, i))?;
        toppled += s.truth.rejections.get("toppled").copied().unwrap_or(0);
        let carried: Vec<_> = s.truth.objects.iter().filter(|o| o.supported_by.is_some()).collect();
        assert!(carried.len() >= spec.stacks.min_stacks, "scene {i}: {} stacks", carried.len());
        for o in carried {
            stacks += 1;
            let below = s.truth.objects.iter().find(|c| Some(c.id) == o.supported_by).expect("carrier in the truth");
            assert!(below.supported_by.is_none(), "scene {i}: max_levels 2 but {} stands on a carried object", o.name);
            let (a, b) = (&o.superquadric, &below.superquadric);
            // Upright, bottom on the carrier's top (snapped exactly), centre over the top.
            assert!(libm::acos((a.rotation * DVec3::Z).z.clamp(-1.0, 1.0)) <= 1e-6);
            let gap_m = (a.center_m.z - a.size_m[2]) - (b.center_m.z + b.size_m[2]);
            assert!(gap_m.abs() < 1e-9, "scene {i}: {} {gap_m} m above {}", o.name, below.name);
            let local = b.rotation.inverse() * (a.center_m - b.center_m);
            assert!(
                local.x.abs() <= b.size_m[0] && local.y.abs() <= b.size_m[1],
                "{} off {}: {local}",
                o.name,
                below.name
            );
            let (ci, bi) = (w.catalog.index_of(&o.name).expect("name"), w.catalog.index_of(&below.name).expect("name"));
            assert!(roles.carried[ci] && roles.carrier[bi], "{} on {} is not in the spec's roles", o.name, below.name);
            // Carried objects are seen: the robot camera looks down on them.
            assert!(o.visible_fraction >= spec.objects.visible_fraction[0]);
        }
        // Objects on the table still stand on the table.
        for o in s.truth.objects.iter().filter(|o| o.supported_by.is_none()) {
            let bottom = o.superquadric.center_m.z - o.superquadric.size_m[2];
            assert!((bottom - s.layout.table.height_m).abs() < 1e-9, "{} stands at {bottom}", o.name);
        }
    }
    assert!(stacks >= 6, "{stacks} stacks in 6 scenes");
    eprintln!("6 stacked scenes: {stacks} stacks, {toppled} layouts rejected as toppled on the way");
    Ok(())
}

/// A jar placed with its centre past the edge of a box's top falls off: rejected as toppled,
/// never kept as a stack that is not one.
#[test]
fn a_stack_that_topples_is_rejected_by_reason() -> anyhow::Result<()> {
    let catalog = Catalog::builtin()?;
    let assets = layout::build_assets(&catalog);
    let spec = SceneSpec::parse(STACKED_SPEC, "stacked.toml")?;
    let pool = spec.pool_indices(&catalog, "stacked.toml")?;
    let mut rng = SplitMix64::new(3);
    let mut l = loop {
        if let Ok(l) = layout::propose(&spec, &catalog, &assets, &pool, &mut rng) {
            break l;
        }
    };
    let (cx, cy, h) = (l.table.center_m.x, l.table.center_m.y, l.table.height_m);
    let sugar = catalog.index_of("sugar1").expect("sugar1");
    let jam = catalog.index_of("jam1").expect("jam1");
    let (s, j) = (catalog.objects[sugar].size_m, catalog.objects[jam].size_m);
    let on_table = layout::Placed {
        catalog_index: sugar,
        name: "sugar1".into(),
        position_m: DVec3::new(cx, cy, h + s[2]),
        rotation: glam::DQuat::IDENTITY,
        supported_by: None,
    };
    let mut place = |offset_m: f64| {
        let mut jar = on_table.clone();
        jar.catalog_index = jam;
        jar.name = "jam1".into();
        jar.position_m = DVec3::new(cx + offset_m, cy, h + 2.0 * s[2] + j[2] + 0.001);
        jar.supported_by = Some(0);
        l.objects = vec![on_table.clone(), jar];
        let mut settled = l.clone();
        layout::settle(&mut settled, &spec, &catalog, &assets).map(|()| settled)
    };
    // Centred: it stays, and rests exactly on the top.
    let settled = place(0.0).map_err(|r| anyhow::anyhow!("a centred jar was rejected: {}", r.name()))?;
    let jar = &settled.objects[1];
    assert!((jar.position_m.z - (h + 2.0 * s[2] + j[2])).abs() < 1e-9);
    assert!(libm::acos((jar.rotation * DVec3::Z).z.clamp(-1.0, 1.0)) <= TIPPED_RAD);
    // Its centre 1.2 cm past the top's edge: it falls.
    assert_eq!(place(s[0] + 0.012).err(), Some(Reject::Toppled));
    Ok(())
}

#[test]
fn specs_without_stacks_draw_none_and_bad_stacks_name_their_field() -> anyhow::Result<()> {
    let catalog = Catalog::builtin()?;
    let occ = SceneSpec::parse(OCCLUSION200_SPEC, "occlusion200.toml")?;
    assert!(!occ.stacks.enabled());
    let assets = layout::build_assets(&catalog);
    let pool = occ.pool_indices(&catalog, "occ")?;
    let mut rng = SplitMix64::new(5);
    for _ in 0..20 {
        if let Ok(l) = layout::propose(&occ, &catalog, &assets, &pool, &mut rng) {
            assert!(l.objects.iter().all(|p| p.supported_by.is_none()));
        }
    }
    let with = |block: &str| SceneSpec::parse(&format!("{STACKED_SPEC}\n{block}"), "s.toml").map(|_| ());
    let err = |text: &str| SceneSpec::parse(text, "s.toml").err().map(|e| e.to_string()).unwrap_or_default();
    assert!(with("").is_ok());
    let base = STACKED_SPEC.replace("probability = 0.6", "probability = 1.5");
    assert!(err(&base).contains("stacks.probability"), "{}", err(&base));
    let base = STACKED_SPEC.replace("max_levels = 2", "max_levels = 5");
    assert!(err(&base).contains("stacks.max_levels"), "{}", err(&base));
    let base = STACKED_SPEC.replace("min_stacks = 1", "min_stacks = 9");
    assert!(err(&base).contains("stacks.min_stacks"), "{}", err(&base));
    // 4 objects in towers of at most 2: 2 can be carried, not 3.
    assert!(
        with("").is_ok() && SceneSpec::parse(&STACKED_SPEC.replace("min_stacks = 1", "min_stacks = 2"), "s").is_ok()
    );
    let base = STACKED_SPEC.replace("min_stacks = 1", "min_stacks = 3");
    assert!(err(&base).contains("stacks.min_stacks"), "{}", err(&base));
    let bad = SceneSpec::parse(&STACKED_SPEC.replace("\"sugar2\"", "\"sugar9\""), "s.toml")?;
    let e = bad.pool_indices(&catalog, "s.toml").err().map(|e| e.to_string()).unwrap_or_default();
    assert!(e.contains("sugar9") && e.contains("s.toml"), "{e}");
    Ok(())
}
