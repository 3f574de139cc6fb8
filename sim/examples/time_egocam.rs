//! Egocentric rendering speed at the Pupil Invisible's 1088x1080: every frame of a few trials,
//! with motion blur and rolling shutter, against the same frames rendered once each without
//! (the baseline, in the same run), and 192-px gaze crops as the dataset export renders them.
//!
//! `cargo run --release -p gazepick-sim --example time_egocam -- [TRIALS]`
use std::time::Instant;

use gazepick_sim::egocam::{square_region, EgoOptions, Egocam, Shot};
use gazepick_sim::wearer::{plan_trial, SceneRays};
use gazepick_sim::{catalog::Catalog, scene::World, spec::SceneSpec};

fn main() -> anyhow::Result<()> {
    let trials: u64 = std::env::args().nth(1).map(|s| s.parse()).transpose()?.unwrap_or(2);
    let spec = SceneSpec::parse(gazepick_sim::spec::DEFAULT_SPEC, "scenes/default.toml")?;
    let mut world = World::new(Catalog::builtin()?)?;
    println!("adapter: {}", world.renderer.adapter);
    let pool = spec.pool_indices(&world.catalog, "scenes/default.toml")?;
    let ego = Egocam::new(spec.wearer.profile.camera());
    let (mut plain_s, mut blur_s, mut crop_s, mut frames, mut crops, mut subframes) = (0.0, 0.0, 0.0, 0u32, 0u32, 0u32);
    for seed in 0..trials {
        let scene = world.generate(&spec, &pool, seed + 1)?;
        let rays = SceneRays::new(&scene.layout, &world.assets)?;
        let trial = plan_trial(&scene.layout, &world.catalog, &rays, 0, &spec.wearer, seed, 0)?;
        for (j, &stamp) in trial.frame_stamps_ns.iter().enumerate() {
            let t = Instant::now();
            let plain = EgoOptions { motion: false, ..EgoOptions::default() };
            ego.render(
                &mut world,
                &Shot { layout: &scene.layout, trial: &trial, stamp_ns: stamp, region: None, noise_seed: j as u64 },
                &plain,
            )?;
            plain_s += t.elapsed().as_secs_f64();
            let t = Instant::now();
            let f = ego.render(
                &mut world,
                &Shot { layout: &scene.layout, trial: &trial, stamp_ns: stamp, region: None, noise_seed: j as u64 },
                &EgoOptions::default(),
            )?;
            blur_s += t.elapsed().as_secs_f64();
            subframes += f.subframes;
            frames += 1;
            if let Some(i) = trial.sample_at(stamp) {
                let s = &trial.samples[i];
                if let Some(region) = square_region(&ego.camera, f64::from(s.x_px), f64::from(s.y_px), 192) {
                    let t = Instant::now();
                    ego.render(
                        &mut world,
                        &Shot {
                            layout: &scene.layout,
                            trial: &trial,
                            stamp_ns: stamp,
                            region: Some(region),
                            noise_seed: 1,
                        },
                        &EgoOptions::default(),
                    )?;
                    crop_s += t.elapsed().as_secs_f64();
                    crops += 1;
                }
            }
        }
    }
    let n = f64::from(frames);
    println!("{frames} frames of {trials} trials at 1088x1080");
    println!("  no blur (baseline):          {:6.2} frames/s", n / plain_s);
    println!(
        "  blur + rolling shutter:      {:6.2} frames/s ({:.1} sub-frames per frame; {:.2}x the baseline's time)",
        n / blur_s,
        f64::from(subframes) / n,
        blur_s / plain_s
    );
    println!("  192-px gaze crop with blur:  {:6.1} crops/s", f64::from(crops) / crop_s);
    Ok(())
}
