//! Was each object found as one estimate? Read off the estimates' points against the scene's id
//! image (the robot cloud is organised: a point's index is its depth pixel), independently of the
//! centre match that scores shapes: an object is *one* when exactly one estimate holds it and that
//! estimate holds nothing else, *merged* when an estimate holding it holds another object too,
//! *split* when several estimates hold it, *missed* when none does. Counted per stack role
//! (`carried`, `carrying`, `alone`: on the table, carrying nothing).

use std::collections::BTreeMap;

use gazepick_core::robot::estimate::SceneEstimate;
use gazepick_sim::scene::Scene;
use serde::Serialize;

/// An estimate holds an object when at least this many of its points are the object's ...
pub const HOLD_MIN_POINTS: usize = 50;
/// ... and at least this share of the estimate's points.
pub const HOLD_MIN_SHARE: f64 = 0.2;

/// How an object came out of the robot's segmentation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Segment {
    /// Exactly one estimate holds it, and that estimate holds no other object.
    One,
    /// An estimate holding it holds another object too.
    Merged,
    /// Several estimates hold it (and none holds another object).
    Split,
    /// No estimate holds it.
    Missed,
}

/// An object's role in the stacks of its scene.
pub fn role(scene: &Scene, id: u32) -> &'static str {
    let objects = &scene.truth.objects;
    if objects.iter().any(|o| o.id == id && o.supported_by.is_some()) {
        "carried"
    } else if objects.iter().any(|o| o.supported_by == Some(id)) {
        "carrying"
    } else {
        "alone"
    }
}

/// [`Segment`] of every object of the scene, by instance id.
pub fn segments(scene: &Scene, est: &SceneEstimate) -> BTreeMap<u32, Segment> {
    let n = scene.truth.objects.len() as u32;
    // Per estimate: the objects it holds.
    let held: Vec<Vec<u32>> = est
        .objects
        .iter()
        .map(|e| {
            let mut count = vec![0usize; n as usize + 1];
            for &i in &e.indices {
                if let Some(&id) = scene.frame.ids.get(i as usize) {
                    if (1..=n).contains(&id) {
                        count[id as usize] += 1;
                    }
                }
            }
            let total = e.indices.len().max(1) as f64;
            (1..=n)
                .filter(|&id| {
                    count[id as usize] >= HOLD_MIN_POINTS && count[id as usize] as f64 >= HOLD_MIN_SHARE * total
                })
                .collect()
        })
        .collect();
    scene
        .truth
        .objects
        .iter()
        .map(|o| {
            let holders: Vec<&Vec<u32>> = held.iter().filter(|h| h.contains(&o.id)).collect();
            let segment = match holders.len() {
                0 => Segment::Missed,
                _ if holders.iter().any(|h| h.len() > 1) => Segment::Merged,
                1 => Segment::One,
                _ => Segment::Split,
            };
            (o.id, segment)
        })
        .collect()
}

/// Counts of one stack role.
#[derive(Debug, Clone, Default, Serialize)]
pub struct RoleStats {
    /// Objects in this role.
    pub objects: usize,
    /// Found as one estimate each.
    pub one: usize,
    /// Merged with another object.
    pub merged: usize,
    /// Split over several estimates.
    pub split: usize,
    /// Held by no estimate.
    pub missed: usize,
    /// Matched by centre (as the shape error counts them).
    pub found: usize,
    /// Mean shape error of those, m.
    pub shape_error_m: f64,
    #[serde(skip)]
    pub(crate) errors: Vec<f64>,
}

impl RoleStats {
    /// Add one object.
    pub fn add(&mut self, segment: Segment, shape_error_m: Option<f64>) {
        self.objects += 1;
        match segment {
            Segment::One => self.one += 1,
            Segment::Merged => self.merged += 1,
            Segment::Split => self.split += 1,
            Segment::Missed => self.missed += 1,
        }
        if let Some(e) = shape_error_m {
            self.found += 1;
            self.errors.push(e);
            self.shape_error_m = self.errors.iter().sum::<f64>() / self.errors.len() as f64;
        }
    }

    /// Share of the objects found as one each.
    pub fn one_share(&self) -> f64 {
        self.one as f64 / self.objects.max(1) as f64
    }
}
