//! One scene of the default spec and one wearer trial on it: a preview strip (robot view with the
//! target's box | glasses frame in the dwell with the gaze trace | robot crops | glasses crop).
//!
//! `cargo run --release -p gazepick-sim --example one_trial -- [SEED] [TARGET] [OUT.png] [neon]`
use gazepick_sim::dataset::{scene_crops, split_of, CropCamera};
use gazepick_sim::egocam::{EgoOptions, Egocam, Shot};
use gazepick_sim::preview::{strip, Image};
use gazepick_sim::wearer::{plan_trial, GlassesProfile, SceneRays};
use gazepick_sim::{catalog::Catalog, scene::World, spec::SceneSpec};

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let seed: u64 = args.next().map(|s| s.parse()).transpose()?.unwrap_or(1);
    let target: usize = args.next().map(|s| s.parse()).transpose()?.unwrap_or(0);
    let out = args.next().unwrap_or_else(|| "trial.png".into());
    let mut spec = SceneSpec::parse(gazepick_sim::spec::DEFAULT_SPEC, "scenes/default.toml")?;
    if args.next().as_deref() == Some("neon") {
        spec.wearer.profile = GlassesProfile::Neon;
    }
    let mut world = World::new(Catalog::builtin()?)?;
    let pool = spec.pool_indices(&world.catalog, "scenes/default.toml")?;
    let scene = world.generate(&spec, &pool, seed)?;
    let rays = SceneRays::new(&scene.layout, &world.assets)?;
    let t = std::time::Instant::now();
    let trial = plan_trial(&scene.layout, &world.catalog, &rays, target, &spec.wearer, seed, 0)?;
    println!(
        "trial: target {} ({}), {:.2} s, {} samples, {} frames, dwell {:.2}-{:.2} s, azimuth {:.0}°, planned in {:.1} ms",
        trial.target_id(),
        trial.target_name,
        trial.duration_s,
        trial.samples.len(),
        trial.frame_stamps_ns.len(),
        trial.t_of(trial.dwell_ns[0]),
        trial.t_of(trial.dwell_ns[1]),
        trial.azimuth_deg,
        t.elapsed().as_secs_f64() * 1e3
    );
    for e in &trial.events {
        println!(
            "  {:?} {:.3}-{:.3} s id {} dwell {}",
            e.kind,
            trial.t_of(e.interval_ns[0]),
            trial.t_of(e.interval_ns[1]),
            e.id,
            e.dwell
        );
    }
    let t = std::time::Instant::now();
    let ego = Egocam::new(trial.camera);
    println!("ray table in {:.1} ms", t.elapsed().as_secs_f64() * 1e3);
    let stamp =
        trial.frame_stamps_ns.iter().copied().find(|&s| s > (trial.dwell_ns[0] + trial.dwell_ns[1]) / 2).unwrap_or(0);
    let t = std::time::Instant::now();
    let frame = ego.render(
        &mut world,
        &Shot { layout: &scene.layout, trial: &trial, stamp_ns: stamp, region: None, noise_seed: 7 },
        &EgoOptions::default(),
    )?;
    println!(
        "frame {}x{} with {} sub-frames in {:.1} ms",
        frame.width_px,
        frame.height_px,
        frame.subframes,
        t.elapsed().as_secs_f64() * 1e3
    );
    for motion in [false, true] {
        let t = std::time::Instant::now();
        let o = EgoOptions { motion, sensor: false, ..EgoOptions::default() };
        let f = ego.render(
            &mut world,
            &Shot { layout: &scene.layout, trial: &trial, stamp_ns: stamp, region: None, noise_seed: 7 },
            &o,
        )?;
        println!("motion {motion}: {} sub-frames in {:.1} ms", f.subframes, t.elapsed().as_secs_f64() * 1e3);
    }
    // A turning frame, for the blur.
    let turn = trial.ns_of(0.5 * (trial.head.turn_s[0] + trial.head.turn_s[1]));
    let turn_stamp = trial.frame_stamps_ns.iter().copied().min_by_key(|s| (s - turn).abs()).unwrap_or(0);
    let t = std::time::Instant::now();
    let blurred = ego.render(
        &mut world,
        &Shot { layout: &scene.layout, trial: &trial, stamp_ns: turn_stamp, region: None, noise_seed: 8 },
        &EgoOptions::default(),
    )?;
    println!("turning frame: {} sub-frames in {:.1} ms", blurred.subframes, t.elapsed().as_secs_f64() * 1e3);

    let (w, h) = (scene.frame.width_px, scene.frame.height_px);
    let mut robot = Image::new(w, h, scene.rgb.clone());
    if let Some(b) = scene.truth.objects.get(target).and_then(|o| o.unoccluded_bbox_px) {
        robot.rect(b, [255, 40, 40]);
    }
    let mut glasses = Image::new(frame.width_px, frame.height_px, frame.rgb.clone());
    gazepick_sim::preview::draw_gaze_trace(&mut glasses, &trial, stamp);
    let blurred = Image::new(blurred.width_px, blurred.height_px, blurred.rgb);
    let (crops, stats) = scene_crops(&mut world, &ego, &spec, &scene, 0, split_of(&spec.dataset, seed), 0)?;
    println!("{} crops, {:?}", crops.len(), stats);
    let row = vec![robot, glasses.scaled_to_height(h), blurred.scaled_to_height(h)];
    std::fs::write(&out, strip(&row)?)?;
    // Crops of every object: robot plain, robot masked, glasses.
    let mut crops_row = Vec::new();
    for c in &crops {
        let img = Image::new(c.width_px, c.height_px, c.rgb.clone());
        let tall = if c.record.camera == CropCamera::Glasses { 160 } else { 120 };
        crops_row.push(img.scaled_to_height(tall));
    }
    let crops_out = out.replace(".png", "_crops.png");
    std::fs::write(&crops_out, strip(&crops_row)?)?;
    println!("wrote {crops_out}");
    println!("wrote {out}");
    Ok(())
}
