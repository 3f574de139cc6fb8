//! Stacks: a cluster that holds one object standing on another is split at the support surface
//! between them, and each part is fitted on its own support (the table, or the top it stands on).
//!
//! The test is convexity. A convex object seen by the robot has nothing above a horizontal face
//! of its own; a jar on a box does: the box's top is a dense layer of points at one height (the
//! camera looks down on it), and the jar's points stand above that layer, inside the footprint of
//! what is below it, on a foot with walls (a carton's gable roof narrows from its body's top up)
//! and a footprint other than the walls under the layer (one object's walls go on through a
//! dense layer). Weak: two objects of different heights merged side by side into one cluster are
//! split at the shorter one's top (both parts wrong, as the merged fit was); an object wider than
//! the top it stands on hides that top and is not found; 2 of occlusion200's 800 single objects
//! are split, which is why splitting is off by default.

use glam::{DVec2, DVec3};

use crate::robot::hull::{convex_hull, polygon_area, within_convex};
use crate::robot::probes::{Occluder, ProbeRay};

/// Options of [`support_height`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StackOptions {
    /// Split stacked clusters at all (off by default: see the module's documentation).
    pub enabled: bool,
    /// Height bins of the face search, m.
    pub bin_m: f64,
    /// A face layer (two adjacent bins) holds at least this many points ...
    pub min_face_points: usize,
    /// ... and this many times the cluster's median layer.
    pub face_ratio: f64,
    /// Points of the upper part start this far above the face, m.
    pub min_above_m: f64,
    /// At least this many points above the face ...
    pub min_above_points: usize,
    /// ... of which this share stands inside the footprint of the points up to the face (their
    /// hull, grown by `inside_margin_m`).
    pub inside_share: f64,
    /// See `inside_share`, m.
    pub inside_margin_m: f64,
    /// The face shows this share of its points outside the footprint of the foot of what stands
    /// on it (the top around a jar; a convex object's own top has nothing on it).
    pub rim_share: f64,
    /// What stands on the face rises at least this far above it, m (a rounded top's dome above
    /// its own shoulder is 1-2 cm; the smallest catalog object is 7 cm tall).
    pub min_upper_height_m: f64,
    /// The support is at least this high above the table (the lowest catalog object is 7 cm), m.
    pub min_support_height_m: f64,
    /// Height of the foot band of what stands on the face, above `min_above_m`, m.
    pub foot_band_m: f64,
    /// The band above the foot covers at least this share of the foot's footprint area.
    pub wall_area_ratio: f64,
    /// The foot's footprint and the one just under the face overlap by at most this IoU (one
    /// object's walls go on through a dense layer with the same footprint).
    pub same_footprint_iou: f64,
    /// Most levels per cluster.
    pub max_levels: usize,
}

impl Default for StackOptions {
    fn default() -> Self {
        Self {
            enabled: false,
            bin_m: 0.004,
            min_face_points: 120,
            face_ratio: 1.5,
            min_above_m: 0.015,
            min_above_points: 150,
            inside_share: 0.6,
            inside_margin_m: 0.01,
            rim_share: 0.25,
            min_upper_height_m: 0.04,
            min_support_height_m: 0.03,
            foot_band_m: 0.015,
            wall_area_ratio: 0.75,
            same_footprint_iou: 0.65,
            max_levels: 3,
        }
    }
}

/// The intersection of two convex polygons (counter-clockwise), Sutherland-Hodgman.
fn clip_convex(subject: &[DVec2], clip: &[DVec2]) -> Vec<DVec2> {
    let mut out = subject.to_vec();
    let n = clip.len();
    for k in 0..n {
        if out.is_empty() {
            break;
        }
        let (a, b) = (clip[k], clip[(k + 1) % n]);
        let side = |p: DVec2| (b - a).perp_dot(p - a);
        let input = std::mem::take(&mut out);
        for i in 0..input.len() {
            let (p, q) = (input[i], input[(i + 1) % input.len()]);
            let (sp, sq) = (side(p), side(q));
            if sp >= 0.0 {
                out.push(p);
            }
            if (sp >= 0.0) != (sq >= 0.0) {
                out.push(p + (q - p) * (sp / (sp - sq)));
            }
        }
    }
    out
}

