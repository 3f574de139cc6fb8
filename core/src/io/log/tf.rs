//! The transform buffer: `/tf` and `/tf_static` looked up at a stamp, interpolated.

use std::collections::BTreeMap;

use glam::{DAffine3, DQuat};

/// A transform buffer: static transforms (timeless) and stamped ones per child frame, looked up
/// at a time stamp with linear / spherical interpolation between the neighbouring samples.
#[derive(Debug, Clone, Default)]
pub struct TfBuffer {
    statics: BTreeMap<String, (String, DAffine3)>,
    dynamic: BTreeMap<String, Vec<(i64, String, DAffine3)>>,
    rejected: Vec<String>,
    rejected_count: usize,
}

/// How far outside its samples a dynamic transform is still used, ns (beyond: no transform).
pub const TF_EXTRAPOLATION_NS: i64 = 500_000_000;
/// The widest gap between two samples of a dynamic transform that is interpolated, ns: across a
/// wider one (a head that moved while its TF was lost) a stamp has no transform unless it lies
/// within [`TF_EXTRAPOLATION_NS`] of one side.
pub const TF_MAX_GAP_NS: i64 = 500_000_000;

impl TfBuffer {
    /// Add `parent_from_child` (static: valid at all times).
    pub fn insert(&mut self, parent: &str, child: &str, stamp_ns: i64, parent_from_child: DAffine3, is_static: bool) {
        if is_static {
            self.statics.insert(child.to_string(), (parent.to_string(), parent_from_child));
        } else {
            let v = self.dynamic.entry(child.to_string()).or_default();
            let at = v.partition_point(|s| s.0 <= stamp_ns);
            v.insert(at, (stamp_ns, parent.to_string(), parent_from_child));
        }
    }

    /// Whether a lookup of `child` at `stamp_ns` interpolates (a stamped transform at or after
    /// it has arrived) or needs none (static, or no stamped transform of `child` yet): what a
    /// live reader waits for before using a sample stamped then (tf2's message filter).
    /// Every stamped edge on the way from `child` to its tree's root is checked.
    pub fn covers(&self, child: &str, stamp_ns: i64) -> bool {
        let mut frame = child.to_string();
        // A tree deeper than this is a loop.
        for _ in 0..64 {
            let parent = match (self.statics.get(&frame), self.dynamic.get(&frame).and_then(|v| v.last())) {
                (Some((p, _)), _) => p.clone(),
                (None, Some(last)) if last.0 < stamp_ns => return false,
                (None, Some(last)) => last.1.clone(),
                (None, None) => return true,
            };
            frame = parent;
        }
        true
    }

    /// Drop the stamped transforms before `stamp_ns`, keeping on each edge the latest one before
    /// it (what a lookup at `stamp_ns` interpolates from); static ones stay.
    pub fn drop_before(&mut self, stamp_ns: i64) {
        for v in self.dynamic.values_mut() {
            let before = v.partition_point(|s| s.0 < stamp_ns);
            if before > 1 {
                v.drain(..before - 1);
            }
        }
    }

    fn hop(&self, child: &str, stamp_ns: i64) -> Option<(String, DAffine3)> {
        if let Some((p, t)) = self.statics.get(child) {
            return Some((p.clone(), *t));
        }
        let v = self.dynamic.get(child)?;
        let i = v.partition_point(|s| s.0 <= stamp_ns);
        match (i.checked_sub(1).and_then(|j| v.get(j)), v.get(i)) {
            (Some(a), Some(b)) if a.1 == b.1 && b.0 > a.0 && b.0 - a.0 <= TF_MAX_GAP_NS => {
                let s = (stamp_ns - a.0) as f64 / (b.0 - a.0) as f64;
                let (qa, qb) = (DQuat::from_mat3(&a.2.matrix3), DQuat::from_mat3(&b.2.matrix3));
                let t = a.2.translation.lerp(b.2.translation, s);
                Some((a.1.clone(), DAffine3::from_rotation_translation(qa.slerp(qb, s).normalize(), t)))
            }
            (Some(a), b)
                if stamp_ns - a.0 <= TF_EXTRAPOLATION_NS && b.is_none_or(|b| b.0 - stamp_ns >= stamp_ns - a.0) =>
            {
                Some((a.1.clone(), a.2))
            }
            (_, Some(b)) if b.0 - stamp_ns <= TF_EXTRAPOLATION_NS => Some((b.1.clone(), b.2)),
            _ => None,
        }
    }

    /// Add the transforms of a `tf2_msgs/TFMessage` as a log's reader does (rotation as a
    /// quaternion; transforms that are not rigid are left out and listed in [`TfBuffer::rejected`]).
    pub fn insert_message(&mut self, msg: &crate::io::ros2::TfMessage, is_static: bool) {
        for t in &msg.transforms {
            let stamp = t.header.stamp.to_ns();
            match affine(t.translation, t.rotation) {
                Ok(a) => self.insert(&t.header.frame_id, &t.child_frame_id, stamp, a, is_static),
                Err(why) => self.reject(&t.header.frame_id, &t.child_frame_id, stamp, &why),
            }
        }
    }

