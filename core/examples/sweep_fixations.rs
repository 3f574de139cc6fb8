//! Sweep the I-VT detector's options on a native recording against its own (Pupil Labs)
//! fixations; prints the best settings by F1. How the defaults of `FixationOptions` were chosen
//! (docs/DECISIONS.md).
//!
//! `cargo run --release -p gazepick-core --features native --example sweep_fixations -- DIR`
use gazepick_core::glasses::fixations::{detect_fixations, fixation_agreement, FixationOptions};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::args().nth(1).ok_or("usage: sweep_fixations DIR")?;
    let rec = gazepick_core::io::neon::read_native_dir(std::path::Path::new(&dir))?;
    let cam = rec.recording.camera.ok_or("no scene camera (calibration.bin)")?;
    let mut results = Vec::new();
    for velocity in [50.0, 60.0, 70.0, 80.0, 90.0, 100.0, 120.0, 140.0] {
        for window in [5.0, 10.0, 15.0] {
            for gap in [0.0, 20.0, 40.0, 75.0] {
                for angle in [0.5, 1.0, 1.5, 2.5] {
                    for min in [40.0, 60.0, 80.0] {
                        let o = FixationOptions {
                            velocity_deg_s: velocity,
                            window_ms: window,
                            merge_gap_ms: gap,
                            merge_angle_deg: angle,
                            min_duration_ms: min,
                            ..FixationOptions::default()
                        };
                        let a = fixation_agreement(
                            &rec.recording.fixations,
                            &detect_fixations(&rec.recording.gaze, &cam, &o),
                        );
                        results.push((a.f1, a.onset_error_ms, o, a));
                    }
                }
            }
        }
    }
    results.sort_by(|a, b| b.0.total_cmp(&a.0).then(a.1.total_cmp(&b.1)));
    for (f1, _, o, a) in results.iter().take(15) {
        println!(
            "F1 {f1:.3} P {:.2} R {:.2} onset {:.1} ms offset {:.1} ms | v {} w {} gap {} angle {} min {}",
            a.precision,
            a.recall,
            a.onset_error_ms,
            a.offset_error_ms,
            o.velocity_deg_s,
            o.window_ms,
            o.merge_gap_ms,
            o.merge_angle_deg,
            o.min_duration_ms
        );
    }
    let d = FixationOptions::default();
    let a = fixation_agreement(&rec.recording.fixations, &detect_fixations(&rec.recording.gaze, &cam, &d));
    println!("defaults: {a:?}");
    Ok(())
}
