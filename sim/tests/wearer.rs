//! The wearer: gaze truth against the rendered id image, lens model round trip, Pupil Cloud
//! export round trip, determinism, and the bad-input cases (target hidden, impossible spec).

use gazepick_core::base::camera::CameraModel;
use gazepick_sim::catalog::Catalog;
use gazepick_sim::egocam::{square_region, EgoOptions, Egocam, Shot};
use gazepick_sim::layout::Layout;
use gazepick_sim::record::{pupil_recording, write_pupil_export};
use gazepick_sim::scene::{Scene, World};
use gazepick_sim::spec::{SceneSpec, DEFAULT_SPEC};
use gazepick_sim::wearer::{plan_trial, EyeEvent, GlassesProfile, SceneRays, Trial, WearerSpec};
use gazepick_sim::Error;
use glam::{DQuat, DVec2, DVec3};

fn setup(seed: u64) -> anyhow::Result<(World, SceneSpec, Scene)> {
    let mut world = World::new(Catalog::builtin()?)?;
    let spec = SceneSpec::parse(DEFAULT_SPEC, "default")?;
    let pool = spec.pool_indices(&world.catalog, "default")?;
    let scene = world.generate(&spec, &pool, seed)?;
    Ok((world, spec, scene))
}

fn trial(world: &World, layout: &Layout, target: usize, spec: &WearerSpec, seed: u64) -> anyhow::Result<Trial> {
    let rays = SceneRays::new(layout, &world.assets)?;
    Ok(plan_trial(layout, &world.catalog, &rays, target, spec, seed, 1_000_000_000)?)
}

/// The truth id of a sample (parry ray cast through the un-offset gaze) is the id the renderer
/// draws at the truth pixel, rendered at that sample's time without blur.
#[test]
fn gaze_truth_matches_rendered_ids() -> anyhow::Result<()> {
    let (mut agree, mut total, mut on_target, mut dwell_samples) = (0, 0, 0, 0);
    for seed in [1u64, 2, 3] {
        let (mut world, spec, scene) = setup(seed)?;
        let ego = Egocam::new(spec.wearer.profile.camera());
        for target in 0..2 {
            let t = trial(&world, &scene.layout, target, &spec.wearer, seed * 10 + target as u64)?;
            for (s, tr) in t.samples.iter().zip(&t.truth) {
                if s.stamp_ns >= t.dwell_ns[0] && s.stamp_ns < t.dwell_ns[1] {
                    dwell_samples += 1;
                    on_target += usize::from(tr.id == t.target_id());
                }
            }
            // 15 samples spread over the trial (look-away, saccade, dwell, after).
            let step = (t.samples.len() / 15).max(1);
            for i in (0..t.samples.len()).step_by(step) {
                let (s, tr) = (&t.samples[i], &t.truth[i]);
                let Some([u, v]) = tr.pixel else { continue };
                if !ego.camera.contains(DVec2::new(u, v)) {
                    continue;
                }
                let Some(region) = square_region(&ego.camera, u, v, 32) else { continue };
                let opts = EgoOptions { motion: false, sensor: false, ..EgoOptions::default() };
                let frame = ego.render(
                    &mut world,
                    &Shot {
                        layout: &scene.layout,
                        trial: &t,
                        stamp_ns: s.stamp_ns,
                        region: Some(region),
                        noise_seed: 0,
                    },
                    &opts,
                )?;
                let id = frame.id_at(u, v);
                total += 1;
                if id == Some(tr.id) {
                    agree += 1;
                } else {
                    eprintln!(
                        "seed {seed} target {target} sample {i}: truth {} rendered {id:?} at ({u:.1}, {v:.1})",
                        tr.id
                    );
                }
            }
        }
    }
    eprintln!("{agree}/{total} sampled gaze points agree; {on_target}/{dwell_samples} dwell samples on target");
    assert!(total >= 60, "only {total} samples in the image");
    assert!(agree as f64 >= 0.95 * total as f64, "{agree}/{total} agree");
    // Drift and micro-saccades may graze the target's edge, but the dwell is on the target.
    assert!(on_target as f64 >= 0.9 * dwell_samples as f64, "{on_target}/{dwell_samples} on target");
    Ok(())
}

