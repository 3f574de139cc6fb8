//! The glasses crops of one trigger, from wherever the scene frames come from.
//!
//! A log holds whole compressed frames; the simulation renders what is asked for (the region
//! around the gaze, or the whole frame where localisation needs it). Both sit behind
//! [`SceneFrames`], so `gazepick run`, the browser page and the evaluation cut, snap and keep
//! their crops with the one function [`trigger_crops`].

use glam::DVec2;

use crate::base::camera::CameraModel;
use crate::base::gaze::GazeSample;
use crate::base::image::{BoxPx, RgbImage};
use crate::glasses::crop::{gaze_at_frame, glasses_crop_box, trigger_frames, GlassesCrop, GlassesCropOptions};
use crate::glasses::snap::{snap_in_region, Snap};
use crate::glasses::trigger::TriggerEvent;
use crate::io::log::GlassesLog;
use crate::robot::background::TableColourModel;
use crate::{Error, Result};

/// A scene frame, or the part of it that was asked for.
#[derive(Debug, Clone)]
pub struct FramePart {
    /// Where the part's top-left pixel lies in the whole frame, px.
    pub origin_px: [u32; 2],
    /// The pixels.
    pub image: RgbImage,
}

impl FramePart {
    /// A whole frame.
    pub fn whole(image: RgbImage) -> Self {
        Self { origin_px: [0, 0], image }
    }

    /// Whether the part holds every pixel of `b` (whole-frame coordinates).
    pub fn covers(&self, b: BoxPx) -> bool {
        let [u0, v0] = self.origin_px;
        b.u0 >= u0 && b.v0 >= v0 && b.u1 <= u0 + self.image.width_px && b.v1 <= v0 + self.image.height_px
    }

    /// The pixels of `b` (whole-frame coordinates; clipped to the part).
    pub fn cut(&self, b: BoxPx) -> RgbImage {
        let [u0, v0] = self.origin_px;
        let rel = BoxPx {
            u0: b.u0.saturating_sub(u0),
            v0: b.v0.saturating_sub(v0),
            u1: b.u1.saturating_sub(u0),
            v1: b.v1.saturating_sub(v0),
        };
        self.image.cut(rel, |_, _| true)
    }
}

/// The glasses' scene frames: stamps, and pixels on demand.
pub trait SceneFrames {
    /// The scene camera (every frame has its size).
    fn camera(&self) -> &CameraModel;
    /// The stamps of the frames, ns, ascending.
    fn stamps_ns(&self) -> &[i64];
    /// The frame stamped `stamp_ns`, or a part of it that covers `region` (whole-frame pixels;
    /// `None`: the whole frame). `Ok(None)` when there is no frame at that stamp.
    fn frame(&mut self, stamp_ns: i64, region: Option<BoxPx>) -> Result<Option<FramePart>>;
}

/// The frames of a glasses log, decoded when asked for (whole: a JPEG decodes whole anyway).
#[derive(Debug)]
pub struct LogFrames<'a> {
    log: &'a GlassesLog,
    stamps: Vec<i64>,
}

impl<'a> LogFrames<'a> {
    /// The frames of `log`.
    pub fn new(log: &'a GlassesLog) -> Self {
        Self { log, stamps: log.frame_stamps_ns() }
    }
}

impl SceneFrames for LogFrames<'_> {
    fn camera(&self) -> &CameraModel {
        &self.log.camera
    }
    fn stamps_ns(&self) -> &[i64] {
        &self.stamps
    }
    fn frame(&mut self, stamp_ns: i64, _region: Option<BoxPx>) -> Result<Option<FramePart>> {
        Ok(decode_frame(self.log, stamp_ns)?.map(FramePart::whole))
    }
}

