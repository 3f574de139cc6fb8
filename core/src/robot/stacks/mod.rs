//! Stacks: a cluster that holds one object standing on another is split at the support surface
//! between them, and each part is fitted on its own support (the table, or the top it stands on).
//!
//! Two tests, both convexity. A convex object seen by the robot has nothing above a horizontal
//! face of its own; a jar on a box does: the box's top is a dense layer of points at one height
//! (the camera looks down on it), and the jar's points stand above that layer, inside the
//! footprint of what is below it, on a foot with walls (a carton's gable roof narrows from its
//! body's top up) and a footprint other than the walls under the layer (one object's walls go on
//! through a dense layer): [`support_height`]. A box wider than the carton it stands on hides
//! that top; then the cluster's slices reach further sideways above its foot than below, and the
//! rays to the table beyond pass under the overhang, where one object whose lower side is merely
//! hidden by something in front would have its own wall: [`overhang_height`]. The same holds for
//! a tin jutting out over its carton's front (the slices reach nearer the sensor above its foot),
//! and a jar on a carton seen from so low that its top's rim is too thin for the face test
//! narrows the slices at once on both sides between upright walls, which a convex object's
//! width cannot do.
//!
//! Weak: two objects of different heights merged side by side into one cluster are split at the
//! shorter one's top by the face test (both parts wrong, as the merged fit was); a carrier
//! mostly hidden by another object (a sliver under what it carries) is not split; 2-3 of
//! occlusion200's 800 single objects are split, which is why splitting is off by default.

use glam::{DVec2, DVec3};

use crate::robot::hull::{convex_hull, polygon_area, within_convex};
use crate::robot::probes::{Occluder, ProbeRay};

mod overhang;
#[cfg(test)]
mod tests;

pub use overhang::{overhang_height, Sight};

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
    /// An overhang: the slices above a height reach at least this much further sideways (across
    /// the view) or nearer the sensor than those below, m (a box on a narrower carton hides the
    /// top it stands on); a narrowing is inside them by this much on one side.
    pub overhang_m: f64,
    /// Height of the slices the overhang is measured on, m.
    pub slice_m: f64,
    /// The free space under an overhang: a probe there counts as seen when this many rays pass
    /// within `free_radius_m` of it and go on at least `free_beyond_m` past it.
    pub free_rays: usize,
    /// See `free_rays`, m.
    pub free_radius_m: f64,
    /// See `free_rays`, m.
    pub free_beyond_m: f64,
    /// At least this share of the probes under an overhang are seen empty (stacks on
    /// stacked.toml's tuning scenes: 0.3-1; one object partly hidden on occlusion200's: <= 0.13).
    pub free_share: f64,
    /// What carries an overhang is at least this wide across the view, m (a bottle's handle
    /// overhangs its body too: the real PCL tabletop's two small bottles, 41 and 52 mm; the
    /// narrowest carrier of stacked.toml shows 63 mm).
    pub min_carrier_width_m: f64,
    /// A narrower part on a wider one: inside by at least this much on each side and by
    /// `overhang_m` on one (two objects of different heights side by side are flush on the
    /// taller one's side), m, ...
    pub inward_side_m: f64,
    /// ... at least this wide across the view (a bottle's neck above its shoulder is not), m, ...
    pub min_carried_width_m: f64,
    /// ... both between upright walls: each slice's ends within this of the window's, m.
    pub upright_m: f64,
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
            overhang_m: 0.008,
            slice_m: 0.01,
            free_rays: 2,
            free_radius_m: 0.004,
            free_beyond_m: 0.015,
            free_share: 0.25,
            min_carrier_width_m: 0.055,
            inward_side_m: 0.003,
            min_carried_width_m: 0.045,
            upright_m: 0.004,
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
pub fn split_cluster(points: &[DVec3], sight: &Sight<'_>, opts: &StackOptions) -> Vec<Part> {
    let mut parts = vec![Part { members: (0..points.len()).collect(), base_m: 0.0, below: None }];
    while parts.len() < opts.max_levels.max(1) {
        let Some(last) = parts.last() else { break };
        let base = last.base_m;
        let local: Vec<DVec3> = last.members.iter().map(|&i| points[i] - DVec3::Z * base).collect();
        // A visible top with something on it; else a top hidden by a wider object on it.
        let (h, split_m) = match support_height(&local, opts) {
            Some(h) => (h, h + 0.5 * opts.min_above_m),
            None => {
                let Some(h) = overhang_height(&local, sight, base, opts) else { break };
                (h, h)
            }
        };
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

/// Where a part standing at `base_m` rests on the one below (plane frame): `copies` times each
/// point of a 3 x 3 grid, 8 mm apart, at `base_m` under the centre of its top (its points within
/// 1 cm of its highest; the camera looks down on a top whole). Empty without points.
pub fn contact_patch(points: &[DVec3], base_m: f64, copies: usize) -> Vec<DVec3> {
    let top = points.iter().map(|p| p.z).filter(|z| z.is_finite()).fold(f64::NEG_INFINITY, f64::max);
    let (sum, n) =
        points.iter().filter(|p| p.z >= top - 0.01).fold((DVec2::ZERO, 0usize), |(s, n), p| (s + p.truncate(), n + 1));
    if n == 0 {
        return Vec::new();
    }
    let c = sum / n as f64;
    let grid = (-1..=1).flat_map(|i| (-1..=1).map(move |j| c + DVec2::new(i as f64, j as f64) * 0.008));
    grid.flat_map(|q| std::iter::repeat_n(q.extend(base_m), copies)).collect()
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
