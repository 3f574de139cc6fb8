//! Working on a fixation's frames while its dwell runs, so the trigger only has to match.
//!
//! A dwell trigger fires `dwell` after its fixation began, and what it is answered from is known
//! before that: its glasses crops come from the fixation's last frames before the trigger
//! ([`crate::glasses::crop::trigger_frames`]) and the glasses are localised in the fixation's
//! last frame `frame_lead_ms` before the dwell completes ([`locate_bound_ns`]). While a fixation
//! goes on ([`DwellTrigger::ongoing_start_ns`]) [`FramePrep`] decodes those frames as their gaze
//! comes in, cuts and embeds their crops and finds and embeds the localisation frame's blobs
//! ([`Session::prepare_crops`], [`Session::prepare_blobs`]); the decoded frames are kept for the
//! trigger. A fixation that ends before its dwell wastes the work (bounded: a few frames each).
//! Nothing here changes an answer: the session takes a prepared result only when the trigger
//! would have computed the same.

use std::collections::VecDeque;

use crate::base::gaze::GazeSample;
use crate::base::image::{BoxPx, RgbImage};
use crate::glasses::crop::{gaze_at_frame, glasses_crop_box, trigger_frames};
use crate::glasses::frames::{
    decode_frame, frame_crops, locate_bound_ns, locate_frame, FramePart, LogFrames, SceneFrames,
};
use crate::glasses::trigger::{DwellTrigger, TriggerEvent};
use crate::io::log::GlassesLog;
use crate::session::Session;
use crate::{Error, Result};

use super::RunOptions;

/// Decoded frames kept: a trigger's crop frames (3 by default) and its localisation frame.
const MAX_DECODED: usize = 5;
/// Frames whose preparation time is remembered for the answers' `prepared_ms`.
const MAX_SPENT: usize = 16;