/// The frame of `log` stamped `stamp_ns`, decoded (`None`: there is none). Errors on a frame
/// that does not decode ([`Error::BadFrame`]) or whose size is not the scene camera's.
pub fn decode_frame(log: &GlassesLog, stamp_ns: i64) -> Result<Option<RgbImage>> {
    let Some(frame) = log.frame_at(stamp_ns) else { return Ok(None) };
    let image = frame.decode(&log.image_topic).map_err(|e| Error::BadFrame {
        topic: log.image_topic.clone(),
        stamp_ns,
        message: match e {
            Error::Log { message, .. } => message,
            other => other.to_string(),
        },
    })?;
    let cam = &log.camera;
    if (image.width_px, image.height_px) != (cam.width_px, cam.height_px) {
        return Err(Error::Log {
            topic: log.image_topic.clone(),
            message: format!(
                "the frame at {stamp_ns} ns is {}x{} px but the scene camera's info says {}x{}",
                image.width_px, image.height_px, cam.width_px, cam.height_px
            ),
        });
    }
    Ok(Some(image))
}

/// One still frame as the only scene frame: the browser page's shown frame, which the visitor's
/// pointer gazes at for as long as they like.
#[derive(Debug)]
pub struct StillFrame<'a> {
    camera: CameraModel,
    stamps: [i64; 1],
    image: &'a RgbImage,
}

impl<'a> StillFrame<'a> {
    /// `image`, seen by `camera`, stamped `stamp_ns`.
    pub fn new(camera: CameraModel, stamp_ns: i64, image: &'a RgbImage) -> Self {
        Self { camera, stamps: [stamp_ns], image }
    }
}

impl SceneFrames for StillFrame<'_> {
    fn camera(&self) -> &CameraModel {
        &self.camera
    }
    fn stamps_ns(&self) -> &[i64] {
        &self.stamps
    }
    fn frame(&mut self, stamp_ns: i64, region: Option<BoxPx>) -> Result<Option<FramePart>> {
        if stamp_ns != self.stamps[0] {
            return Ok(None);
        }
        Ok(Some(match region {
            // Only the region: the page answers on a 1088x1080 frame at pointer speed.
            Some(b) => FramePart { origin_px: [b.u0, b.v0], image: self.image.cut(b, |_, _| true) },
            None => FramePart::whole(self.image.clone()),
        }))
    }
}

/// The whole trigger frame, kept for localising the glasses.
#[derive(Debug, Clone)]
pub struct TriggerFrame {
    /// Its stamp, ns.
    pub stamp_ns: i64,
    /// The measured gaze in it, px.
    pub gaze_px: DVec2,
    /// The frame.
    pub image: RgbImage,
}

/// What one frame of a trigger gave.
#[derive(Debug, Clone, Copy)]
pub struct FrameCrop {
    /// The frame's stamp, ns.
    pub stamp_ns: i64,
    /// The measured gaze in it, px.
    pub gaze_px: DVec2,
    /// What snapping did with it.
    pub snap: Snap,
}

/// The crops of one trigger.
#[derive(Debug, Clone, Default)]
pub struct TriggerCrops {
    /// The crops, frame by frame, each frame's sides in [`GlassesCropOptions::sides_px`] order.
    pub crops: Vec<GlassesCrop>,
    /// Per frame that gave crops, where its gaze was and what snapping did.
    pub frames: Vec<FrameCrop>,
    /// Frames whose gaze was outside the image.
    pub outside: usize,
    /// Frames that did not decode (truncated, corrupt), skipped: what each said.
    pub bad_frames: Vec<String>,
    /// The frame the glasses are localised in, whole, when asked for: the last frame of the
    /// fixation at or before the bound given ([`locate_bound_ns`]) with the gaze in the image,
    /// else the trigger frame.
    pub whole: Option<TriggerFrame>,
}

