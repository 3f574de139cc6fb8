//! The glasses side's decision (paper §3): when does the wearer mean an object, and which
//! crops of the scene video show it.
//!
//! The paper's intention module is external; [`IntentTrigger`] is its seam. [`DwellTrigger`] is
//! the one built in: an online I-VT fixation detector ([`crate::glasses::fixations::detect_fixations`] over a
//! short history, with the same thresholds) that fires once per fixation when it has lasted the
//! dwell time. The trigger then asks for the scene frames of that fixation: the frame at the
//! trigger and a few before it (and, optionally, after it — the paper's future work), each
//! cropped around the gaze measured during that frame.

use glam::DVec2;
use serde::Serialize;

use crate::base::camera::CameraModel;
use crate::base::gaze::GazeSample;
use crate::glasses::fixations::{detect_fixations_in_world, FixationOptions};
use crate::{Error, Result};

/// A decision that the wearer means what they are looking at.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TriggerEvent {
    /// 1, 2, ... in firing order.
    pub id: u32,
    /// When it fired (the stamp of the gaze sample that completed the dwell), ns.
    pub stamp_ns: i64,
    /// Start of the fixation, ns.
    pub fixation_start_ns: i64,
    /// Mean gaze of the fixation so far, scene-camera px.
    pub x_px: f32,
    /// Mean gaze of the fixation so far, px.
    pub y_px: f32,
}

/// An intention module: fed gaze samples in time order, it says when to identify.
pub trait IntentTrigger {
    /// Feed one sample; `Some` when the trigger fires on it.
    fn push(&mut self, sample: &GazeSample) -> Option<TriggerEvent> {
        self.push_oriented(sample, None)
    }
    /// Feed one sample with the scene camera's orientation in the world at its stamp
    /// (`world_from_camera`, from the glasses' IMU or a tracked head), when known.
    fn push_oriented(&mut self, sample: &GazeSample, world_from_camera: Option<glam::DQuat>) -> Option<TriggerEvent>;
    /// What the samples so far were like (for "no trigger" diagnostics).
    fn stats(&self) -> GazeStats;
}

/// Counts of the samples a trigger saw.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct GazeStats {
    /// Samples pushed.
    pub samples: u64,
    /// Of those, with the glasses worn.
    pub worn: u64,
    /// Of those, finite and inside the scene image.
    pub inside: u64,
    /// Samples out of time order (dropped).
    pub out_of_order: u64,
}

/// Options of [`DwellTrigger`].
#[derive(Debug, Clone, Copy)]
pub struct DwellOptions {
    /// A fixation fires once it has lasted this long, ms.
    pub dwell_ms: f64,
    /// The fixation detector.
    pub fixation: FixationOptions,
}

impl Default for DwellOptions {
    fn default() -> Self {
        // Long enough that saccade landings and brief checks do not fire, short enough to fire
        // within the shortest deliberate dwell the simulated wearer makes (0.5 s).
        Self { dwell_ms: 350.0, fixation: FixationOptions::default() }
    }
}

/// Fires once per fixation that lasts [`DwellOptions::dwell_ms`].
#[derive(Debug, Clone)]
pub struct DwellTrigger {
    camera: CameraModel,
    options: DwellOptions,
    buffer: Vec<GazeSample>,
    /// The camera orientation of each buffered sample (identity when unknown).
    orientation: Vec<glam::DQuat>,
    /// End of the fixation that fired last (extended while it goes on), ns.
    fired_end_ns: Option<i64>,
    fired: u32,
    stats: GazeStats,
    /// Start of the fixation that the last sample continued and that has not fired yet, ns.
    ongoing_start_ns: Option<i64>,
}

impl DwellTrigger {
    /// A trigger for gaze in `camera`'s pixels. Errors on a non-positive or non-finite dwell.
    pub fn new(camera: CameraModel, options: DwellOptions) -> Result<Self> {
        if !(options.dwell_ms.is_finite() && options.dwell_ms > 0.0 && options.dwell_ms <= 60_000.0) {
            return Err(Error::BadOption {
                name: "dwell_ms",
                value: options.dwell_ms.to_string(),
                message: "must be in (0, 60000]",
            });
        }
        Ok(Self {
            camera,
            options,
            buffer: Vec::new(),
            orientation: Vec::new(),
            fired_end_ns: None,
            fired: 0,
            stats: GazeStats::default(),
            ongoing_start_ns: None,
        })
    }

