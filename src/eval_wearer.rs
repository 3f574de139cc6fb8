//! `gazepick eval wearer DIR`: the simulated wearer's gaze against a real recording's (issue 28,
//! part 4): fixation durations, saccade amplitudes and peak velocities, in-fixation noise and
//! blink rate, side by side, with the two-sample KS statistic per quantity. The real side uses the
//! recording's own fixations and blinks (Pupil Labs' detectors); the simulated side the planned
//! fixations of generated trials of the recording's glasses profile, as `generate --pupil`
//! exports them.

use std::path::PathBuf;

use anyhow::{Context, Result};
use gazepick_core::glasses::gaze_stats::{gaze_statistics, ks_statistic, GazeStatistics};
use gazepick_sim::wearer::GlassesProfile;
use serde_json::{json, Value};

/// `gazepick eval wearer`.
#[derive(Debug, clap::Args)]
pub struct WearerArgs {
    /// A real recording: a native Neon / Invisible folder or a Pupil Cloud export.
    pub dir: PathBuf,
    /// Generated trials to hold against it.
    #[arg(long, default_value_t = 24)]
    pub count: usize,
    /// Seed of the first generated scene.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// The statistics of `count` generated trials (one per scene, target 0) of `profile`, pooled.
fn simulated(profile: GlassesProfile, count: usize, seed: u64) -> Result<GazeStatistics> {
    let mut l = crate::generate::load(None, None)?;
    l.spec.wearer.profile = profile;
    let camera = profile.camera();
    let mut pooled = GazeStatistics::default();
    let (mut blinks, mut minutes, mut rate) = (0.0, 0.0, 0.0);
    for i in 0..count {
        let scene = l.world.generate(&l.spec, &l.pool, gazepick_sim::scene::scene_seed(seed, i as u64))?;
        let trial = crate::generate::first_trial(&l, &scene, 0, 0)?;
        let s = gaze_statistics(&gazepick_sim::record::pupil_recording(&trial), &camera);
        pooled.fixation_ms.extend(s.fixation_ms);
        pooled.saccade_deg.extend(s.saccade_deg);
        pooled.saccade_peak_deg_s.extend(s.saccade_peak_deg_s);
        pooled.fixation_noise_deg.extend(s.fixation_noise_deg);
        let m = trial.duration_s / 60.0;
        blinks += s.blinks_per_min * m;
        minutes += m;
        rate = s.rate_hz;
    }
    pooled.blinks_per_min = if minutes > 0.0 { blinks / minutes } else { 0.0 };
    pooled.rate_hz = rate;
    Ok(pooled)
}

fn summary(v: &[f64]) -> Value {
    if v.is_empty() {
        return json!({"n": 0});
    }
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    let q = |p: f64| s[((s.len() - 1) as f64 * p).round() as usize];
    json!({"n": s.len(), "p25": q(0.25), "median": q(0.5), "p75": q(0.75), "mean": s.iter().sum::<f64>() / s.len() as f64})
}

/// Run it.
pub fn eval_wearer(args: &WearerArgs) -> Result<()> {
    let r = gazepick_core::io::pupil::read_recording_dir(&args.dir)
        .with_context(|| format!("reading {}", args.dir.display()))?;
    let camera = r.recording.camera.with_context(|| format!("{}: no scene camera", args.dir.display()))?;
    // The profile of the glasses that made it: Neon's scene camera is 1600 px wide.
    let profile = if camera.width_px >= 1600 { GlassesProfile::Neon } else { GlassesProfile::Invisible };
    let real = gaze_statistics(&r.recording, &camera);
    let sim = simulated(profile, args.count, args.seed)?;
    let quantities: [(&str, &Vec<f64>, &Vec<f64>); 4] = [
        ("fixation_ms", &real.fixation_ms, &sim.fixation_ms),
        ("saccade_deg", &real.saccade_deg, &sim.saccade_deg),
        ("saccade_peak_deg_s", &real.saccade_peak_deg_s, &sim.saccade_peak_deg_s),
        ("fixation_noise_deg", &real.fixation_noise_deg, &sim.fixation_noise_deg),
    ];
    let rows: Vec<Value> = quantities
        .iter()
        .map(|(name, a, b)| json!({"quantity": name, "real": summary(a), "simulated": summary(b), "ks": ks_statistic(a, b)}))
        .collect();
    let report = json!({
        "recording": args.dir.display().to_string(),
        "profile": format!("{profile:?}").to_lowercase(),
        "trials": args.count,
        "quantities": rows,
        "blinks_per_min": {"real": real.blinks_per_min, "simulated": sim.blinks_per_min},
        "rate_hz": {"real": real.rate_hz, "simulated": sim.rate_hz},
    });
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    println!("{} ({} profile) against {} generated trials", report["recording"], report["profile"], args.count);
    println!(
        "{:<20} {:>28} {:>28} {:>6}",
        "quantity", "real: n, median (p25-p75)", "simulated: n, median (p25-p75)", "KS"
    );
    let cell = |v: &Value| {
        format!(
            "{}, {:.2} ({:.2}-{:.2})",
            v["n"],
            v["median"].as_f64().unwrap_or(f64::NAN),
            v["p25"].as_f64().unwrap_or(f64::NAN),
            v["p75"].as_f64().unwrap_or(f64::NAN)
        )
    };
    for q in report["quantities"].as_array().into_iter().flatten() {
        println!(
            "{:<20} {:>28} {:>28} {:>6.3}",
            q["quantity"].as_str().unwrap_or(""),
            cell(&q["real"]),
            cell(&q["simulated"]),
            q["ks"].as_f64().unwrap_or(f64::NAN)
        );
    }
    println!(
        "blinks per minute: real {:.1}, simulated {:.1}; gaze rate: real {:.0} Hz, simulated {:.0} Hz",
        real.blinks_per_min, sim.blinks_per_min, real.rate_hz, sim.rate_hz
    );
    Ok(())
}