/// The glasses crops of trigger `event`: for each of its frames ([`trigger_frames`]) the gaze
/// there ([`gaze_at_frame`]), snapped onto the nearest object blob when snapping is on and the
/// robot's table colours are known (`background`), and the crops of every side around it. With
/// `whole_by_ns` (a [`locate_bound_ns`]), a whole frame is kept ([`TriggerCrops::whole`]).
/// Errors when a frame's size is not the camera's.
pub fn trigger_crops(
    frames: &mut dyn SceneFrames,
    gaze: &[GazeSample],
    event: &TriggerEvent,
    opts: &GlassesCropOptions,
    background: Option<&TableColourModel>,
    whole_by_ns: Option<i64>,
) -> Result<TriggerCrops> {
    let (w, h) = (frames.camera().width_px, frames.camera().height_px);
    let stamps = trigger_frames(event, frames.stamps_ns(), opts);
    let whole_stamp = whole_by_ns.and_then(|by| {
        locate_frame(event, frames.stamps_ns(), by, |stamp| {
            gaze_at_frame(gaze, stamp, opts.gaze_window_ms).is_some_and(|g| glasses_crop_box(w, h, g, 1).is_ok())
        })
    });
    let snap_model = background.filter(|_| opts.snap.enabled());
    let mut out = TriggerCrops::default();
    for &stamp in &stamps {
        cut_frame(&mut out, frames, gaze, stamp, opts, snap_model, Some(stamp) == whole_stamp)?;
    }
    // The frame to localise in is earlier than the crops' frames.
    if let Some(stamp) = whole_stamp.filter(|s| !stamps.contains(s)) {
        let g = gaze_at_frame(gaze, stamp, opts.gaze_window_ms);
        match (g, frames.frame(stamp, None)) {
            (Some(g), Ok(Some(part)))
                if part.origin_px == [0, 0] && (part.image.width_px, part.image.height_px) == (w, h) =>
            {
                out.whole = Some(TriggerFrame { stamp_ns: stamp, gaze_px: g, image: part.image });
            }
            (_, Err(e @ Error::BadFrame { .. })) => out.bad_frames.push(e.to_string()),
            (_, Err(e)) => return Err(e),
            _ => {}
        }
    }
    Ok(out)
}

/// The crops of one scene frame as [`trigger_crops`] cuts them for a trigger that uses it: what a
/// pipeline cuts and embeds while a fixation's dwell runs ([`crate::pipeline::FramePrep`]).
pub fn frame_crops(
    frames: &mut dyn SceneFrames,
    gaze: &[GazeSample],
    stamp_ns: i64,
    opts: &GlassesCropOptions,
    background: Option<&TableColourModel>,
) -> Result<TriggerCrops> {
    let mut out = TriggerCrops::default();
    cut_frame(&mut out, frames, gaze, stamp_ns, opts, background.filter(|_| opts.snap.enabled()), false)?;
    Ok(out)
}

/// Cut frame `stamp`'s crops into `out` (the frame kept whole there with `whole`).
fn cut_frame(
    out: &mut TriggerCrops,
    frames: &mut dyn SceneFrames,
    gaze: &[GazeSample],
    stamp: i64,
    opts: &GlassesCropOptions,
    snap_model: Option<&TableColourModel>,
    whole: bool,
) -> Result<()> {
    let (w, h) = (frames.camera().width_px, frames.camera().height_px);
    let reach = snap_model.map_or(0, |_| opts.snap.reach_px());
    let Some(g) = gaze_at_frame(gaze, stamp, opts.gaze_window_ms) else { return Ok(()) };
    let wide = match glasses_crop_box(w, h, g, opts.side_px + 2 * reach) {
        Ok(b) => b,
        Err(Error::GazeOutside { .. }) => {
            out.outside += 1;
            return Ok(());
        }
        Err(e) => return Err(e),
    };
    let part = match frames.frame(stamp, (!whole).then_some(wide)) {
        Ok(Some(part)) => part,
        Ok(None) => return Ok(()),
        Err(e @ Error::BadFrame { .. }) => {
            out.bad_frames.push(e.to_string());
            return Ok(());
        }
        Err(e) => return Err(e),
    };
    let full = part.origin_px == [0, 0] && part.image.width_px == w && part.image.height_px == h;
    if (whole && !full) || !part.covers(wide) {
        return Err(Error::Run {
            input: "glasses frames".into(),
            message: format!(
                "frame at {stamp} ns is {}x{} px at ({}, {}) but the scene camera is {w}x{h} and the crop needs {:?}",
                part.image.width_px,
                part.image.height_px,
                part.origin_px[0],
                part.origin_px[1],
                wide.to_array()
            ),
        });
    }
    let snap = match snap_model {
        Some(m) => snap_in_region(&part.cut(wide), [wide.u0, wide.v0], g, m, &opts.snap),
        None => Snap::Kept,
    };
    let centre = snap.point(g);
    for side in opts.sides_px() {
        let box_px = glasses_crop_box(w, h, centre, side)?;
        out.crops.push(GlassesCrop {
            stamp_ns: stamp,
            gaze_px: [g.x as f32, g.y as f32],
            box_px,
            image: part.cut(box_px),
        });
    }
    out.frames.push(FrameCrop { stamp_ns: stamp, gaze_px: g, snap });
    if whole {
        out.whole = Some(TriggerFrame { stamp_ns: stamp, gaze_px: g, image: part.image });
    }
    Ok(())
}

