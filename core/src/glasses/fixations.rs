//! Fixations: the I-VT detector (offline and online, in the world frame when the head's
//! orientation is known) and its agreement with a reference detector's fixations.

use crate::base::gaze::{Fixation, GazeSample};

/// Options of the I-VT fixation detector ([`detect_fixations`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FixationOptions {
    /// Samples slower than this are fixation samples, degrees per second (angular velocity of
    /// the gaze ray in the scene camera, central differences over `window_ms`).
    pub velocity_deg_s: f64,
    /// Half-width of the velocity's central difference, ms (one sample at 200 Hz: 5).
    pub window_ms: f64,
    /// Neighbouring fixations closer than this in time are merged (micro-saccades, blinks'
    /// edges), ms ...
    pub merge_gap_ms: f64,
    /// ... when their mean gaze rays are closer than this, degrees.
    pub merge_angle_deg: f64,
    /// Shorter fixations are dropped, ms.
    pub min_duration_ms: f64,
    /// Gaps in the stream longer than this (dropped samples, not worn) end a fixation, ms.
    pub max_sample_gap_ms: f64,
}

impl Default for FixationOptions {
    /// Thresholds chosen on the one real Neon recording in `../shared/data/neon-demo` against
    /// Pupil Labs' own detector (docs/DECISIONS.md); the paper gives none.
    fn default() -> Self {
        Self {
            velocity_deg_s: 100.0,
            window_ms: 15.0,
            merge_gap_ms: 20.0,
            merge_angle_deg: 1.0,
            min_duration_ms: 80.0,
            max_sample_gap_ms: 50.0,
        }
    }
}

/// Detect fixations in a gaze stream by velocity threshold (I-VT): angular velocity from the
/// camera's rays (the pixel error of a wide-angle lens is not uniform), samples below the
/// threshold grouped, near neighbours merged, short ones dropped. Samples that are NaN, not worn
/// or outside the camera model are skipped and break fixations when the gap is long. The
/// fixation's point is the mean gaze pixel. Empty input gives no fixations.
pub fn detect_fixations(
    gaze: &[GazeSample],
    camera: &crate::base::camera::CameraModel,
    options: &FixationOptions,
) -> Vec<Fixation> {
    detect_fixations_in_world(gaze, camera, options, |_| Some(glam::DQuat::IDENTITY))
}

/// [`detect_fixations`] with head-motion compensation: `world_from_camera(i)` is the scene
/// camera's orientation at sample `i` (from the glasses' IMU or a tracked head pose), so the
/// angular velocity is that of the gaze *in the world*. A wearer who keeps looking at an object
/// while turning the head moves the gaze across the scene image (the eyes counter-rotate); in
/// camera pixels that reads as a saccade, in the world it is the fixation it is. Samples whose
/// orientation is `None` are skipped like invalid ones.
pub fn detect_fixations_in_world(
    gaze: &[GazeSample],
    camera: &crate::base::camera::CameraModel,
    options: &FixationOptions,
    world_from_camera: impl Fn(usize) -> Option<glam::DQuat>,
) -> Vec<Fixation> {
    // Valid samples with their rays.
    let valid: Vec<(usize, glam::DVec3)> = gaze
        .iter()
        .enumerate()
        .filter(|(_, s)| s.worn && s.x_px.is_finite() && s.y_px.is_finite())
        .filter_map(|(i, s)| {
            let r = camera.unproject(glam::DVec2::new(f64::from(s.x_px), f64::from(s.y_px)))?;
            let q = world_from_camera(i)?;
            Some((i, (q * r).try_normalize()?))
        })
        .collect();
    let gap_ns = (options.max_sample_gap_ms * 1e6) as i64;
    let stamp = |k: usize| valid.get(k).and_then(|(i, _)| gaze.get(*i)).map_or(0, |s| s.stamp_ns);
    let ray = |k: usize| valid.get(k).map_or(glam::DVec3::Z, |v| v.1);
    let n = valid.len();
    let window_ns = (options.window_ms * 1e6) as i64;
    let (mut lo, mut hi) = (0usize, 0usize);
    let slow: Vec<bool> = (0..n)
        .map(|k| {
            // The samples farthest from k within the window on each side (at least the
            // neighbours).
            while lo < k && stamp(k) - stamp(lo) > window_ns {
                lo += 1;
            }
            hi = hi.max(k);
            while hi + 1 < n && stamp(hi + 1) - stamp(k) <= window_ns {
                hi += 1;
            }
            let a = if lo < k { lo } else { k.saturating_sub(1) };
            let b = if hi > k { hi } else { (k + 1).min(n.saturating_sub(1)) };
            let dt = (stamp(b) - stamp(a)) as f64 * 1e-9;
            if b == a || dt <= 0.0 || (stamp(b) - stamp(a)) > 2 * (gap_ns + window_ns) {
                return false;
            }
            let angle = ray(a).dot(ray(b)).clamp(-1.0, 1.0).acos().to_degrees();
            angle / dt < options.velocity_deg_s
        })
        .collect();
    // Runs of slow samples: (first, last) indices into `valid`.
    let mut runs: Vec<(usize, usize)> = Vec::new();
    for k in 0..n {
        if !slow[k] {
            continue;
        }
        match runs.last_mut() {
            Some(r) if r.1 + 1 == k && stamp(k) - stamp(r.1) <= gap_ns => r.1 = k,
            _ => runs.push((k, k)),
        }
    }
    let mean_ray = |r: (usize, usize)| (r.0..=r.1).map(ray).sum::<glam::DVec3>().normalize_or_zero();
    let merge_ns = (options.merge_gap_ms * 1e6) as i64;
    let mut merged: Vec<(usize, usize)> = Vec::new();
    for r in runs {
        match merged.last_mut() {
            Some(m)
                if stamp(r.0) - stamp(m.1) <= merge_ns
                    && mean_ray(*m).dot(mean_ray(r)).clamp(-1.0, 1.0).acos().to_degrees() < options.merge_angle_deg =>
            {
                m.1 = r.1
            }
            _ => merged.push(r),
        }
    }
    let min_ns = (options.min_duration_ms * 1e6) as i64;
    merged
        .into_iter()
        .filter(|r| stamp(r.1) - stamp(r.0) >= min_ns)
        .enumerate()
        .map(|(id, r)| {
            let pts: Vec<&GazeSample> =
                (r.0..=r.1).filter_map(|k| valid.get(k).and_then(|(i, _)| gaze.get(*i))).collect();
            let m = pts.len().max(1) as f32;
            Fixation {
                id: id as u32 + 1,
                start_ns: stamp(r.0),
                end_ns: stamp(r.1),
                x_px: pts.iter().map(|s| s.x_px).sum::<f32>() / m,
                y_px: pts.iter().map(|s| s.y_px).sum::<f32>() / m,
            }
        })
        .collect()
}