/// Project -> unproject -> project returns within 0.1 px everywhere in both scene cameras, and
/// the Neon profile has its 103° x 77° field of view.
#[test]
fn lens_model_round_trips() -> anyhow::Result<()> {
    for profile in [GlassesProfile::Invisible, GlassesProfile::Neon] {
        let cam: CameraModel = profile.camera();
        let mut worst: f64 = 0.0;
        for v in (0..cam.height_px).step_by(8).chain([cam.height_px - 1]) {
            for u in (0..cam.width_px).step_by(8).chain([cam.width_px - 1]) {
                let p = DVec2::new(f64::from(u), f64::from(v));
                let ray = cam.unproject(p).ok_or_else(|| anyhow::anyhow!("{profile:?}: no ray at {p}"))?;
                let back = cam.project(ray).ok_or_else(|| anyhow::anyhow!("{profile:?}: no pixel for {ray}"))?;
                worst = worst.max((back - p).length());
            }
        }
        assert!(worst < 0.1, "{profile:?}: worst round trip {worst} px");
        let fov = |a: DVec2, b: DVec2| -> anyhow::Result<f64> {
            let (ra, rb) =
                (cam.unproject(a).unwrap_or_default().normalize(), cam.unproject(b).unwrap_or_default().normalize());
            Ok(ra.dot(rb).clamp(-1.0, 1.0).acos().to_degrees())
        };
        let (w, h) = (f64::from(cam.width_px) - 0.5, f64::from(cam.height_px) - 0.5);
        let hfov = fov(DVec2::new(-0.5, cam.cy), DVec2::new(w, cam.cy))?;
        let vfov = fov(DVec2::new(cam.cx, -0.5), DVec2::new(cam.cx, h))?;
        eprintln!("{profile:?}: {hfov:.1}° x {vfov:.1}°, worst round trip {worst:.2e} px");
        let want = match profile {
            GlassesProfile::Invisible => [82.0, 82.0],
            GlassesProfile::Neon => [103.0, 77.0],
        };
        assert!((hfov - want[0]).abs() < 5.0 && (vfov - want[1]).abs() < 5.0, "{profile:?}: {hfov} x {vfov}");
    }
    Ok(())
}

/// The Pupil Cloud export of a trial reads back (core's reader) exactly as written.
#[test]
fn pupil_cloud_export_reads_back_identically() -> anyhow::Result<()> {
    let (mut world, spec, scene) = setup(4)?;
    let t = trial(&world, &scene.layout, 0, &spec.wearer, 99)?;
    let ego = Egocam::new(t.camera);
    let stamp = t.frame_stamps_ns[t.frame_stamps_ns.len() / 2];
    let frame = ego.render(
        &mut world,
        &Shot { layout: &scene.layout, trial: &t, stamp_ns: stamp, region: None, noise_seed: 1 },
        &EgoOptions::default(),
    )?;
    let dir = tempfile::tempdir()?;
    write_pupil_export(dir.path(), &t, &[(stamp, frame)])?;
    let back = gazepick_core::io::pupil::read_cloud_dir(dir.path())?;
    let want = pupil_recording(&t);
    assert_eq!(back.gaze.len(), t.samples.len());
    for (a, b) in back.gaze.iter().zip(&t.samples) {
        assert_eq!(a.stamp_ns, b.stamp_ns);
        assert_eq!(a.worn, b.worn);
        assert!(a.x_px.to_bits() == b.x_px.to_bits() || (a.x_px.is_nan() && b.x_px.is_nan()));
        assert!(a.y_px.to_bits() == b.y_px.to_bits() || (a.y_px.is_nan() && b.y_px.is_nan()));
    }
    // Only the rendered frames are listed, so the k-th frame file is the k-th timestamp.
    assert_eq!(back.world_stamps_ns, vec![stamp]);
    assert_eq!(back.fixations, want.fixations);
    assert_eq!(back.blinks, want.blinks);
    assert_eq!(back.camera, Some(t.camera));
    assert!(back.fixations.len() >= 3, "look away, dwell, look away: {:?}", back.fixations);
    let index = stamp_index(&t, stamp);
    assert!(dir.path().join(format!("frames/{index:06}.png")).is_file());
    // The frames folder reads back: the one frame written, at its size.
    let paths = gazepick_core::io::pupil::frame_paths(dir.path())?;
    assert_eq!(paths.len(), 1);
    let frame = gazepick_core::io::pupil::read_frame(dir.path(), 0)?;
    assert_eq!((frame.width_px, frame.height_px, frame.data.len()), (1088, 1080, 1088 * 1080 * 3));
    assert!(gazepick_core::io::pupil::read_frame(dir.path(), 1).is_err());
    Ok(())
}

