//! Loading an input into the demo: a dropped log, bag or PCD, or a scene generated in the page;
//! each ends in `Demo::install`, which runs the robot side as `gazepick run` does and keeps
//! what later gazes need.

use gazepick_core::glasses::trigger::DwellTrigger;
use gazepick_core::io::log::{read_glasses_log, stream_robot_frames, GlassesLog, RobotFrame, TfBuffer};
use gazepick_core::io::mcapread::Flow;
use gazepick_core::pipeline::{robot_estimates, RobotPeriod};
use gazepick_core::robot::project::robot_crops;
use gazepick_core::{Error, Result};

use super::{no_log, Demo, Loaded, Wearer, PAGE_VIEWS, PAGE_VIEW_PERIOD_S};
use crate::page::{empty_report, object_views, read_truth, refinement, truth_centres, Input, LoadTimings, Summary};

/// Whether the robot camera moved between `frames` (their TF poses differ by more than 5 mm or
/// about 1 degree): then the page fuses them; else it estimates the last alone, as before.
fn camera_moved(frames: &[RobotFrame]) -> bool {
    let poses: Vec<_> = frames.iter().filter_map(|f| f.base_from_camera).collect();
    poses.windows(2).any(|w| {
        let moved_m = (w[0].translation - w[1].translation).length();
        let turned = (w[0].matrix3 - w[1].matrix3).to_cols_array().iter().fold(0.0f64, |m, v| m.max(v.abs()));
        moved_m > 0.005 || turned > 0.017
    })
}

/// An input read and about to be installed: its robot frames, TF and glasses side.
struct Incoming<'a> {
    name: &'a str,
    input: Input,
    frames: &'a [RobotFrame],
    tf: TfBuffer,
    /// The robot frame the log's TF has ([`gazepick_core::io::log::RobotLog::base_frame`]).
    base_frame: String,
    glasses: Option<GlassesLog>,
    /// The log's bytes, for its ground truth (generated logs).
    log_bytes: Option<&'a [u8]>,
    read_ms: f64,
}

impl Demo {
    /// Load a dropped file: an MCAP log or a ROS 1 bag (robot side, with or without the
    /// wearer's) or an organized PCD, by its first bytes. The old input stays loaded when the new
    /// one fails. (A rosbag2 `.db3` needs sqlite, which the page does not build: convert it, or
    /// run `gazepick` on it.)
    pub fn load(&mut self, bytes: &[u8], name: &str) -> Result<&Summary> {
        use gazepick_core::io::messages::Container;
        match Container::sniff(bytes) {
            Some(Container::Mcap | Container::Bag) => return self.load_log(bytes, name),
            Some(Container::Db3) => {
                return Err(Error::Run {
                    input: name.to_string(),
                    message: "a rosbag2 .db3 (sqlite3) is read by the gazepick CLI, not the page: `gazepick run` it, or record to MCAP (rosbag2's default since Jazzy)".into(),
                })
            }
            None => {}
        }
        let head = String::from_utf8_lossy(&bytes[..bytes.len().min(512)]);
        if head.lines().any(|l| l.starts_with("# .PCD") || l.starts_with("VERSION") || l.starts_with("FIELDS")) {
            return self.load_pcd(bytes, name);
        }
        let shown: String = bytes.iter().take(8).map(|b| format!("{b:02x} ")).collect();
        Err(Error::Run {
            input: name.to_string(),
            message: format!(
                "neither a log (it starts with {shown}; an MCAP log starts with 89 4d 43 41 50 30 0d 0a, a ROS 1 bag with \"#ROSBAG V2.0\") nor a PCD (no `# .PCD`, `VERSION` or `FIELDS` line); a Pupil Labs recording goes in as its files together"
            ),
        })
    }