/// The latest stamp the frame a trigger localises the glasses in may have: `lead_ms` before the
/// dwell completes (`fixation_start + dwell_ms - lead_ms`), at most the trigger. A frame that
/// early can be worked on while the dwell runs ([`crate::pipeline::FramePrep`]), so the trigger
/// does not wait for it; the same fixation, so the same object under the gaze.
pub fn locate_bound_ns(event: &TriggerEvent, dwell_ms: f64, lead_ms: f64) -> i64 {
    let ahead_ns = ((dwell_ms - lead_ms).max(0.0) * 1e6) as i64;
    event.stamp_ns.min(event.fixation_start_ns.saturating_add(ahead_ns))
}

/// The frame (stamp) of `frame_stamps_ns` (ascending) a trigger localises the glasses in: the
/// last of its fixation at or before `by_ns` that is `usable` (the gaze there is known and in
/// the image), else the last usable one at or before the trigger; `None` when no frame of the
/// fixation is usable.
pub fn locate_frame(
    event: &TriggerEvent,
    frame_stamps_ns: &[i64],
    by_ns: i64,
    usable: impl Fn(i64) -> bool,
) -> Option<i64> {
    let lo = frame_stamps_ns.partition_point(|&t| t < event.fixation_start_ns);
    let last_of = |bound: i64| {
        let hi = frame_stamps_ns.partition_point(|&t| t <= bound);
        frame_stamps_ns.get(lo..hi.max(lo))?.iter().rev().copied().find(|&s| usable(s))
    };
    last_of(by_ns.min(event.stamp_ns)).or_else(|| last_of(event.stamp_ns))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Frames of one colour each, counting what was asked.
    struct Solid {
        camera: CameraModel,
        stamps: Vec<i64>,
        asked: Vec<Option<BoxPx>>,
    }

    impl SceneFrames for Solid {
        fn camera(&self) -> &CameraModel {
            &self.camera
        }
        fn stamps_ns(&self) -> &[i64] {
            &self.stamps
        }
        fn frame(&mut self, stamp_ns: i64, region: Option<BoxPx>) -> Result<Option<FramePart>> {
            self.asked.push(region);
            let (w, h) = (self.camera.width_px, self.camera.height_px);
            let v = (stamp_ns / 1_000_000) as u8;
            let b = region.unwrap_or(BoxPx { u0: 0, v0: 0, u1: w, v1: h });
            let image = RgbImage::new(b.width(), b.height(), vec![v; (b.area() * 3) as usize])?;
            Ok(Some(FramePart { origin_px: [b.u0, b.v0], image }))
        }
    }

    #[test]
    fn crops_come_from_the_parts_asked_for_and_the_trigger_frame_is_kept_whole() {
        let camera = CameraModel::pinhole(320, 240, 300.0, 300.0, 159.5, 119.5).expect("camera");
        let mut frames = Solid { camera, stamps: vec![10_000_000, 20_000_000, 30_000_000], asked: Vec::new() };
        let gaze: Vec<GazeSample> =
            (0..40).map(|i| GazeSample { stamp_ns: i * 1_000_000, x_px: 300.0, y_px: 100.0, worn: true }).collect();
        let event = TriggerEvent { id: 1, stamp_ns: 25_000_000, fixation_start_ns: 0, x_px: 300.0, y_px: 100.0 };
        let opts = GlassesCropOptions { side_px: 64, zoom_px: 32, frames_before: 2, ..GlassesCropOptions::default() };
        let c = trigger_crops(&mut frames, &gaze, &event, &opts, None, Some(event.stamp_ns)).expect("crops");
        // Frames at 10 and 20 ms (the trigger frame), two sides each.
        assert_eq!(c.crops.len(), 4);
        assert_eq!(c.frames.len(), 2);
        assert_eq!(frames.asked.len(), 2);
        assert!(frames.asked[0].is_some() && frames.asked[1].is_none(), "{:?}", frames.asked);
        let whole = c.whole.expect("trigger frame");
        assert_eq!((whole.stamp_ns, whole.image.width_px), (20_000_000, 320));
        // The crop is shifted into the frame at its right edge, and its pixels are its frame's.
        assert_eq!(c.crops[0].box_px.to_array(), [256, 68, 320, 132]);
        assert_eq!(c.crops[2].image.pixel(0, 0), [20, 20, 20]);
        assert_eq!(c.crops[3].box_px.width(), 32);
        // A gaze outside the image is counted, not cut.
        let away: Vec<GazeSample> = gaze.iter().map(|s| GazeSample { x_px: 400.0, ..*s }).collect();
        let c = trigger_crops(&mut frames, &away, &event, &opts, None, None).expect("outside");
        assert_eq!((c.crops.len(), c.outside), (0, 2));
        // Localising in an earlier frame than the crops': it is fetched whole as well.
        let opts = GlassesCropOptions { frames_before: 0, ..opts };
        frames.asked.clear();
        let c = trigger_crops(&mut frames, &gaze, &event, &opts, None, Some(12_000_000)).expect("early");
        assert_eq!(c.frames.len(), 1);
        assert_eq!(frames.asked.len(), 2);
        assert!(frames.asked[0].is_some() && frames.asked[1].is_none(), "{:?}", frames.asked);
        assert_eq!(c.whole.expect("early frame").stamp_ns, 10_000_000);
    }

    #[test]
    fn the_frame_to_localise_in_is_the_last_usable_one_of_the_fixation_by_the_bound() {
        let stamps = [0, 33, 66, 100, 133, 166].map(|ms| ms * 1_000_000);
        let event = TriggerEvent { id: 1, stamp_ns: 150_000_000, fixation_start_ns: 30_000_000, x_px: 0.0, y_px: 0.0 };
        assert_eq!(locate_bound_ns(&event, 350.0, 150.0), 150_000_000);
        assert_eq!(locate_bound_ns(&event, 100.0, 30.0), 100_000_000);
        assert_eq!(locate_bound_ns(&event, 100.0, 300.0), 30_000_000);
        let all = |_| true;
        assert_eq!(locate_frame(&event, &stamps, 100_000_000, all), Some(100_000_000));
        assert_eq!(locate_frame(&event, &stamps, 99_000_000, all), Some(66_000_000));
        // Not before the fixation: then the trigger's own frame.
        assert_eq!(locate_frame(&event, &stamps, 10_000_000, all), Some(133_000_000));
        assert_eq!(
            locate_frame(&event, &stamps, 100_000_000, |s| s != 100_000_000 && s != 66_000_000),
            Some(33_000_000)
        );
        assert_eq!(locate_frame(&event, &stamps, 100_000_000, |_| false), None);
    }
}