/// Event-level agreement of detected fixations with reference ones.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct FixationAgreement {
    /// Reference fixations.
    pub reference: usize,
    /// Detected fixations.
    pub detected: usize,
    /// One-to-one matches (overlap >= half of the longer of the two).
    pub matched: usize,
    /// Precision, matched / detected.
    pub precision: f64,
    /// Recall, matched / reference.
    pub recall: f64,
    /// F1.
    pub f1: f64,
    /// Mean |onset difference| over matches, ms (NaN without matches).
    pub onset_error_ms: f64,
    /// Mean |offset difference| over matches, ms.
    pub offset_error_ms: f64,
}

/// Match `detected` to `reference` one to one (greedy by overlap): a pair counts when their
/// temporal intersection covers at least half of the longer one.
/// Spans are computed in `i128`, so no stamp makes them wrap (the readers refuse stamps that
/// cannot be real: [`crate::base::gaze::check_fixations`]).
pub fn fixation_agreement(reference: &[Fixation], detected: &[Fixation]) -> FixationAgreement {
    let overlap = |a: &Fixation, b: &Fixation| {
        (i128::from(a.end_ns.min(b.end_ns)) - i128::from(a.start_ns.max(b.start_ns))).max(0)
    };
    let span = |f: &Fixation| i128::from(f.end_ns) - i128::from(f.start_ns);
    let mut pairs: Vec<(i128, usize, usize)> = Vec::new();
    for (i, r) in reference.iter().enumerate() {
        for (j, d) in detected.iter().enumerate() {
            let o = overlap(r, d);
            let longer = span(r).max(span(d)).max(1);
            if 2 * o >= longer {
                pairs.push((o, i, j));
            }
        }
    }
    pairs.sort_by_key(|p| std::cmp::Reverse(p.0));
    let (mut used_r, mut used_d) = (vec![false; reference.len()], vec![false; detected.len()]);
    let (mut onset, mut offset, mut matched) = (0.0, 0.0, 0usize);
    for (_, i, j) in pairs {
        if used_r[i] || used_d[j] {
            continue;
        }
        used_r[i] = true;
        used_d[j] = true;
        matched += 1;
        let gap = |a: i64, b: i64| (i128::from(a) - i128::from(b)).abs() as f64 * 1e-6;
        onset += gap(detected[j].start_ns, reference[i].start_ns);
        offset += gap(detected[j].end_ns, reference[i].end_ns);
    }
    let ratio = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    let (precision, recall) = (ratio(matched, detected.len()), ratio(matched, reference.len()));
    let f1 = if precision + recall > 0.0 { 2.0 * precision * recall / (precision + recall) } else { 0.0 };
    let mean = |s: f64| if matched == 0 { f64::NAN } else { s / matched as f64 };
    FixationAgreement {
        reference: reference.len(),
        detected: detected.len(),
        matched,
        precision,
        recall,
        f1,
        onset_error_ms: mean(onset),
        offset_error_ms: mean(offset),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn agreement_does_not_wrap_on_extreme_stamps() {
        let f = |start_ns, end_ns| Fixation { id: 1, start_ns, end_ns, x_px: 0.0, y_px: 0.0 };
        let wide = [f(-(1 << 62), 1 << 62)];
        let a = fixation_agreement(&wide, &[f(0, 300_000_000)]);
        assert_eq!((a.matched, a.f1), (0, 0.0), "a tiny fixation cannot cover half of a huge one");
        let a = fixation_agreement(&wide, &wide);
        assert_eq!((a.matched, a.f1), (1, 1.0));
        assert!(a.onset_error_ms == 0.0 && a.offset_error_ms == 0.0);
    }
    use crate::base::gaze::GazeRecording;

    fn samples(points: &[(i64, f32, f32)]) -> Vec<GazeSample> {
        points.iter().map(|&(t, x, y)| GazeSample { stamp_ns: t, x_px: x, y_px: y, worn: true }).collect()
    }

    #[test]
    fn detects_two_fixations_around_a_saccade_and_ignores_gaps() {
        let cam = crate::base::camera::CameraModel::pupil_invisible();
        // 200 Hz: 300 ms still, a 10-sample saccade of 300 px, 300 ms still elsewhere.
        let mut pts = Vec::new();
        for i in 0..60 {
            pts.push((i * 5_000_000, 500.0, 500.0));
        }
        for i in 0..10 {
            pts.push(((60 + i) * 5_000_000, 500.0 + 30.0 * i as f32, 500.0));
        }
        for i in 70..130 {
            pts.push((i * 5_000_000, 800.0, 500.0));
        }
        let g = samples(&pts);
        let f = detect_fixations(&g, &cam, &FixationOptions::default());
        assert_eq!(f.len(), 2, "{f:?}");
        assert!((f[0].x_px - 500.0).abs() < 1.0 && (f[1].x_px - 800.0).abs() < 5.0, "{f:?}");
        let a = fixation_agreement(&f, &f);
        assert_eq!((a.matched, a.f1), (2, 1.0));
        assert!(detect_fixations(&[], &cam, &FixationOptions::default()).is_empty());
        // NaN and not-worn samples are skipped.
        let mut bad = g.clone();
        bad[10].x_px = f32::NAN;
        bad[20].worn = false;
        assert_eq!(detect_fixations(&bad, &cam, &FixationOptions::default()).len(), 2);
    }

    #[test]
    fn head_motion_compensation_keeps_a_fixation_during_a_head_turn() {
        // The head turns about the camera's y axis at 120 deg/s while the eyes counter-rotate to
        // keep looking at one world point: in the image the gaze sweeps (a saccade to I-VT), in
        // the world it stands still (one fixation).
        let cam = crate::base::camera::CameraModel::pupil_invisible();
        let rate = 120f64.to_radians();
        let world_ray = glam::DVec3::new(0.0, 0.0, 1.0);
        let n = 100; // 0.5 s at 200 Hz
        let q = |k: usize| glam::DQuat::from_rotation_y(-0.3 + rate * k as f64 * 0.005);
        let gaze: Vec<GazeSample> = (0..n)
            .map(|k| {
                let p = cam.project(q(k).inverse() * world_ray).expect("in view");
                GazeSample { stamp_ns: k as i64 * 5_000_000, x_px: p.x as f32, y_px: p.y as f32, worn: true }
            })
            .collect();
        let opts = FixationOptions::default();
        assert!(detect_fixations(&gaze, &cam, &opts).is_empty(), "in camera pixels the sweep is no fixation");
        let world = detect_fixations_in_world(&gaze, &cam, &opts, |i| Some(q(i)));
        assert_eq!(world.len(), 1, "{world:?}");
        assert!(world[0].end_ns - world[0].start_ns >= 490_000_000);
        // Unknown orientations drop the samples.
        assert!(detect_fixations_in_world(&gaze, &cam, &opts, |_| None).is_empty());
    }

    #[test]
    fn shifted_moves_every_stamp() {
        let rec = GazeRecording { gaze: samples(&[(10, 1.0, 2.0)]), world_stamps_ns: vec![5], ..Default::default() };
        let r = rec.shifted(-3);
        assert_eq!((r.gaze[0].stamp_ns, r.world_stamps_ns[0]), (7, 2));
        assert_eq!(rec.shifted(i64::MAX).gaze[0].stamp_ns, i64::MAX);
    }
}