    /// Note a transform that was left out (not rigid), for the warnings.
    pub fn reject(&mut self, parent: &str, child: &str, stamp_ns: i64, why: &str) {
        // The first few are enough to name the cause; a log can repeat one at 100 Hz.
        if self.rejected.len() < 8 {
            self.rejected.push(format!("the transform {parent} -> {child} at {stamp_ns} ns was left out: {why}"));
        }
        self.rejected_count += 1;
    }

    /// The transforms left out (the first few) and how many there were.
    pub fn rejected(&self) -> (&[String], usize) {
        (&self.rejected, self.rejected_count)
    }

    /// `target_from_frame` at `stamp_ns`, walking up from `frame` to `target` (at most 32 hops).
    pub fn lookup(&self, target: &str, frame: &str, stamp_ns: i64) -> Option<DAffine3> {
        let mut t = DAffine3::IDENTITY;
        let mut f = frame.to_string();
        for _ in 0..32 {
            if f == target {
                return Some(t);
            }
            let (parent, a) = self.hop(&f, stamp_ns)?;
            t = a * t;
            f = parent;
        }
        None
    }

    /// The roots of the TF tree: frames that are some transform's parent and no transform's
    /// child, sorted.
    pub fn roots(&self) -> Vec<String> {
        let children: std::collections::BTreeSet<&str> =
            self.statics.keys().chain(self.dynamic.keys()).map(String::as_str).collect();
        let mut roots: Vec<String> = (self.statics.values().map(|(p, _)| p.as_str()))
            .chain(self.dynamic.values().flat_map(|v| v.iter().map(|s| s.1.as_str())))
            .filter(|p| !children.contains(p))
            .map(String::from)
            .collect();
        roots.sort();
        roots.dedup();
        roots
    }

    /// The robot frame results go in when `wanted` is asked for: `wanted` when TF knows it; else
    /// `base_footprint` when TF knows it (robots whose tree starts there); else the tree's root
    /// when it has exactly one; else `wanted` (then no frame reaches it, and results stay in the
    /// camera frame with a warning).
    pub fn base_frame(&self, wanted: &str) -> String {
        let known = self.frames();
        let knows = |f: &str| known.iter().any(|k| k == f);
        if knows(wanted) {
            return wanted.to_string();
        }
        if knows("base_footprint") {
            return "base_footprint".into();
        }
        match self.roots().as_slice() {
            [only] => only.clone(),
            _ => wanted.to_string(),
        }
    }

    /// Every frame the buffer knows, sorted.
    pub fn frames(&self) -> Vec<String> {
        let mut f: Vec<String> = self
            .statics
            .iter()
            .flat_map(|(c, (p, _))| [c.clone(), p.clone()])
            .chain(
                self.dynamic.iter().flat_map(|(c, v)| std::iter::once(c.clone()).chain(v.iter().map(|s| s.1.clone()))),
            )
            .collect();
        f.sort();
        f.dedup();
        f
    }
}

pub(super) fn affine(translation: [f64; 3], rotation_xyzw: [f64; 4]) -> std::result::Result<DAffine3, String> {
    crate::base::linalg::rigid_from_parts(translation, rotation_xyzw)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn covers_waits_for_the_stamped_edges_on_the_way_to_the_root() {
        let mut tf = TfBuffer::default();
        tf.insert("base", "head", 100, DAffine3::IDENTITY, false);
        tf.insert("head", "camera", 0, DAffine3::IDENTITY, true);
        assert!(tf.covers("camera", 100) && tf.covers("head", 50));
        assert!(!tf.covers("camera", 101), "the head's pose after 100 has not arrived");
        assert!(tf.covers("elsewhere", 1_000), "no transform of it: nothing to wait for");
        tf.insert("base", "head", 200, DAffine3::IDENTITY, false);
        assert!(tf.covers("camera", 150));
    }

    #[test]
    fn a_wide_gap_is_not_interpolated_across() {
        let at = |x: f64| DAffine3::from_translation(glam::DVec3::new(x, 0.0, 0.0));
        let s = 1_000_000_000;
        let mut tf = TfBuffer::default();
        tf.insert("base", "head", 0, at(0.0), false);
        tf.insert("base", "head", s / 10, at(1.0), false);
        tf.insert("base", "head", 3 * s, at(3.0), false);
        let x = |t: i64| tf.lookup("base", "head", t).map(|a| a.translation.x);
        assert_eq!(x(s / 20), Some(0.5), "samples 0.1 s apart: interpolated");
        // 2.9 s between the samples: held within 0.5 s of the nearer one, else none.
        assert_eq!(x(s / 10 + s / 5), Some(1.0));
        assert_eq!(x(3 * s - s / 5), Some(3.0));
        assert_eq!(x(3 * s / 2), None, "1.4 s from either sample");
    }
}
