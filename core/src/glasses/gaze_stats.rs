//! The sample-level statistics of a gaze recording, to hold a simulated wearer against a real one
//! (issue 28, part 4): fixation durations, saccade amplitudes and peak velocities between
//! consecutive fixations, the noise inside fixations (RMS angle between consecutive samples) and
//! the blink rate; and the two-sample Kolmogorov-Smirnov statistic that compares two samples of
//! one quantity. Angles are between the scene camera's rays through the gaze pixels.

use glam::{DVec2, DVec3};
use serde::Serialize;

use crate::base::camera::CameraModel;
use crate::base::gaze::GazeRecording;

/// The statistics of one recording; the lists are samples of each quantity.
#[derive(Debug, Clone, Default, Serialize)]
pub struct GazeStatistics {
    /// Each fixation's duration, ms.
    pub fixation_ms: Vec<f64>,
    /// The angle between consecutive fixations' mean gaze, degrees.
    pub saccade_deg: Vec<f64>,
    /// The fastest sample-to-sample angular speed between consecutive fixations, deg/s.
    pub saccade_peak_deg_s: Vec<f64>,
    /// Per fixation, the RMS angle between consecutive valid samples inside it, degrees.
    pub fixation_noise_deg: Vec<f64>,
    /// Blinks per minute of recording.
    pub blinks_per_min: f64,
    /// Gaze samples per second.
    pub rate_hz: f64,
}

fn ray(camera: &CameraModel, x: f32, y: f32) -> Option<DVec3> {
    if !(x.is_finite() && y.is_finite()) {
        return None;
    }
    camera.unproject(DVec2::new(f64::from(x), f64::from(y)))?.try_normalize()
}

fn angle_deg(a: DVec3, b: DVec3) -> f64 {
    a.dot(b).clamp(-1.0, 1.0).acos().to_degrees()
}

/// The statistics of `rec` seen through `camera`, from its own fixations and blinks.
pub fn gaze_statistics(rec: &GazeRecording, camera: &CameraModel) -> GazeStatistics {
    let gaze = &rec.gaze;
    let span_s = match (gaze.first(), gaze.last()) {
        (Some(a), Some(b)) if b.stamp_ns > a.stamp_ns => (b.stamp_ns - a.stamp_ns) as f64 * 1e-9,
        _ => 0.0,
    };
    let mut out = GazeStatistics {
        blinks_per_min: if span_s > 0.0 { rec.blinks.len() as f64 * 60.0 / span_s } else { 0.0 },
        rate_hz: if span_s > 0.0 { (gaze.len().saturating_sub(1)) as f64 / span_s } else { 0.0 },
        ..GazeStatistics::default()
    };
    let samples = |from: i64, to: i64| {
        let lo = gaze.partition_point(|s| s.stamp_ns < from);
        let hi = gaze.partition_point(|s| s.stamp_ns <= to);
        gaze.get(lo..hi).unwrap_or(&[])
    };
    for (k, f) in rec.fixations.iter().enumerate() {
        out.fixation_ms.push((f.end_ns - f.start_ns) as f64 * 1e-6);
        let rays: Vec<DVec3> = samples(f.start_ns, f.end_ns)
            .iter()
            .filter(|s| s.worn)
            .filter_map(|s| ray(camera, s.x_px, s.y_px))
            .collect();
        if rays.len() >= 3 {
            let sq: f64 = rays.windows(2).map(|w| angle_deg(w[0], w[1]).powi(2)).sum();
            out.fixation_noise_deg.push((sq / (rays.len() - 1) as f64).sqrt());
        }
        let Some(next) = rec.fixations.get(k + 1) else { continue };
        if let (Some(a), Some(b)) = (ray(camera, f.x_px, f.y_px), ray(camera, next.x_px, next.y_px)) {
            out.saccade_deg.push(angle_deg(a, b));
        }
        // The saccade: from this fixation's last sample to the next one's first.
        let between: Vec<(i64, DVec3)> = samples(f.end_ns, next.start_ns)
            .iter()
            .filter(|s| s.worn)
            .filter_map(|s| Some((s.stamp_ns, ray(camera, s.x_px, s.y_px)?)))
            .collect();
        let peak = between
            .windows(2)
            .filter(|w| w[1].0 > w[0].0)
            .map(|w| angle_deg(w[0].1, w[1].1) / ((w[1].0 - w[0].0) as f64 * 1e-9))
            .fold(0.0f64, f64::max);
        if between.len() >= 2 {
            out.saccade_peak_deg_s.push(peak);
        }
    }
    out
}

