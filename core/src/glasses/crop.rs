//! The glasses crops of a trigger: which frames of the fixation (the trigger frame and a few
//! before it), the gaze in each, and the square crops around it (snapped onto the object beside
//! the gaze when snapping is on).

use glam::DVec2;

use crate::base::gaze::GazeSample;
use crate::base::image::{BoxPx, RgbImage};
use crate::glasses::snap::{snap_in_region, Snap, SnapOptions};
use crate::glasses::trigger::TriggerEvent;
use crate::robot::background::TableColourModel;
use crate::{Error, Result};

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
    /// Move a gaze that lands on the table beside an object onto it ([`crate::glasses::snap`]).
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

/// The `side_px` glasses crop of `frame` around `gaze`, snapped onto the nearest object when
/// snapping is on and the robot's table colours are known (`model`); the crop keeps the measured
/// gaze in [`GlassesCrop::gaze_px`] and says where it was cut in its box. Errors as
/// [`glasses_crop_box`] (gaze outside the frame).
pub fn snapped_glasses_crop(
    frame: &RgbImage,
    stamp_ns: i64,
    gaze: DVec2,
    side_px: u32,
    model: Option<&TableColourModel>,
    opts: &SnapOptions,
) -> Result<(GlassesCrop, Snap)> {
    let (w, h) = (frame.width_px, frame.height_px);
    let snap = match model.filter(|_| opts.enabled()) {
        Some(m) => {
            let wide = glasses_crop_box(w, h, gaze, side_px + 2 * opts.reach_px())?;
            snap_in_region(&frame.cut(wide, |_, _| true), [wide.u0, wide.v0], gaze, m, opts)
        }
        None => Snap::Kept,
    };
    let mut crop = glasses_crop(frame, stamp_ns, snap.point(gaze), side_px)?;
    crop.gaze_px = [gaze.x as f32, gaze.y as f32];
    Ok((crop, snap))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_crop_is_recentred_on_the_object_beside_the_gaze() {
        const TABLE: [u8; 3] = [150, 100, 60];
        const RED: [u8; 3] = [200, 30, 30];
        let robot = RgbImage::new(40, 10, (0..400).flat_map(|i| if i % 40 < 20 { TABLE } else { RED }).collect())
            .expect("robot");
        let model = TableColourModel::learn(&robot, |i| Some(i % 40 < 20)).expect("model");
        // A 400 x 300 frame of table with a 30 x 30 red object at u 200..230, v 100..130.
        let frame = RgbImage::new(
            400,
            300,
            (0..400 * 300)
                .flat_map(|i| {
                    let (u, v) = (i % 400, i / 400);
                    if (200..230).contains(&u) && (100..130).contains(&v) {
                        RED
                    } else {
                        TABLE
                    }
                })
                .collect(),
        )
        .expect("frame");
        let gaze = DVec2::new(185.0, 115.0);
        let opts = SnapOptions { radius_px: 30, ..SnapOptions::default() };
        let (crop, snap) = snapped_glasses_crop(&frame, 7, gaze, 64, Some(&model), &opts).expect("crop");
        let Snap::Moved { to, distance_px } = snap else { panic!("{snap:?}") };
        assert!((distance_px - 15.0).abs() < 1e-3 && (200.0..230.0).contains(&to.x), "{snap:?}");
        // Centred on the snapped point, not the gaze; the measured gaze is kept.
        assert_eq!((crop.box_px.u1 - crop.box_px.u0, crop.box_px.v1 - crop.box_px.v0), (64, 64));
        assert!((f64::from(crop.box_px.u0 + 32) - to.x).abs() <= 1.0, "{:?}", crop.box_px);
        assert_eq!(crop.gaze_px, [185.0, 115.0]);
        assert_eq!((crop.image.width_px, crop.stamp_ns), (64, 7));
        // Without a model, or off, the plain crop around the gaze.
        let (plain, kept) = snapped_glasses_crop(&frame, 7, gaze, 64, None, &opts).expect("plain");
        assert_eq!((kept, plain.box_px.u0), (Snap::Kept, 185 - 32));
        let off = SnapOptions::default();
        assert_eq!(snapped_glasses_crop(&frame, 7, gaze, 64, Some(&model), &off).expect("off").1, Snap::Kept);
        // Outside the frame: the crop's own error.
        assert!(snapped_glasses_crop(&frame, 7, DVec2::new(500.0, 5.0), 64, Some(&model), &opts).is_err());
    }

    fn sample(t_ms: f64, x: f32, y: f32) -> GazeSample {
        GazeSample { stamp_ns: (t_ms * 1e6) as i64, x_px: x, y_px: y, worn: true }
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