fn stamp_index(t: &Trial, stamp: i64) -> usize {
    t.frame_stamps_ns.iter().position(|&s| s == stamp).unwrap_or(usize::MAX)
}

/// Same seed, same trial and the same pixels; another seed, another trial.
#[test]
fn trials_are_deterministic() -> anyhow::Result<()> {
    let (mut world, spec, scene) = setup(5)?;
    let a = trial(&world, &scene.layout, 1, &spec.wearer, 7)?;
    let b = trial(&world, &scene.layout, 1, &spec.wearer, 7)?;
    let c = trial(&world, &scene.layout, 1, &spec.wearer, 8)?;
    assert_eq!(serde_json::to_string(&a)?, serde_json::to_string(&b)?);
    let bits =
        |t: &Trial| t.samples.iter().map(|s| (s.stamp_ns, s.x_px.to_bits(), s.y_px.to_bits())).collect::<Vec<_>>();
    assert_eq!(bits(&a), bits(&b));
    assert_ne!(bits(&a), bits(&c));
    // The plan: look away first, then the dwell on the target lasting 0.5-2 s, then away.
    let dwell: Vec<_> = a.events.iter().filter(|e| e.dwell).collect();
    assert_eq!(dwell.len(), 1);
    let secs = (a.dwell_ns[1] - a.dwell_ns[0]) as f64 * 1e-9;
    assert!((0.5..=2.01).contains(&secs), "dwell {secs} s");
    assert_eq!(a.events.first().map(|e| e.kind), Some(EyeEvent::Fixation));
    assert!(!a.events.first().is_some_and(|e| e.dwell));
    assert_ne!(a.events.first().map(|e| e.id), Some(a.target_id()), "the trial starts looking away");
    let gaps: Vec<i64> = a.samples.windows(2).map(|w| w[1].stamp_ns - w[0].stamp_ns).collect();
    assert!(gaps.iter().all(|&g| g == 5_000_000), "200 Hz");
    // The 120 Hz profile (Pupil Invisible's real-time stream).
    let slow = trial(&world, &scene.layout, 1, &WearerSpec { gaze_hz: 120.0, ..spec.wearer.clone() }, 7)?;
    assert!(slow.samples.windows(2).all(|w| (w[1].stamp_ns - w[0].stamp_ns - 8_333_333).abs() <= 1));
    let ego = Egocam::new(a.camera);
    let stamp = a.frame_stamps_ns[3];
    let f1 = ego.render(
        &mut world,
        &Shot { layout: &scene.layout, trial: &a, stamp_ns: stamp, region: None, noise_seed: 3 },
        &EgoOptions::default(),
    )?;
    let f2 = ego.render(
        &mut world,
        &Shot { layout: &scene.layout, trial: &b, stamp_ns: stamp, region: None, noise_seed: 3 },
        &EgoOptions::default(),
    )?;
    assert_eq!(f1.rgb, f2.rgb);
    assert_eq!(f1.ids, f2.ids);
    assert_eq!((f1.width_px, f1.height_px), (1088, 1080));
    Ok(())
}

/// A jam jar right behind a standing cereal box, the wearer only allowed on the box's side: no
/// standing point sees the jar, and the planner says so instead of looping.
#[test]
fn hidden_target_is_a_clear_error() -> anyhow::Result<()> {
    let (world, spec, mut scene) = setup(6)?;
    let layout = &mut scene.layout;
    let (cx, cy, h) = (layout.table.center_m.x, layout.table.center_m.y, layout.table.height_m);
    let mut objects = Vec::new();
    for (name, x, yaw) in [("cereal1", cx + 0.05, std::f64::consts::FRAC_PI_2), ("jam1", cx - 0.05, 0.0)] {
        let i = world.catalog.index_of(name).ok_or_else(|| anyhow::anyhow!("no {name}"))?;
        let size = world.catalog.objects[i].size_m;
        objects.push(gazepick_sim::layout::Placed {
            catalog_index: i,
            name: name.into(),
            position_m: DVec3::new(x, cy, h + size[2]),
            rotation: DQuat::from_rotation_z(yaw),
            supported_by: None,
        });
    }
    layout.objects = objects;
    let wearer = WearerSpec {
        azimuth_deg: [-1.0, 1.0],
        stand_off_m: [0.05, 0.1],
        head_height_m: [1.5, 1.55],
        ..spec.wearer.clone()
    };
    // The box itself is visible from there ...
    trial(&world, layout, 0, &wearer, 1)?;
    // ... the jar behind it is not.
    let rays = SceneRays::new(layout, &world.assets)?;
    let err = plan_trial(layout, &world.catalog, &rays, 1, &wearer, 1, 0).expect_err("must fail");
    assert!(matches!(err, Error::TargetNotVisible { tried: 32, .. }), "{err}");
    assert!(err.to_string().contains("jam1"), "{err}");
    Ok(())
}

