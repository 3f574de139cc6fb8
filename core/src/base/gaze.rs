//! Gaze data as the core sees it, whatever the source (Pupil Cloud export, Neon native, MCAP).
//!
//! Gaze points are in scene-camera pixels (distorted image, `u` right, `v` down, pixel centres
//! at integers), time stamps in ns on the glasses' clock (UTC in practice).

use crate::{Error, Result};

/// One gaze sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GazeSample {
    /// Time stamp, ns.
    pub stamp_ns: i64,
    /// Gaze point, scene-camera pixels (NaN where the tracker gave none).
    pub x_px: f32,
    /// See `x_px`.
    pub y_px: f32,
    /// The glasses were on the head.
    pub worn: bool,
}

/// A fixation: a stretch of samples on one spot.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fixation {
    /// Id (1-based in Pupil Labs' exports).
    pub id: u32,
    /// Start, ns.
    pub start_ns: i64,
    /// End, ns.
    pub end_ns: i64,
    /// Mean gaze point, scene-camera pixels.
    pub x_px: f32,
    /// See `x_px`.
    pub y_px: f32,
}

/// A blink.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Blink {
    /// Id (1-based in Pupil Labs' exports).
    pub id: u32,
    /// Start, ns.
    pub start_ns: i64,
    /// End, ns.
    pub end_ns: i64,
}

/// A glasses recording: gaze, scene-frame stamps, events and the scene camera.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GazeRecording {
    /// Gaze samples in time order.
    pub gaze: Vec<GazeSample>,
    /// Scene video frame stamps, ns.
    pub world_stamps_ns: Vec<i64>,
    /// Fixations (as the source computed them), in time order.
    pub fixations: Vec<Fixation>,
    /// Blinks, in time order.
    pub blinks: Vec<Blink>,
    /// The scene camera, where the source has one.
    pub camera: Option<crate::base::camera::CameraModel>,
}

impl GazeRecording {
    /// The recording on another clock: every stamp plus `offset_ns` (robot time = glasses time +
    /// offset). Both Pupil devices and ROS stamp in UTC ns, so the offset is usually 0 or the
    /// measured clock difference of the two machines. Saturates instead of overflowing.
    pub fn shifted(&self, offset_ns: i64) -> Self {
        let s = |t: i64| t.saturating_add(offset_ns);
        Self {
            gaze: self.gaze.iter().map(|g| GazeSample { stamp_ns: s(g.stamp_ns), ..*g }).collect(),
            world_stamps_ns: self.world_stamps_ns.iter().map(|&t| s(t)).collect(),
            fixations: self
                .fixations
                .iter()
                .map(|f| Fixation { start_ns: s(f.start_ns), end_ns: s(f.end_ns), ..*f })
                .collect(),
            blinks: self.blinks.iter().map(|b| Blink { start_ns: s(b.start_ns), end_ns: s(b.end_ns), ..*b }).collect(),
            camera: self.camera,
        }
    }
}

/// Longest fixation a recording may claim: a minute (real ones last 0.1 to a few seconds; a
/// reader that finds longer has misread its stamps).
pub const MAX_FIXATION_NS: i64 = 60_000_000_000;

/// Fixations of a recording (`file`, for messages) that can be real: each ends after it starts
/// and lasts at most [`MAX_FIXATION_NS`].
pub fn check_fixations(fixations: &[Fixation], file: &str) -> Result<()> {
    for f in fixations {
        let span = i128::from(f.end_ns) - i128::from(f.start_ns);
        if span < 0 || span > i128::from(MAX_FIXATION_NS) {
            return Err(Error::Table {
                file: file.to_string(),
                line: 0,
                column: "start/end timestamp [ns]".into(),
                message: format!(
                    "fixation {} from {} to {} ns {}: stamps no recording has",
                    f.id,
                    f.start_ns,
                    f.end_ns,
                    if span < 0 {
                        "ends before it starts".to_string()
                    } else {
                        format!("lasts {:.0} s", span as f64 * 1e-9)
                    }
                ),
            });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixations_that_cannot_be_real_are_refused() {
        let f = |start_ns, end_ns| Fixation { id: 7, start_ns, end_ns, x_px: 0.0, y_px: 0.0 };
        assert!(check_fixations(&[f(0, 300_000_000), f(1, 1)], "f.csv").is_ok());
        for bad in [f(1 << 62, -(1 << 62)), f(-(1 << 62), 1 << 62), f(0, MAX_FIXATION_NS + 1)] {
            let e = check_fixations(&[bad], "f.csv").expect_err("not real").to_string();
            assert!(e.contains("f.csv") && e.contains("fixation 7"), "{e}");
        }
    }
}
