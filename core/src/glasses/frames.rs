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
        let Some(frame) = self.log.frame_at(stamp_ns) else { return Ok(None) };
        let image = frame.decode(&self.log.image_topic).map_err(|e| Error::BadFrame {
            topic: self.log.image_topic.clone(),
            stamp_ns,
            message: match e {
                Error::Log { message, .. } => message,
                other => other.to_string(),
            },
        })?;
        let cam = &self.log.camera;
        if (image.width_px, image.height_px) != (cam.width_px, cam.height_px) {
            return Err(Error::Log {
                topic: self.log.image_topic.clone(),
                message: format!(
                    "the frame at {stamp_ns} ns is {}x{} px but the scene camera's info says {}x{}",
                    image.width_px, image.height_px, cam.width_px, cam.height_px
                ),
            });
        }
        Ok(Some(FramePart::whole(image)))
    }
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
    /// The trigger frame (the last one at or before the trigger with the gaze in the image), when
    /// asked for.
    pub whole: Option<TriggerFrame>,
}

/// The glasses crops of trigger `event`: for each of its frames ([`trigger_frames`]) the gaze
/// there ([`gaze_at_frame`]), snapped onto the nearest object blob when snapping is on and the
/// robot's table colours are known (`background`), and the crops of every side around it. With
/// `keep_whole`, the whole trigger frame is kept. Errors when a frame's size is not the camera's.
pub fn trigger_crops(
    frames: &mut dyn SceneFrames,
    gaze: &[GazeSample],
    event: &TriggerEvent,
    opts: &GlassesCropOptions,
    background: Option<&TableColourModel>,
    keep_whole: bool,
) -> Result<TriggerCrops> {
    let (w, h) = (frames.camera().width_px, frames.camera().height_px);
    let stamps = trigger_frames(event, frames.stamps_ns(), opts);
    let trigger_stamp = stamps.iter().copied().filter(|&s| s <= event.stamp_ns).max();
    let snap_model = background.filter(|_| opts.snap.enabled());
    let reach = snap_model.map_or(0, |_| opts.snap.reach_px());
    let mut out = TriggerCrops::default();
    for stamp in stamps {
        let Some(g) = gaze_at_frame(gaze, stamp, opts.gaze_window_ms) else { continue };
        let wide = match glasses_crop_box(w, h, g, opts.side_px + 2 * reach) {
            Ok(b) => b,
            Err(Error::GazeOutside { .. }) => {
                out.outside += 1;
                continue;
            }
            Err(e) => return Err(e),
        };
        let whole = keep_whole && Some(stamp) == trigger_stamp;
        let part = match frames.frame(stamp, (!whole).then_some(wide)) {
            Ok(Some(part)) => part,
            Ok(None) => continue,
            Err(e @ Error::BadFrame { .. }) => {
                out.bad_frames.push(e.to_string());
                continue;
            }
            Err(e) => return Err(e),
        };
        let full = part.origin_px == [0, 0] && part.image.width_px == w && part.image.height_px == h;
        if (whole && !full) || !part.covers(wide) {
            return Err(Error::Run {
                input: "glasses frames".into(),
                message: format!(
                    "frame at {stamp} ns is {}x{} px at ({}, {}) but the scene camera is {w}x{h} and the crop needs {:?}",
                    part.image.width_px, part.image.height_px, part.origin_px[0], part.origin_px[1], wide.to_array()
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
    }
    Ok(out)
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
        let c = trigger_crops(&mut frames, &gaze, &event, &opts, None, true).expect("crops");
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
        let c = trigger_crops(&mut frames, &away, &event, &opts, None, false).expect("outside");
        assert_eq!((c.crops.len(), c.outside), (0, 2));
    }
}
