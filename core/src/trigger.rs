//! The glasses side's decision (paper §3): when does the wearer mean an object, and which
//! crops of the scene video show it.
//!
//! The paper's intention module is external; [`IntentTrigger`] is its seam. [`DwellTrigger`] is
//! the one built in: an online I-VT fixation detector ([`crate::gaze::detect_fixations`] over a
//! short history, with the same thresholds) that fires once per fixation when it has lasted the
//! dwell time. The trigger then asks for the scene frames of that fixation: the frame at the
//! trigger and a few before it (and, optionally, after it — the paper's future work), each
//! cropped around the gaze measured during that frame.

use glam::DVec2;
use serde::Serialize;

use crate::camera::CameraModel;
use crate::gaze::{detect_fixations_in_world, FixationOptions, GazeSample};
use crate::project::{BoxPx, RgbImage};
use crate::snap::SnapOptions;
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
        })
    }
}

impl IntentTrigger for DwellTrigger {
    /// Without orientations the fixation detector works in scene-camera coordinates; with them
    /// (for every sample) it compensates head motion
    /// ([`crate::gaze::detect_fixations_in_world`]).
    fn push_oriented(&mut self, s: &GazeSample, world_from_camera: Option<glam::DQuat>) -> Option<TriggerEvent> {
        self.stats.samples += 1;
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

/// Side of the glasses crop around the gaze point at a trigger, px: on Pupil Invisible's scene
/// camera about 12 degrees. The network is trained on 192 px crops with zoomed ones mixed in;
/// at the trigger 160 px picks better (docs/BENCHMARKS.md, "The glasses crop's size": chosen on
/// seeds 5000 / 6000 / 7000 among 128 to 224 px).
pub const GLASSES_CROP_PX: u32 = 160;

/// Options of the glasses crops around a trigger.
#[derive(Debug, Clone, Copy)]
pub struct GlassesCropOptions {
    /// Side of the square crop around the gaze point, px ([`GLASSES_CROP_PX`]; the dataset's
    /// `glasses_crop_px` is 192).
    pub side_px: u32,
    /// Side of a second, tighter crop around the same gaze point, px (0: none). Both are embedded
    /// and their distances averaged with the other frames': the tight one shows a small or
    /// distant object larger and with fewer neighbours.
    pub zoom_px: u32,
    /// Frames of the fixation before the trigger frame to use as well.
    pub frames_before: usize,
    /// Frames after the trigger to wait for (adds latency; the paper's future work).
    pub frames_after: usize,
    /// Gaze samples within this of a frame's stamp give its gaze point, ms.
    pub gaze_window_ms: f64,
    /// Move a gaze that lands on the table beside an object onto it ([`crate::snap`]).
    pub snap: SnapOptions,
}

impl Default for GlassesCropOptions {
    fn default() -> Self {
        Self {
            side_px: GLASSES_CROP_PX,
            zoom_px: 0,
            frames_before: 2,
            frames_after: 0,
            gaze_window_ms: 1000.0 / 60.0,
            snap: SnapOptions::default(),
        }
    }
}

impl GlassesCropOptions {
    /// The crop sides cut from each frame: `side_px`, then `zoom_px` when it is set and smaller.
    pub fn sides_px(&self) -> impl Iterator<Item = u32> {
        let zoom = (self.zoom_px > 0 && self.zoom_px < self.side_px).then_some(self.zoom_px);
        std::iter::once(self.side_px).chain(zoom)
    }
}

/// The scene frames a trigger wants (stamps, ascending): the last `frames_before + 1` frames of the
/// fixation up to the trigger, then `frames_after` frames after it. `frame_stamps_ns` ascending.
pub fn trigger_frames(trigger: &TriggerEvent, frame_stamps_ns: &[i64], opts: &GlassesCropOptions) -> Vec<i64> {
    let lo = frame_stamps_ns.partition_point(|&t| t < trigger.fixation_start_ns);
    let hi = frame_stamps_ns.partition_point(|&t| t <= trigger.stamp_ns);
    let during = frame_stamps_ns.get(lo..hi).unwrap_or(&[]);
    let before = &during[during.len().saturating_sub(opts.frames_before + 1)..];
    let after = frame_stamps_ns.get(hi..).unwrap_or(&[]).iter().take(opts.frames_after);
    before.iter().chain(after).copied().collect()
}

/// The mean gaze pixel of the valid samples within `window_ms` of `stamp_ns` (`gaze` in time
/// order); `None` when there is none.
pub fn gaze_at_frame(gaze: &[GazeSample], stamp_ns: i64, window_ms: f64) -> Option<DVec2> {
    let w = (window_ms * 1e6) as i64;
    let lo = gaze.partition_point(|s| s.stamp_ns < stamp_ns - w);
    let hi = gaze.partition_point(|s| s.stamp_ns <= stamp_ns + w);
    let pts: Vec<DVec2> = gaze
        .get(lo..hi)?
        .iter()
        .filter(|s| s.worn && s.x_px.is_finite() && s.y_px.is_finite())
        .map(|s| DVec2::new(f64::from(s.x_px), f64::from(s.y_px)))
        .collect();
    (!pts.is_empty()).then(|| pts.iter().sum::<DVec2>() / pts.len() as f64)
}

/// A square crop of a scene frame around the gaze.
#[derive(Debug, Clone)]
pub struct GlassesCrop {
    /// The frame's stamp, ns.
    pub stamp_ns: i64,
    /// The gaze point it is centred on, px.
    pub gaze_px: [f32; 2],
    /// Where it was cut.
    pub box_px: BoxPx,
    /// The pixels.
    pub image: RgbImage,
}

/// The `side`-px square around `gaze` in a `width x height` frame, shifted to stay inside it (at
/// most the frame's smaller side). Errors when the gaze is not finite or outside the frame.
pub fn glasses_crop_box(width: u32, height: u32, gaze: DVec2, side_px: u32) -> Result<BoxPx> {
    let inside = gaze.is_finite()
        && gaze.x >= -0.5
        && gaze.y >= -0.5
        && gaze.x < f64::from(width) - 0.5
        && gaze.y < f64::from(height) - 0.5;
    if !inside {
        return Err(Error::GazeOutside { x_px: gaze.x as f32, y_px: gaze.y as f32, width, height });
    }
    // Square even in a small frame: the side is at most the frame's smaller side.
    let s = side_px.min(width).min(height);
    let start = |c: f64, size: u32| -> (u32, u32) {
        let u0 = (c.round() as i64 - i64::from(s / 2)).clamp(0, i64::from(size - s)) as u32;
        (u0, u0 + s)
    };
    let (u0, u1) = start(gaze.x, width);
    let (v0, v1) = start(gaze.y, height);
    Ok(BoxPx { u0, v0, u1, v1 })
}

/// The crop of [`glasses_crop_box`] cut from `frame`.
pub fn glasses_crop(frame: &RgbImage, stamp_ns: i64, gaze: DVec2, side_px: u32) -> Result<GlassesCrop> {
    let box_px = glasses_crop_box(frame.width_px, frame.height_px, gaze, side_px)?;
    Ok(GlassesCrop { stamp_ns, gaze_px: [gaze.x as f32, gaze.y as f32], box_px, image: frame.cut(box_px, |_, _| true) })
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

    #[test]
    fn frames_and_crops_around_the_trigger() {
        let e = TriggerEvent { id: 1, stamp_ns: 1_000_000_000, fixation_start_ns: 600_000_000, x_px: 10.0, y_px: 10.0 };
        let frames: Vec<i64> = (0..60).map(|k| k * 33_333_333).collect();
        let opts = GlassesCropOptions { frames_after: 1, ..Default::default() };
        let f = trigger_frames(&e, &frames, &opts);
        assert_eq!(f, vec![frames[28], frames[29], frames[30], frames[31]]);
        let img = RgbImage::new(100, 80, (0..100 * 80 * 3).map(|i| (i % 251) as u8).collect()).expect("img");
        let c = glasses_crop(&img, 0, DVec2::new(5.0, 70.0), 32).expect("crop");
        assert_eq!(c.box_px, BoxPx { u0: 0, v0: 48, u1: 32, v1: 80 });
        assert_eq!(c.image.pixel(0, 0), img.pixel(0, 48));
        let big = glasses_crop(&img, 0, DVec2::new(50.0, 40.0), 192).expect("big");
        assert_eq!((big.image.width_px, big.image.height_px), (80, 80));
        assert!(matches!(glasses_crop(&img, 0, DVec2::new(100.0, 10.0), 32), Err(Error::GazeOutside { .. })));
        let g = vec![sample(990.0, 10.0, 20.0), sample(1000.0, 12.0, 22.0), sample(1100.0, 50.0, 50.0)];
        let p = gaze_at_frame(&g, 1_000_000_000, 16.7).expect("gaze");
        assert!((p.x - 11.0).abs() < 1e-6 && (p.y - 21.0).abs() < 1e-6);
        assert!(gaze_at_frame(&g, 2_000_000_000, 16.7).is_none());
    }

    #[test]
    fn a_zoom_crop_is_a_second_side_inside_the_first() {
        let sides =
            |zoom_px| GlassesCropOptions { side_px: 192, zoom_px, ..Default::default() }.sides_px().collect::<Vec<_>>();
        assert_eq!(sides(0), vec![192]);
        assert_eq!(sides(160), vec![192, 160]);
        assert_eq!(sides(192), vec![192], "a zoom as large as the crop adds nothing");
        // Both are centred on the gaze and shifted into the frame the same way, so the tight one
        // lies inside the wide one everywhere, the frame's corners included.
        for (x, y) in [(3.0, 4.0), (1080.0, 1075.0), (500.0, 20.0), (544.0, 540.0), (100.0, 1000.0)] {
            let g = DVec2::new(x, y);
            let (a, b) = (
                glasses_crop_box(1088, 1080, g, 192).expect("wide"),
                glasses_crop_box(1088, 1080, g, 160).expect("tight"),
            );
            assert!(a.u0 <= b.u0 && a.v0 <= b.v0 && b.u1 <= a.u1 && b.v1 <= a.v1, "{a:?} {b:?} at {g}");
            assert_eq!((b.u1 - b.u0, b.v1 - b.v0), (160, 160));
        }
    }
}