    /// The start of the fixation the last sample pushed continues, when it has not fired yet
    /// (ns): a trigger is due at `start + dwell` if it goes on, and a pipeline can work on its
    /// frames meanwhile ([`crate::pipeline::FramePrep`]).
    pub fn ongoing_start_ns(&self) -> Option<i64> {
        self.ongoing_start_ns
    }
}

impl IntentTrigger for DwellTrigger {
    /// Without orientations the fixation detector works in scene-camera coordinates; with them
    /// (for every sample) it compensates head motion
    /// ([`crate::glasses::fixations::detect_fixations_in_world`]).
    fn push_oriented(&mut self, s: &GazeSample, world_from_camera: Option<glam::DQuat>) -> Option<TriggerEvent> {
        self.stats.samples += 1;
        self.ongoing_start_ns = None;
        if !s.worn {
            return None;
        }
        self.stats.worn += 1;
        let pixel = DVec2::new(f64::from(s.x_px), f64::from(s.y_px));
        if !(pixel.is_finite() && self.camera.contains(pixel)) {
            return None;
        }
        if self.buffer.last().is_some_and(|l| l.stamp_ns >= s.stamp_ns) {
            self.stats.out_of_order += 1;
            return None;
        }
        self.stats.inside += 1;
        self.buffer.push(*s);
        self.orientation.push(world_from_camera.filter(|q| q.is_finite()).unwrap_or(glam::DQuat::IDENTITY));
        let orientation = &self.orientation;
        let fixations = detect_fixations_in_world(&self.buffer, &self.camera, &self.options.fixation, |i| {
            orientation.get(i).copied()
        });
        let o = &self.options.fixation;
        // What the next call needs: the ongoing fixation (it can still grow, or merge with the
        // next run) or, without one, the last few windows of samples.
        let keep_ns = ((2.0 * o.window_ms + o.merge_gap_ms + o.min_duration_ms) * 1e6) as i64;
        let last = fixations.last().copied();
        let from = match last {
            Some(f) if s.stamp_ns - f.end_ns <= ((o.merge_gap_ms + o.window_ms) * 1e6) as i64 => {
                f.start_ns - (o.window_ms * 1e6) as i64
            }
            _ => s.stamp_ns - keep_ns,
        };
        let cut = self.buffer.partition_point(|x| x.stamp_ns < from);
        self.buffer.drain(..cut);
        self.orientation.drain(..cut.min(self.orientation.len()));
        let f = last.filter(|f| f.end_ns == s.stamp_ns)?;
        let fired_already = self.fired_end_ns.is_some_and(|end| f.start_ns <= end);
        self.ongoing_start_ns = (!fired_already).then_some(f.start_ns);
        if let Some(end) = self.fired_end_ns {
            if f.start_ns <= end {
                self.fired_end_ns = Some(f.end_ns);
                return None;
            }
        }
        if ((f.end_ns - f.start_ns) as f64) < self.options.dwell_ms * 1e6 {
            return None;
        }
        self.fired += 1;
        self.fired_end_ns = Some(f.end_ns);
        self.ongoing_start_ns = None;
        Some(TriggerEvent {
            id: self.fired,
            stamp_ns: s.stamp_ns,
            fixation_start_ns: f.start_ns,
            x_px: f.x_px,
            y_px: f.y_px,
        })
    }

    fn stats(&self) -> GazeStats {
        self.stats
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t_ms: f64, x: f32, y: f32) -> GazeSample {
        GazeSample { stamp_ns: (t_ms * 1e6) as i64, x_px: x, y_px: y, worn: true }
    }

    /// 200 Hz gaze: fixations at the given points and durations (ms), 40 ms saccades between.
    fn stream(fixes: &[(f32, f32, f64)]) -> Vec<GazeSample> {
        let mut out = Vec::new();
        let mut t = 0.0;
        let mut prev = (fixes[0].0, fixes[0].1);
        for &(x, y, dur) in fixes {
            for k in 0..8 {
                let a = k as f32 / 8.0;
                out.push(sample(t, prev.0 + a * (x - prev.0), prev.1 + a * (y - prev.1)));
                t += 5.0;
            }
            let end = t + dur;
            while t < end {
                out.push(sample(t, x, y));
                t += 5.0;
            }
            prev = (x, y);
        }
        out
    }

