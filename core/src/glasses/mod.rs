//! The glasses layer: gaze to a trigger and the crops around it, and where the glasses are (may
//! import `base`, `io`, `robot`, `matching`).
//!
//! | module | step |
//! | --- | --- |
//! | [`fixations`] | the I-VT fixation detector and its agreement with a reference |
//! | [`gaze_stats`] | a recording's fixation durations, saccades, in-fixation noise, blink rate; the KS statistic (real against simulated wearers) |
//! | [`trigger`] | the intent trigger: dwell on an online fixation |
//! | [`snap`] | moving a gaze on the table onto the object beside it |
//! | [`crop`] | a trigger's frames, the gaze in each, the square crops around it |
//! | [`frames`] | a trigger's crops from any source of scene frames (a log, a renderer) |
//! | [`calibration`] | the wearer's gaze offset learned from sure picks over a session (implicit calibration) |
//! | [`localize`] | the glasses' pose from the objects they see and gravity; the gaze's distance to each object (ours) |

pub mod calibration;
pub mod crop;
pub mod fixations;
pub mod frames;
pub mod gaze_stats;
pub mod localize;
pub mod snap;
pub mod trigger;