/// The two-sample Kolmogorov-Smirnov statistic: the largest distance between the two empirical
/// distribution functions (0: alike, 1: apart). `None` when either sample is empty.
pub fn ks_statistic(a: &[f64], b: &[f64]) -> Option<f64> {
    if a.is_empty() || b.is_empty() {
        return None;
    }
    let (mut a, mut b) = (a.to_vec(), b.to_vec());
    a.sort_by(f64::total_cmp);
    b.sort_by(f64::total_cmp);
    let (mut i, mut j, mut d) = (0usize, 0usize, 0.0f64);
    while i < a.len() && j < b.len() {
        let x = a[i].min(b[j]);
        while i < a.len() && a[i] <= x {
            i += 1;
        }
        while j < b.len() && b[j] <= x {
            j += 1;
        }
        d = d.max((i as f64 / a.len() as f64 - j as f64 / b.len() as f64).abs());
    }
    Some(d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::gaze::{Fixation, GazeSample};

    #[test]
    fn ks_is_zero_for_equal_samples_and_one_for_disjoint_ones() {
        let a = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(ks_statistic(&a, &a), Some(0.0));
        assert_eq!(ks_statistic(&a, &[10.0, 11.0]), Some(1.0));
        // Half the mass shifted past the other sample.
        let d = ks_statistic(&[1.0, 2.0, 3.0, 4.0], &[3.5, 4.5, 5.5, 6.5]).expect("d");
        assert!((d - 0.75).abs() < 1e-12, "{d}");
        assert_eq!(ks_statistic(&a, &[]), None);
    }

    /// Two fixations 10 degrees apart, 300 and 500 ms, jitter of known size, one blink a minute.
    #[test]
    fn statistics_of_a_made_recording() {
        let camera = CameraModel::pinhole(1000, 1000, 500.0, 500.0, 499.5, 499.5).expect("camera");
        let px = |deg: f64| (499.5 + 500.0 * deg.to_radians().tan()) as f32;
        let mut gaze = Vec::new();
        let mut t = 0i64;
        let step = 5_000_000; // 200 Hz
        let mut push = |x: f32, t: &mut i64| {
            gaze.push(GazeSample { stamp_ns: *t, x_px: x, y_px: 499.5, worn: true });
            *t += step;
        };
        // Fixation 1 at 0 deg for 300 ms, alternating +-0.05 deg; a 50 ms saccade; fixation 2 at
        // 10 deg for 500 ms.
        for k in 0..60 {
            push(px(if k % 2 == 0 { 0.05 } else { -0.05 }), &mut t);
        }
        for k in 1..10 {
            push(px(10.0 * k as f64 / 10.0), &mut t);
        }
        let f2 = t;
        for _ in 0..100 {
            push(px(10.0), &mut t);
        }
        let rec = GazeRecording {
            fixations: vec![
                Fixation { id: 1, start_ns: 0, end_ns: 59 * step, x_px: px(0.0), y_px: 499.5 },
                Fixation { id: 2, start_ns: f2, end_ns: f2 + 99 * step, x_px: px(10.0), y_px: 499.5 },
            ],
            blinks: Vec::new(),
            camera: Some(camera),
            world_stamps_ns: Vec::new(),
            gaze,
        };
        let s = gaze_statistics(&rec, &camera);
        assert_eq!(s.fixation_ms.len(), 2);
        assert!((s.fixation_ms[0] - 295.0).abs() < 1e-9 && (s.fixation_ms[1] - 495.0).abs() < 1e-9);
        assert!((s.saccade_deg[0] - 10.0).abs() < 1e-3, "{:?}", s.saccade_deg);
        // 1 degree per 5 ms sample, 1.05 on leaving the jittered fixation: 210 deg/s.
        assert!((s.saccade_peak_deg_s[0] - 210.0).abs() < 2.0, "{:?}", s.saccade_peak_deg_s);
        assert!((s.fixation_noise_deg[0] - 0.1).abs() < 1e-3, "{:?}", s.fixation_noise_deg);
        assert!(s.fixation_noise_deg[1] < 1e-6);
        assert!((s.rate_hz - 200.0).abs() < 1e-6);
    }
}