/// Whose frames [`FramePrep::advance`] works on.
#[derive(Debug, Clone, Copy)]
pub enum Upcoming<'a> {
    /// The trigger due `dwell` after the fixation going on at the sample last pushed to it began
    /// (nothing when none goes on).
    Ongoing(&'a DwellTrigger),
    /// A trigger that fired and waits for the frames and gaze after it
    /// ([`super::trigger_data_until`]).
    Fired(&'a TriggerEvent),
}

/// The frames of a fixation in progress, worked on ahead of its trigger; see the module docs.
#[derive(Debug, Default)]
pub struct FramePrep {
    decoded: Decoded,
    /// (fixation start, frame stamp) of the frames whose crops were prepared.
    crops_done: VecDeque<(i64, i64)>,
    /// The fixation whose localisation frame was prepared.
    blobs_done: Option<i64>,
    /// Wall time spent ahead per frame stamp, ms.
    spent_ms: VecDeque<(i64, f64)>,
}

impl FramePrep {
    /// Work on the frames of the trigger `upcoming` (`now_ns`: the newest stamp in; nothing with a
    /// later stamp is read): the crops of the frames it will use, once their gaze is in, and the
    /// localisation frame's blobs. `gaze_of` gives the gaze the crops are cut from around a
    /// fixation start (the session's learned offset taken out, as the trigger will). Errors only
    /// on the embedder's failure or a frame whose size is not the camera's.
    #[allow(clippy::too_many_arguments)]
    pub fn advance(
        &mut self,
        now_ns: i64,
        upcoming: Upcoming<'_>,
        session: &mut Session<'_>,
        glasses: &GlassesLog,
        gaze_of: &dyn Fn(&Session<'_>, i64) -> Vec<GazeSample>,
        opts: &RunOptions,
        clock: &dyn Fn() -> f64,
    ) -> Result<()> {
        let dwell_ms = opts.dwell.dwell_ms;
        let (due, fired) = match upcoming {
            Upcoming::Ongoing(trigger) => {
                let Some(start) = trigger.ongoing_start_ns() else { return Ok(()) };
                let stamp_ns = start + (dwell_ms * 1e6) as i64;
                (TriggerEvent { id: 0, stamp_ns, fixation_start_ns: start, x_px: 0.0, y_px: 0.0 }, false)
            }
            Upcoming::Fired(event) => (*event, true),
        };
        let due = &due;
        let start = due.fixation_start_ns;
        let window_ns = (opts.crops.gaze_window_ms * 1e6) as i64;
        let stamps = &glasses.frames;
        let known = stamps.partition_point(|f| f.stamp_ns.saturating_add(window_ns) <= now_ns);
        let arrived = stamps.partition_point(|f| f.stamp_ns <= now_ns);
        let first = stamps.partition_point(|f| f.stamp_ns < start);
        if first >= arrived {
            return Ok(());
        }
        // The frames the trigger's crops will come from: the last `frames_before + 1` at or before
        // the dwell's end ([`trigger_frames`]), by the frame period; an eighth of
        // a period more, so that a jittered frame is embedded one too many rather than left to
        // the trigger (one frame in eight: a frame's work wasted).
        let period_ns = match arrived {
            k if k >= 2 => stamps[k - 1].stamp_ns - stamps[k - 2].stamp_ns,
            _ => due.stamp_ns - start,
        };
        let crop_to = due.stamp_ns;
        let crop_from = crop_to - (opts.crops.frames_before as i64 + 1) * period_ns - period_ns / 8;
        let here: Vec<i64> = stamps[first..arrived].iter().map(|f| f.stamp_ns).collect();
        let candidates: Vec<i64> = if fired {
            trigger_frames(due, &here, &opts.crops)
        } else {
            here.iter().copied().filter(|&s| s >= crop_from && s <= crop_to).collect()
        };
        // A frame is decoded as soon as it is here; its crops are cut once the gaze around it is.
        for &s in &candidates {
            // A frame that does not decode is the trigger's to report (it skips it, counted).
            match self.decoded.ensure(glasses, s) {
                Ok(_) | Err(Error::BadFrame { .. }) => {}
                Err(e) => return Err(e),
            }
        }
        let all = &here[..known.saturating_sub(first).min(here.len())];
        let crop_frames: Vec<i64> = candidates
            .into_iter()
            .filter(|&s| all.binary_search(&s).is_ok() && !self.crops_done.contains(&(start, s)))
            .collect();
        let blob_frame = match opts.localize {
            Some(l) if self.blobs_done != Some(start) => {
                let by = locate_bound_ns(due, dwell_ms, l.frame_lead_ms);
                // Every frame to the bound and the gaze at it are in.
                (by.saturating_add(window_ns) <= now_ns).then_some(by)
            }
            _ => None,
        };
        if crop_frames.is_empty() && blob_frame.is_none() {
            return Ok(());
        }
        let gaze = gaze_of(session, start);
        let camera = glasses.camera;
        if let Some(by) = blob_frame {
            self.blobs_done = Some(start);
            let early = TriggerEvent { stamp_ns: by, ..*due };
            let usable = |s: i64| {
                gaze_at_frame(&gaze, s, opts.crops.gaze_window_ms)
                    .is_some_and(|g| glasses_crop_box(camera.width_px, camera.height_px, g, 1).is_ok())
            };
            if let Some(s) = locate_frame(&early, all, by, usable).filter(|&s| session.wants_blobs(s)) {
                let t0 = clock();
                match self.decoded.pin(glasses, s) {
                    Ok(Some(image)) => {
                        session.prepare_blobs(s, image)?;
                    }
                    Ok(None) | Err(Error::BadFrame { .. }) => {}
                    Err(e) => return Err(e),
                }
                self.spend(s, clock() - t0);
            }
        }
        for s in crop_frames {
            self.crops_done.push_back((start, s));
            if self.crops_done.len() > MAX_SPENT {
                self.crops_done.pop_front();
            }
            let t0 = clock();
            let crops = frame_crops(&mut self.frames(glasses), &gaze, s, &opts.crops, session.background())?;
            session.prepare_crops(&crops.crops)?;
            self.spend(s, clock() - t0);
        }
        Ok(())
    }

    /// The scene frames of `glasses`, decoded once and kept (the last few).
    pub fn frames<'a>(&'a mut self, glasses: &'a GlassesLog) -> CachedFrames<'a> {
        CachedFrames { log: LogFrames::new(glasses), glasses, decoded: &mut self.decoded }
    }

    /// The wall time spent ahead on the frames stamped `stamps_ns`, ms.
    pub fn spent_ms(&self, stamps_ns: &[i64]) -> f64 {
        self.spent_ms.iter().filter(|(s, _)| stamps_ns.contains(s)).map(|(_, ms)| ms).sum()
    }

    fn spend(&mut self, stamp_ns: i64, ms: f64) {
        match self.spent_ms.iter_mut().find(|(s, _)| *s == stamp_ns) {
            Some((_, total)) => *total += ms,
            None => {
                if self.spent_ms.len() == MAX_SPENT {
                    self.spent_ms.pop_front();
                }
                self.spent_ms.push_back((stamp_ns, ms));
            }
        }
    }
}

/// Decoded scene frames: the last [`MAX_DECODED`], and one pinned (the localisation frame,
/// which the trigger reads after its later frames were decoded).
#[derive(Debug, Default)]
struct Decoded {
    ring: VecDeque<(i64, RgbImage)>,
    pinned: Option<(i64, RgbImage)>,
}

impl Decoded {
    fn get(&self, stamp_ns: i64) -> Option<&RgbImage> {
        self.pinned.iter().chain(&self.ring).find(|(s, _)| *s == stamp_ns).map(|(_, image)| image)
    }

    /// Decode frame `stamp_ns` of `log` unless it is kept; false when the log has no such frame.
    fn ensure(&mut self, log: &GlassesLog, stamp_ns: i64) -> Result<bool> {
        if self.get(stamp_ns).is_some() {
            return Ok(true);
        }
        let Some(image) = decode_frame(log, stamp_ns)? else { return Ok(false) };
        if self.ring.len() == MAX_DECODED {
            self.ring.pop_front();
        }
        self.ring.push_back((stamp_ns, image));
        Ok(true)
    }

    /// [`Decoded::ensure`], and keep the frame pinned (in place of the one pinned before); the
    /// frame, `None` when the log has none at that stamp.
    fn pin(&mut self, log: &GlassesLog, stamp_ns: i64) -> Result<Option<&RgbImage>> {
        if self.pinned.as_ref().is_none_or(|(s, _)| *s != stamp_ns) {
            if !self.ensure(log, stamp_ns)? {
                return Ok(None);
            }
            if let Some(i) = self.ring.iter().position(|(s, _)| *s == stamp_ns) {
                self.pinned = self.ring.remove(i);
            }
        }
        Ok(self.pinned.as_ref().map(|(_, image)| image))
    }
}

/// A glasses log's frames ([`LogFrames`]) decoded once and kept ([`FramePrep`]'s), a region
/// asked for cut from the kept frame.
#[derive(Debug)]
pub struct CachedFrames<'a> {
    log: LogFrames<'a>,
    glasses: &'a GlassesLog,
    decoded: &'a mut Decoded,
}

impl SceneFrames for CachedFrames<'_> {
    fn camera(&self) -> &crate::base::camera::CameraModel {
        self.log.camera()
    }
    fn stamps_ns(&self) -> &[i64] {
        self.log.stamps_ns()
    }
    fn frame(&mut self, stamp_ns: i64, region: Option<BoxPx>) -> Result<Option<FramePart>> {
        if !self.decoded.ensure(self.glasses, stamp_ns)? {
            return Ok(None);
        }
        let Some(image) = self.decoded.get(stamp_ns) else { return Ok(None) };
        Ok(Some(match region {
            Some(b) => FramePart { origin_px: [b.u0, b.v0], image: image.cut(b, |_, _| true) },
            None => FramePart::whole(image.clone()),
        }))
    }
}