/// The height of the support surface inside one cluster (plane frame: `z` above the table), or
/// `None` when nothing in it stands on anything else.
pub fn support_height(points: &[DVec3], opts: &StackOptions) -> Option<f64> {
    if !opts.enabled || points.len() < opts.min_face_points + opts.min_above_points {
        return None;
    }
    let top = points.iter().map(|p| p.z).filter(|z| z.is_finite()).fold(0.0f64, f64::max);
    let bins = ((top / opts.bin_m).ceil() as usize + 1).min(4096);
    let mut count = vec![0usize; bins];
    for p in points.iter().filter(|p| p.z.is_finite() && p.z >= 0.0) {
        count[((p.z / opts.bin_m) as usize).min(bins - 1)] += 1;
    }
    let mut layers: Vec<usize> = count.windows(2).map(|w| w[0] + w[1]).filter(|&c| c > 0).collect();
    if layers.is_empty() {
        return None;
    }
    let mid = layers.len() / 2;
    let median = *layers.select_nth_unstable(mid).1;
    let floor = opts.min_face_points.max((opts.face_ratio * median as f64) as usize);
    // Candidate faces, densest first.
    let mut faces: Vec<(usize, usize)> =
        count.windows(2).enumerate().map(|(b, w)| (b, w[0] + w[1])).filter(|&(_, c)| c >= floor).collect();
    faces.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    for (b, _) in faces {
        let (lo, hi) = (b as f64 * opts.bin_m, (b + 2) as f64 * opts.bin_m);
        let face: Vec<DVec2> = points.iter().filter(|p| p.z >= lo && p.z < hi).map(|p| p.truncate()).collect();
        let mut zs: Vec<f64> = points.iter().filter(|p| p.z >= lo && p.z < hi).map(|p| p.z).collect();
        let mid = zs.len() / 2;
        let h = *zs.select_nth_unstable_by(mid, f64::total_cmp).1;
        let above: Vec<DVec2> = points.iter().filter(|p| p.z > h + opts.min_above_m).map(|p| p.truncate()).collect();
        if above.len() < opts.min_above_points || top - h < opts.min_upper_height_m || h < opts.min_support_height_m {
            continue;
        }
        // Inside the footprint of what is below: the face alone is only the part of the top
        // in front of what stands on it.
        let below: Vec<DVec2> = points.iter().filter(|p| p.z < hi).map(|p| p.truncate()).collect();
        let below_hull = convex_hull(&below);
        let within = above.iter().filter(|&&p| within_convex(&below_hull, p, opts.inside_margin_m)).count();
        if (within as f64) < opts.inside_share * above.len() as f64 {
            continue;
        }
        // The foot of what stands on it: its lowest band.
        let foot: Vec<DVec2> = points
            .iter()
            .filter(|p| p.z > h + opts.min_above_m && p.z <= h + opts.min_above_m + opts.foot_band_m)
            .map(|p| p.truncate())
            .collect();
        let foot_hull = convex_hull(if foot.len() >= 30 { &foot } else { &above });
        // What stands on it has walls: the band above its foot is about as wide as the foot. A
        // roof narrows by its slope (the real carton's gable: 0.24-0.41).
        let lo2 = h + opts.min_above_m + opts.foot_band_m;
        let band: Vec<DVec2> =
            points.iter().filter(|p| p.z > lo2 && p.z <= lo2 + opts.foot_band_m).map(|p| p.truncate()).collect();
        let (a_foot, a_band) = (polygon_area(&foot_hull), polygon_area(&convex_hull(&band)));
        if foot.len() >= 30 && band.len() >= 30 && a_band < opts.wall_area_ratio * a_foot {
            continue;
        }
        // ... and it is not the same footprint as the walls under the face (one object's walls
        // go on up with the same footprint).
        let under: Vec<DVec2> = points
            .iter()
            .filter(|p| p.z >= h - 2.0 * opts.foot_band_m && p.z < h - 0.5 * opts.foot_band_m)
            .map(|p| p.truncate())
            .collect();
        if under.len() >= 30 {
            let under_hull = convex_hull(&under);
            let common = polygon_area(&clip_convex(&foot_hull, &under_hull));
            let union = a_foot + polygon_area(&under_hull) - common;
            if union > 0.0 && common / union > opts.same_footprint_iou {
                continue;
            }
        }
        // The rim: the face around that foot (a convex object's own top has nothing on it).
        let rim = face.iter().filter(|&&p| !within_convex(&foot_hull, p, 0.0)).count();
        if (rim as f64) < opts.rim_share * face.len() as f64 {
            continue;
        }
        return Some(h);
    }
    None
}

/// One part of a cluster: its points (indices into the cluster's) and the height it stands on
/// (0: the table), plus the part below it in the same list.
#[derive(Debug, Clone, PartialEq)]
pub struct Part {
    /// Indices into the cluster's points.
    pub members: Vec<usize>,
    /// Height of its support above the table, m.
    pub base_m: f64,
    /// The part it stands on (index in the returned list).
    pub below: Option<usize>,
}

/// A cluster's points (plane frame) split into parts standing on each other, bottom first; one
/// part on the table when nothing is stacked.
pub fn split_cluster(points: &[DVec3], opts: &StackOptions) -> Vec<Part> {
    let mut parts = vec![Part { members: (0..points.len()).collect(), base_m: 0.0, below: None }];
    while parts.len() < opts.max_levels.max(1) {
        let Some(last) = parts.last() else { break };
        let base = last.base_m;
        let local: Vec<DVec3> = last.members.iter().map(|&i| points[i] - DVec3::Z * base).collect();
        let Some(h) = support_height(&local, opts) else { break };
        let split_m = h + 0.5 * opts.min_above_m;
        let (upper, lower): (Vec<usize>, Vec<usize>) =
            last.members.iter().partition(|&&i| points[i].z - base > split_m);
        let below = parts.len() - 1;
        if let Some(last) = parts.last_mut() {
            last.members = lower;
        }
        parts.push(Part { members: upper, base_m: base + h, below: Some(below) });
    }
    parts
}