    /// Load an MCAP log or a ROS 1 bag (robot depth + colour; glasses frames + gaze when it has
    /// them).
    pub fn load_log(&mut self, bytes: &[u8], name: &str) -> Result<&Summary> {
        let clock = &self.clock;
        let t0 = clock();
        let ctx = |what: &str| {
            let what = format!("{name}: {what}");
            move |e: Error| Error::Context { what, inner: Box::new(e) }
        };
        // The page estimates the first robot frame (one robot view per log), or, when the robot
        // camera moved, fuses the newest [`PAGE_VIEWS`] frames [`PAGE_VIEW_PERIOD_S`] apart: the
        // log streams past the others.
        let mut period = RobotPeriod::new(PAGE_VIEW_PERIOD_S);
        let (mut first, mut kept) = (None, std::collections::VecDeque::new());
        let stream = stream_robot_frames(bytes, &self.options.log, &mut |s, _| period.keep(s), &mut |f| {
            if first.is_none() {
                first = Some(f.clone());
            }
            if kept.len() == PAGE_VIEWS {
                kept.pop_front();
            }
            kept.push_back(f);
            Ok(Flow::Go)
        })
        .map_err(ctx("reading the robot side"))?;
        let frames = if camera_moved(kept.make_contiguous()) { Vec::from(kept) } else { first.into_iter().collect() };
        let robot = stream.into_log(frames);
        // The glasses reader's own rule: an image topic with `glasses` in its name (or the named one).
        let has_glasses = self.options.glasses.image_topic.is_some()
            || robot.topics.iter().any(|t| t.topic.contains("glasses") && t.schema.contains("Image"));
        let glasses = if has_glasses {
            let g = read_glasses_log(bytes, &self.options.glasses).map_err(ctx("reading the glasses side"))?;
            if g.frames.is_empty() {
                return Err(Error::Run { input: name.into(), message: "no glasses scene frame in the log".into() });
            }
            Some(g)
        } else {
            None
        };
        let t1 = clock();
        let input = if glasses.is_some() { Input::Log } else { Input::RobotLog };
        let incoming = Incoming {
            name,
            input,
            frames: &robot.frames,
            tf: robot.tf,
            base_frame: robot.base_frame,
            glasses,
            log_bytes: Some(bytes),
            read_ms: t1 - t0,
        };
        self.install(incoming)
    }

    /// Load an organized PCD (robot side only; see [`RobotFrame::from_organized_cloud`]).
    pub fn load_pcd(&mut self, bytes: &[u8], name: &str) -> Result<&Summary> {
        let t0 = (self.clock)();
        let cloud = gazepick_core::io::pcd::read_pcd(bytes)
            .map_err(|e| Error::Context { what: format!("{name}: reading the PCD"), inner: Box::new(e) })?;
        let frame = RobotFrame::from_organized_cloud(&cloud, name)?;
        let t1 = (self.clock)();
        self.install(Incoming {
            name,
            input: Input::Cloud,
            frames: std::slice::from_ref(&frame),
            tf: TfBuffer::default(),
            base_frame: self.options.log.base_frame.clone(),
            glasses: None,
            log_bytes: None,
            read_ms: t1 - t0,
        })
    }

    /// Load a robot frame generated in the page ([`crate::generated`]): estimated, cropped and
    /// embedded as the same frame read from a log would be.
    /// With `glasses`, the wearer's view of it ([`crate::generated::glasses_log`]): the pointer
    /// on it is the gaze, as on a log's.
    pub fn load_generated(&mut self, frame: RobotFrame, glasses: Option<GlassesLog>, name: &str) -> Result<&Summary> {
        let base_frame = self.options.log.base_frame.clone();
        let (frames, tf) = (std::slice::from_ref(&frame), TfBuffer::default());
        self.install(Incoming {
            name,
            input: Input::Generated,
            frames,
            tf,
            base_frame,
            glasses,
            log_bytes: None,
            read_ms: 0.0,
        })
    }

