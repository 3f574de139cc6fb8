//! A glasses recording dropped on its own (no robot side): the gaze trace, the core's triggers
//! on it, and how the core's fixations agree with the device's.

use gazepick_core::base::gaze::GazeSample;
use gazepick_core::glasses::trigger::{DwellTrigger, IntentTrigger, TriggerEvent};
use gazepick_core::{Error, Result};
use serde::Serialize;

/// A glasses recording on its own (no robot side), as the page shows it: the gaze trace, the
/// core's triggers on it, and how the core's fixations agree with the device's.
#[derive(Debug, Clone, Serialize)]
pub struct RecordingSummary {
    /// `neon-native` (the device's own files) or `pupil-cloud` (a Pupil Cloud CSV export).
    pub source: &'static str,
    /// Files read.
    pub files: Vec<String>,
    /// Gaze samples.
    pub samples: usize,
    /// First to last gaze sample, s.
    pub duration_s: f64,
    /// Share of samples with the glasses worn and a finite gaze point.
    pub valid_share: f64,
    /// The scene camera's size, px.
    pub camera_px: [u32; 2],
    /// What the core's dwell trigger fires on the recorded gaze (as in `gazepick run`).
    pub triggers: Vec<TriggerEvent>,
    /// The core's I-VT fixations against the device's (`None`: the recording has none).
    pub fixations: Option<gazepick_core::glasses::fixations::FixationAgreement>,
    /// The gaze trace for drawing: `[t s, x px, y px]`, at most [`TRACE_POINTS`] (evenly
    /// subsampled), invalid samples left out.
    pub trace: Vec<[f32; 3]>,
}

/// Most points of [`RecordingSummary::trace`].
pub const TRACE_POINTS: usize = 2000;

/// Read a glasses recording dropped as its files (`name -> bytes`): a Pupil Cloud export when
/// `gaze.csv` is among them, else Neon's native format; run the core's dwell trigger and fixation
/// detector on it. The scene camera comes from the recording (Neon's `calibration.bin`, the
/// export's `scene_camera.json`); without one there is nothing to measure angles with.
pub fn recording_summary(
    files: &std::collections::BTreeMap<String, &[u8]>,
    dwell: gazepick_core::glasses::trigger::DwellOptions,
) -> Result<RecordingSummary> {
    use gazepick_core::glasses::fixations::{detect_fixations, fixation_agreement, FixationOptions};
    use gazepick_core::io::pupil::CloudExport;
    let (source, rec, read) = if let Some(export) = CloudExport::from_files(|n| files.get(n).copied()) {
        let read = CloudExport::FILES.iter().filter(|n| files.contains_key(**n)).map(|n| n.to_string()).collect();
        ("pupil-cloud", gazepick_core::io::pupil::read_cloud_export(&export)?, read)
    } else {
        let native = gazepick_core::io::neon::read_native(files)?;
        ("neon-native", native.recording, native.files_read)
    };
    let camera = rec.camera.ok_or_else(|| Error::Run {
        input: source.to_string(),
        message: "no scene camera in the recording (Neon: calibration.bin; Pupil Cloud: scene_camera.json)".into(),
    })?;
    let mut trigger = DwellTrigger::new(camera, dwell)?;
    let triggers: Vec<TriggerEvent> = rec.gaze.iter().filter_map(|g| trigger.push(g)).collect();
    let fixations = (!rec.fixations.is_empty()).then(|| {
        fixation_agreement(&rec.fixations, &detect_fixations(&rec.gaze, &camera, &FixationOptions::default()))
    });
    let valid: Vec<&GazeSample> =
        rec.gaze.iter().filter(|g| g.worn && g.x_px.is_finite() && g.y_px.is_finite()).collect();
    let t0 = rec.gaze.first().map_or(0, |g| g.stamp_ns);
    let step = valid.len().div_ceil(TRACE_POINTS).max(1);
    let trace =
        valid.iter().step_by(step).map(|g| [((g.stamp_ns - t0) as f64 * 1e-9) as f32, g.x_px, g.y_px]).collect();
    Ok(RecordingSummary {
        source,
        files: read,
        samples: rec.gaze.len(),
        duration_s: rec.gaze.last().map_or(0.0, |g| (g.stamp_ns - t0) as f64 * 1e-9),
        valid_share: valid.len() as f64 / rec.gaze.len().max(1) as f64,
        camera_px: [camera.width_px, camera.height_px],
        triggers,
        fixations,
        trace,
    })
}