/// The scene's rays and occluders as seen from a part standing `base_m` above the table: the
/// plane frame moved up by `base_m`, so that the part's fit stands on its support as every fit
/// stands on the table.
pub fn lifted(rays: &[ProbeRay], occluders: &[Occluder], base_m: f64) -> (Vec<ProbeRay>, Vec<Occluder>) {
    let d = DVec3::Z * base_m;
    (
        rays.iter().map(|r| ProbeRay { t: r.t - d, ..*r }).collect(),
        occluders.iter().map(|o| Occluder { top_m: o.top_m - base_m, ..*o }).collect(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::rng::SplitMix64;

    /// Points on the visible surface of an upright box (its top and the two walls facing -x, -y),
    /// standing at height `base`.
    fn box_points(rng: &mut SplitMix64, c: DVec2, half: DVec2, base: f64, height: f64, n: usize) -> Vec<DVec3> {
        (0..n)
            .map(|k| {
                let (u, v) = (rng.uniform(-1.0, 1.0), rng.uniform(0.0, 1.0));
                match k % 3 {
                    0 => DVec3::new(c.x + u * half.x, c.y + rng.uniform(-1.0, 1.0) * half.y, base + height),
                    1 => DVec3::new(c.x - half.x, c.y + u * half.y, base + v * height),
                    _ => DVec3::new(c.x + u * half.x, c.y - half.y, base + v * height),
                }
            })
            .collect()
    }

    #[test]
    fn convex_clipping_is_the_intersection() {
        let square = |c: DVec2, r: f64| {
            vec![c + DVec2::new(-r, -r), c + DVec2::new(r, -r), c + DVec2::new(r, r), c + DVec2::new(-r, r)]
        };
        let a = square(DVec2::ZERO, 1.0);
        assert!((polygon_area(&clip_convex(&a, &square(DVec2::new(1.0, 1.0), 1.0))) - 1.0).abs() < 1e-12);
        assert!((polygon_area(&clip_convex(&a, &a)) - 4.0).abs() < 1e-12);
        assert!(polygon_area(&clip_convex(&a, &square(DVec2::new(5.0, 0.0), 1.0))).abs() < 1e-12);
    }

    #[test]
    fn a_jar_on_a_box_splits_at_the_box_top_and_a_box_alone_does_not() {
        let mut rng = SplitMix64::new(1);
        let opts = StackOptions { enabled: true, ..StackOptions::default() };
        let lower = box_points(&mut rng, DVec2::ZERO, DVec2::new(0.05, 0.045), 0.0, 0.12, 3000);
        assert_eq!(support_height(&lower, &opts), None);
        assert_eq!(split_cluster(&lower, &opts).len(), 1);
        let upper = box_points(&mut rng, DVec2::new(0.01, 0.0), DVec2::new(0.03, 0.03), 0.12, 0.11, 1500);
        let both: Vec<DVec3> = lower.iter().chain(&upper).copied().collect();
        let h = support_height(&both, &opts).expect("a stack");
        assert!((h - 0.12).abs() < 0.005, "{h}");
        let parts = split_cluster(&both, &opts);
        assert_eq!(parts.len(), 2);
        assert_eq!(parts[1].below, Some(0));
        // Each part is its own points, but for the upper one's lowest walls (the split is
        // `min_above_m / 2` over the top): under 5 % of its points.
        let n = lower.len();
        let wrong =
            parts[0].members.iter().filter(|&&i| i >= n).count() + parts[1].members.iter().filter(|&&i| i < n).count();
        assert!(wrong * 20 < upper.len(), "{wrong} points in the wrong part");
        // A gable roof of 5 cm on the box (the real carton's top): it narrows from the face up.
        let roof: Vec<DVec3> = (0..2000)
            .map(|k| {
                let t = rng.uniform(0.0, 1.0);
                let side = if k % 2 == 0 { 1.0 } else { -1.0 };
                DVec3::new(side * 0.05 * (1.0 - t), rng.uniform(-0.045, 0.045), 0.12 + 0.05 * t)
            })
            .collect();
        let both: Vec<DVec3> = lower.iter().chain(&roof).copied().collect();
        assert_eq!(support_height(&both, &opts), None, "a roof is not a stack");
        // A dome of 2 cm over a shoulder (a bottle's rounded top) is not something standing on it.
        let dome = box_points(&mut rng, DVec2::ZERO, DVec2::new(0.02, 0.02), 0.12, 0.02, 600);
        let both: Vec<DVec3> = lower.iter().chain(&dome).copied().collect();
        assert_eq!(support_height(&both, &opts), None);
    }
}