    /// Estimate the robot side, crop, embed and replay; keep the old input on any error.
    fn install(&mut self, incoming: Incoming<'_>) -> Result<&Summary> {
        let Incoming { name, input, frames, tf, base_frame, glasses, log_bytes, read_ms } = incoming;
        let clock = &self.clock;
        let t1 = clock();
        let mut opts = self.options.clone();
        opts.log.base_frame = base_frame.clone();
        // Several frames only when the camera moved: all of them estimated and fused.
        opts.views = frames.len().max(1);
        if frames.len() > 1 {
            opts.robot_period_s = 0.0;
        }
        let (mut estimates, mut images, warnings) = robot_estimates(frames, name, &opts, clock.as_ref())?;
        let (Some(estimate), Some(image)) = (estimates.pop(), images.pop()) else {
            return Err(Error::Run { input: name.into(), message: "no robot depth frame in the log".into() });
        };
        let refinement = estimates.first().filter(|_| estimate.views > 1).map(|first| {
            let truth =
                log_bytes.and_then(truth_centres).map(|(o, _)| o.into_iter().map(|(_, c)| c).collect::<Vec<_>>());
            refinement(first, &estimate, truth.as_deref())
        });
        let depth =
            frames.iter().find(|f| f.stamp_ns == estimate.stamp_ns).map(|f| f.depth.clone()).ok_or_else(|| {
                Error::Run { input: name.into(), message: "the estimate's depth frame is gone".into() }
            })?;
        let camera = estimate.camera.ok_or_else(|| Error::Run { input: name.into(), message: "no camera".into() })?;
        let crops = robot_crops(&image, &camera, &estimate.masks)?;
        let t2 = clock();
        let objects = object_views(&estimate, &camera);
        let (wearer, truth, trigger) = match glasses {
            Some(g) => {
                let truth = log_bytes.and_then(|b| read_truth(b, &estimate, &g));
                let frame = truth.as_ref().map_or(0, |t| t.frame);
                let image = g.frames[frame].decode(&g.image_topic)?;
                let trigger = DwellTrigger::new(g.camera, self.options.dwell)?;
                (Some(Wearer { log: g, frame, image }), truth, Some(trigger))
            }
            None => (None, None, None),
        };
        let background = estimate.background.clone();
        let summary = Summary {
            log: name.to_string(),
            input,
            robot_px: [image.width_px, image.height_px],
            estimate: estimate.clone(),
            objects,
            glasses_px: wearer.as_ref().map_or([0, 0], |w| [w.log.camera.width_px, w.log.camera.height_px]),
            glasses_frames: wearer.as_ref().map_or(0, |w| w.log.frames.len()),
            replay: empty_report(name),
            replay_pending: false,
            warnings,
            truth,
            refinement,
            timings_ms: LoadTimings { read_ms, estimate_ms: t2 - t1, ..LoadTimings::default() },
        };
        let old = self.loaded.replace(Loaded {
            name: name.to_string(),
            estimate,
            image,
            depth,
            crops,
            views: [None, None],
            background,
            wearer,
            tf,
            base_frame,
            summary,
        });
        let rest = (|| -> Result<[f64; 2]> {
            if self.defer_replay {
                if let Some(l) = self.loaded.as_mut() {
                    l.summary.replay_pending = true;
                }
                return Ok([0.0, 0.0]);
            }
            // The robot view is embedded now only when a wearer can gaze at it.
            let has_wearer = self.loaded.as_ref().is_some_and(|l| l.wearer.is_some());
            let embed_ms = if has_wearer { self.ensure_view(self.which)? } else { 0.0 };
            let t = (self.clock)();
            let report = self.replay()?;
            let replay_ms = (self.clock)() - t;
            if let Some(l) = self.loaded.as_mut() {
                l.summary.replay = report;
            }
            Ok([embed_ms, replay_ms])
        })();
        match rest {
            Ok([e, r]) => {
                self.trigger = trigger;
                let l = self.loaded.as_mut().ok_or_else(no_log)?;
                l.summary.timings_ms.embed_ms = e;
                l.summary.timings_ms.replay_ms = r;
                Ok(&l.summary)
            }
            Err(e) => {
                self.loaded = old;
                Err(e)
            }
        }
    }
}