#[test]
fn impossible_wearer_specs_fail_up_front() -> anyhow::Result<()> {
    let (world, spec, scene) = setup(1)?;
    let low = WearerSpec { head_height_m: [0.5, 0.6], ..spec.wearer.clone() };
    let err = trial(&world, &scene.layout, 0, &low, 1).expect_err("must fail").to_string();
    assert!(err.contains("below the table top"), "{err}");
    let boxed_in = WearerSpec { robot_clearance_m: 5.0, ..spec.wearer.clone() };
    let err = trial(&world, &scene.layout, 0, &boxed_in, 1).expect_err("must fail").to_string();
    assert!(err.contains("keeps 5 m from the robot"), "{err}");
    let err = trial(&world, &scene.layout, 9, &spec.wearer, 1).expect_err("must fail").to_string();
    assert!(err.contains("target object 9"), "{err}");
    // Spec-level checks name the file, line and field.
    let err = SceneSpec::parse("[wearer]\ndwell_s = [2.0, 0.5]\n", "mine.toml").expect_err("must fail").to_string();
    assert!(err.contains("mine.toml:2: wearer.dwell_s"), "{err}");
    let err = SceneSpec::parse("[wearer]\nprofile = \"tobii\"\n", "mine.toml").expect_err("must fail").to_string();
    assert!(err.contains("tobii"), "{err}");
    Ok(())
}

/// The core's I-VT detector (defaults chosen on the real Neon recording) finds the dwell of every
/// simulated trial: a second check of those defaults. It measures velocity in the scene camera,
/// so while the head still turns and the eyes counter-rotate (vestibulo-ocular reflex) it sees
/// motion: the dwell's first 200-300 ms and fixations during the turn back are lost (measured
/// F1 0.76 over 9 trials). Pupil Labs' detector compensates head motion; ours does not yet.
#[test]
fn fixation_detector_finds_the_planned_fixations() -> anyhow::Result<()> {
    use gazepick_core::glasses::fixations::{detect_fixations, fixation_agreement, FixationOptions};
    let (mut matched, mut reference, mut detected, mut dwells_found, mut trials) = (0, 0, 0, 0, 0);
    for seed in [1u64, 2, 3] {
        let (world, spec, scene) = setup(seed)?;
        for target in 0..3 {
            let t = trial(&world, &scene.layout, target, &spec.wearer, seed * 100 + target as u64)?;
            let planned = pupil_recording(&t).fixations;
            let ours = detect_fixations(&t.samples, &t.camera, &FixationOptions::default());
            let a = fixation_agreement(&planned, &ours);
            if std::env::var_os("FIX_DEBUG").is_some() {
                let ms = |f: &gazepick_core::base::gaze::Fixation| {
                    ((f.start_ns - t.start_ns) / 1_000_000, (f.end_ns - t.start_ns) / 1_000_000)
                };
                eprintln!(
                    "planned {:?}\nours    {:?} turn {:?}",
                    planned.iter().map(ms).collect::<Vec<_>>(),
                    ours.iter().map(ms).collect::<Vec<_>>(),
                    t.head.turn_s
                );
            }
            (matched, reference, detected) = (matched + a.matched, reference + a.reference, detected + a.detected);
            let [d0, d1] = t.dwell_ns;
            trials += 1;
            dwells_found += usize::from(ours.iter().any(|f| 2 * (f.end_ns.min(d1) - f.start_ns.max(d0)) >= d1 - d0));
        }
    }
    let f1 = 2.0 * matched as f64 / (reference + detected) as f64;
    eprintln!("simulated trials: F1 {f1:.3} ({matched} matched, {reference} planned, {detected} detected), dwell found {dwells_found}/{trials}");
    assert!(f1 >= 0.7, "F1 {f1}");
    assert_eq!(dwells_found, trials);
    Ok(())
}