    #[test]
    fn fires_once_per_long_fixation_at_the_dwell() {
        let cam = CameraModel::pupil_invisible();
        let mut tr = DwellTrigger::new(cam, DwellOptions::default()).expect("trigger");
        let g = stream(&[(300.0, 300.0, 200.0), (700.0, 500.0, 900.0), (200.0, 800.0, 1200.0)]);
        let events: Vec<TriggerEvent> = g.iter().filter_map(|s| tr.push(s)).collect();
        assert_eq!(events.len(), 2, "{events:?}");
        let e = events[0];
        assert!((e.x_px - 700.0).abs() < 1.0 && (e.y_px - 500.0).abs() < 1.0);
        let dwell = (e.stamp_ns - e.fixation_start_ns) as f64 / 1e6;
        assert!((350.0..360.0).contains(&dwell), "fired after {dwell} ms");
        assert_eq!(events[1].id, 2);
        assert_eq!(tr.stats().inside, g.len() as u64);
    }

    #[test]
    fn the_ongoing_fixation_is_known_before_it_fires_with_the_start_it_fires_with() {
        let cam = CameraModel::pupil_invisible();
        let mut tr = DwellTrigger::new(cam, DwellOptions::default()).expect("trigger");
        let g = stream(&[(300.0, 300.0, 200.0), (700.0, 500.0, 900.0), (200.0, 800.0, 1200.0)]);
        let mut seen: Vec<(i64, i64)> = Vec::new(); // (sample stamp, ongoing start)
        let mut events = Vec::new();
        for s in &g {
            if let Some(e) = tr.push(s) {
                events.push(e);
            }
            if let Some(start) = tr.ongoing_start_ns() {
                seen.push((s.stamp_ns, start));
            }
        }
        for e in &events {
            // Known 250 to 150 ms before the dwell completes, with the start the trigger fires
            // with (the first samples of a fixation may still move its start by a sample).
            let early = seen.iter().filter(|(t, _)| *t <= e.stamp_ns - 150_000_000 && *t >= e.stamp_ns - 250_000_000);
            let starts: Vec<i64> = early.map(|(_, st)| *st).collect();
            assert!(!starts.is_empty(), "{e:?}");
            assert!(starts.iter().all(|&st| st == e.fixation_start_ns), "{starts:?} against {e:?}");
            // Not after it fired (the same fixation goes on).
            assert!(!seen.iter().any(|(t, st)| *t > e.stamp_ns && *st == e.fixation_start_ns));
        }
    }

    #[test]
    fn with_the_head_orientation_a_fixation_during_a_head_turn_fires() {
        let cam = CameraModel::pupil_invisible();
        let world_ray = glam::DVec3::Z;
        let q = |k: usize| glam::DQuat::from_rotation_y(-0.3 + 100f64.to_radians() * k as f64 * 0.005);
        let g: Vec<GazeSample> = (0..120)
            .map(|k| {
                let p = cam.project(q(k).inverse() * world_ray).expect("in view");
                sample(k as f64 * 5.0, p.x as f32, p.y as f32)
            })
            .collect();
        let mut plain = DwellTrigger::new(cam, DwellOptions::default()).expect("trigger");
        assert_eq!(g.iter().filter_map(|s| plain.push(s)).count(), 0);
        let mut head = DwellTrigger::new(cam, DwellOptions::default()).expect("trigger");
        let fired: Vec<TriggerEvent> =
            g.iter().enumerate().filter_map(|(k, s)| head.push_oriented(s, Some(q(k)))).collect();
        assert_eq!(fired.len(), 1);
        assert_eq!(fired[0].stamp_ns - fired[0].fixation_start_ns, 350_000_000);
    }

    #[test]
    fn not_worn_outside_and_out_of_order_samples_never_fire() {
        let cam = CameraModel::pupil_invisible();
        let mut tr = DwellTrigger::new(cam, DwellOptions::default()).expect("trigger");
        let g = stream(&[(700.0, 500.0, 900.0)]);
        for s in &g {
            assert!(tr.push(&GazeSample { worn: false, ..*s }).is_none());
            assert!(tr.push(&GazeSample { x_px: 5000.0, ..*s }).is_none());
            assert!(tr.push(&GazeSample { x_px: f32::NAN, ..*s }).is_none());
        }
        let st = tr.stats();
        assert_eq!((st.samples, st.worn, st.inside), (3 * g.len() as u64, 2 * g.len() as u64, 0));
        assert!(DwellTrigger::new(
            CameraModel::pupil_invisible(),
            DwellOptions { dwell_ms: f64::NAN, ..Default::default() }
        )
        .is_err());
    }
}
