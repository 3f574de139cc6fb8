//! Work done on a fixation's frames while its dwell runs, kept for the trigger that may come.
//!
//! A trigger is answered from its fixation's last frames (the glasses crops) and one earlier
//! frame (localising the glasses): both are known before the dwell completes. A pipeline embeds
//! them as they arrive ([`crate::pipeline::FramePrep`]) and the session keeps the results here;
//! the trigger then only matches. An entry is used only when it is what the trigger would
//! compute itself: the same frame, the same crop box, the same table colour model (the robot
//! estimate it came from). So answers do not depend on whether the work was done ahead.

use std::collections::VecDeque;

use serde::Serialize;

use crate::base::image::BoxPx;
use crate::glasses::localize::FrameBlobs;
use crate::matching::embed::Embedding;

/// How many crop embeddings are kept: a trigger's frames (3 by default) and the next fixation's.
const MAX_CROPS: usize = 12;

/// What a prepared result was computed from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Key {
    /// The scene frame's stamp, ns.
    pub stamp_ns: i64,
    /// The crop's box in it (`None`: the whole frame's blobs).
    pub box_px: Option<[u32; 4]>,
    /// The robot estimate whose table colour model was used (`None`: none).
    pub background_ns: Option<i64>,
}

impl Key {
    pub fn crop(stamp_ns: i64, box_px: BoxPx, background_ns: Option<i64>) -> Self {
        Self { stamp_ns, box_px: Some(box_px.to_array()), background_ns }
    }

    pub fn blobs(stamp_ns: i64, background_ns: Option<i64>) -> Self {
        Self { stamp_ns, box_px: None, background_ns }
    }
}

/// The prepared crop embeddings and the latest frame's blobs.
#[derive(Debug, Default)]
pub(super) struct Prepared {
    crops: VecDeque<(Key, Embedding)>,
    blobs: Option<(Key, FrameBlobs)>,
}

impl Prepared {
    pub fn crop(&self, key: &Key) -> Option<&Embedding> {
        self.crops.iter().find(|(k, _)| k == key).map(|(_, e)| e)
    }

    pub fn add_crop(&mut self, key: Key, embedding: Embedding) {
        if self.crop(&key).is_none() {
            if self.crops.len() == MAX_CROPS {
                self.crops.pop_front();
            }
            self.crops.push_back((key, embedding));
        }
    }

    pub fn blobs(&self, key: &Key) -> Option<&FrameBlobs> {
        self.blobs.as_ref().filter(|(k, _)| k == key).map(|(_, b)| b)
    }

    pub fn set_blobs(&mut self, key: Key, blobs: FrameBlobs) {
        self.blobs = Some((key, blobs));
    }
}

/// What an answer took from the work done ahead ([`crate::session::Session::prepare_crops`],
/// [`crate::session::Session::prepare_blobs`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Reused {
    /// Glasses crops whose embedding was ready.
    pub crops: usize,
    /// Whether the localisation frame's blobs were ready.
    pub blobs: bool,
}
