//! Free-space probes: points the camera saw through, which a fitted shape must not contain
//! (paper §4.2 improved; see [`crate::robot::fit`] for the cost that uses them).
//!
//! Plane frame throughout: `z` along the table normal, the table at `z = 0`, metres.

use glam::{DVec2, DVec3};

use crate::robot::hull::{convex_hull, polygon_area};

/// Options for generating free-space probes.
#[derive(Debug, Clone)]
pub struct ProbeOptions {
    /// Probes are placed inside the object's footprint box grown by this much, metres.
    pub ring_m: f64,
    /// Most rays to other points (those crossing the grown box below the object's top).
    pub max_table_rays: usize,
    /// Probes per table ray, spread over the part of the ray inside the grown box.
    pub per_ray: usize,
    /// Lowest probe height, metres (below it the table's own noise rules).
    pub min_height_m: f64,
    /// Top-rim probes: outside the hull of the top-face points grown by this much, metres, or by
    /// two point spacings of the top face when that is more (0 disables them).
    pub top_rim_m: f64,
    /// Top-rim probes only when the top band covers at least this fraction of the footprint.
    pub flat_top_fraction: f64,
}

impl Default for ProbeOptions {
    fn default() -> Self {
        Self {
            ring_m: 0.04,
            max_table_rays: 250,
            per_ray: 3,
            min_height_m: 0.012,
            top_rim_m: 0.004,
            flat_top_fraction: 0.4,
        }
    }
}

/// Free-space probe points (plane frame). The camera saw through every one of them, so the
/// object's shape must not contain them:
///
/// * points on the rays from the sensor to observed points *not* of this object (the table, other
///   objects, the room behind), where those rays pass through the object's footprint box (grown
///   by `ring_m`) below the object's top: this is the space behind and beside a partial view into
///   which an unconstrained fit grows;
/// * when the sensor is above the object, points just outside the rim of the observed top face,
///   slightly below the top: a camera above a flat top sees all of it (unless something in front
///   hides part of it), so the top does not reach beyond what was seen. This is the strong form
///   of the ray constraint at grazing angles, where the rays over the far edge descend too slowly
///   to stop a fit that grows backwards by a centimetre.
///
/// `sensor` is the sensor origin, `others` observed points not of this object.
///
/// (Probes just in front of the object's own points were tried and dropped: at grazing angles a
/// noisy point's ray runs inside the true surface, and those probes pushed fits off by a
/// centimetre.)
pub fn free_space_probes(
    sensor: DVec3,
    others: impl IntoIterator<Item = DVec3>,
    object: &ProbeObject<'_>,
    opts: &ProbeOptions,
) -> Vec<DVec3> {
    let rays = probe_rays(sensor, others.into_iter().map(|p| (0, p)));
    free_space_probes_from_rays(&Seen { sensor, rays: &rays, occluders: &[], index: None }, &[], object, opts)
}

/// The object probes are placed for (plane frame, m): its points, footprint box and top.
#[derive(Debug, Clone, Copy)]
pub struct ProbeObject<'a> {
    /// The object's observed points.
    pub points: &'a [DVec3],
    /// Footprint box, lower corner.
    pub footprint_min: DVec2,
    /// Footprint box, upper corner.
    pub footprint_max: DVec2,
    /// Area of the footprint's convex hull, m².
    pub foot_area_m2: f64,
    /// Height of its top above the table.
    pub top_m: f64,
}

/// What the camera saw in one frame (plane frame): the sensor origin, the rays to every observed
/// point ([`probe_rays`], computed once per frame), and each object's box ([`Occluder`]).
#[derive(Debug, Clone, Copy)]
pub struct Seen<'a> {
    /// The sensor origin.
    pub sensor: DVec3,
    /// The observed points' rays, labelled by object.
    pub rays: &'a [ProbeRay],
    /// Each object's footprint box and top.
    pub occluders: &'a [Occluder],
    /// `rays` by azimuth round the sensor, to visit only those that can pass over an object
    /// (`None`: every ray visited; the probes are the same).
    pub index: Option<&'a RayIndex>,
}

/// Rays by azimuth round the sensor's foot: a ray runs in plan from its point straight towards
/// the foot, so it can pass over a box only if its azimuth lies within the box's angular span
/// seen from the foot. [`RayIndex::candidates`] gives those (and a few more: whole azimuth bins),
/// in the rays' own order, so that [`free_space_probes_from_rays`] gives exactly the probes of a
/// full scan.
#[derive(Debug, Clone, Default)]
pub struct RayIndex {
    foot: DVec2,
    /// Rays indexed.
    rays: usize,
    /// Bin `b`'s rays are `order[start[b]..start[b + 1]]`, ascending.
    start: Vec<u32>,
    order: Vec<u32>,
    /// Rays whose point is (almost) below the sensor: no azimuth, always visited.
    vertical: Vec<u32>,
}

/// Azimuth bins of [`RayIndex`] (about 0.18 degrees each).
const AZIMUTH_BINS: usize = 2048;

/// A monotone stand-in for the azimuth of `d` (anticlockwise from +x), in `[0, 4)`: a quarter
/// turn per unit, a half turn exactly 2 (no trigonometry).
fn pseudo_azimuth(d: DVec2) -> f64 {
    let p = d.x / (d.x.abs() + d.y.abs());
    if d.y >= 0.0 {
        1.0 - p
    } else {
        3.0 + p
    }
}

fn azimuth_bin(a: f64) -> usize {
    ((a.rem_euclid(4.0) * (AZIMUTH_BINS as f64 / 4.0)) as usize).min(AZIMUTH_BINS - 1)
}

impl RayIndex {
    /// The index of `rays` seen from `sensor` (the frame the rays are in; a vertical shift of
    /// both keeps it valid).
    pub fn new(sensor: DVec3, rays: &[ProbeRay]) -> Self {
        let foot = sensor.truncate();
        let mut vertical = Vec::new();
        let bins: Vec<Option<usize>> = rays
            .iter()
            .map(|r| {
                let d = r.t.truncate() - foot;
                (d.length_squared() >= 1e-12).then(|| azimuth_bin(pseudo_azimuth(d)))
            })
            .collect();
        let mut start = vec![0u32; AZIMUTH_BINS + 1];
        for b in bins.iter().flatten() {
            start[b + 1] += 1;
        }
        for b in 0..AZIMUTH_BINS {
            start[b + 1] += start[b];
        }
        let mut next = start.clone();
        let mut order = vec![0u32; start[AZIMUTH_BINS] as usize];
        for (i, b) in bins.iter().enumerate() {
            match b {
                Some(b) => {
                    order[next[*b] as usize] = i as u32;
                    next[*b] += 1;
                }
                None => vertical.push(i as u32),
            }
        }
        Self { foot, rays: rays.len(), start, order, vertical }
    }

    /// The rays that may pass over the box `lo..hi` (plan), in ascending order; `None` when the
    /// box holds the sensor's foot (every ray may).
    pub fn candidates(&self, lo: DVec2, hi: DVec2) -> Option<Vec<u32>> {
        let near = DVec2::splat(1e-6);
        if (self.foot.cmpge(lo - near) & self.foot.cmple(hi + near)).all() || self.start.len() != AZIMUTH_BINS + 1 {
            return None;
        }
        // The box's span: its corners' azimuths about its centre's (less than a half turn, 2).
        let a0 = pseudo_azimuth(0.5 * (lo + hi) - self.foot);
        let (mut dmin, mut dmax) = (0.0f64, 0.0f64);
        for c in [lo, DVec2::new(hi.x, lo.y), hi, DVec2::new(lo.x, hi.y)] {
            let delta = (pseudo_azimuth(c - self.foot) - a0 + 2.0).rem_euclid(4.0) - 2.0;
            (dmin, dmax) = (dmin.min(delta), dmax.max(delta));
        }
        // In bins, unwrapped (the span may cross azimuth 0), one bin more either side for rounding.
        let per_unit = AZIMUTH_BINS as f64 / 4.0;
        let first = ((a0 + dmin) * per_unit).floor() as i64 - 1;
        let last = (((a0 + dmax) * per_unit).floor() as i64 + 1).min(first + AZIMUTH_BINS as i64 - 1);
        let mut marked = vec![0u64; self.rays.div_ceil(64)];
        let mut mark = |i: u32| marked[i as usize / 64] |= 1 << (i % 64);
        self.vertical.iter().for_each(|&i| mark(i));
        for b in (first..=last).map(|b| b.rem_euclid(AZIMUTH_BINS as i64) as usize) {
            let (s, e) = (self.start[b] as usize, self.start[b + 1] as usize);
            self.order[s..e].iter().for_each(|&i| mark(i));
        }
        let mut out = Vec::new();
        for (w, &word) in marked.iter().enumerate() {
            let mut bits = word;
            while bits != 0 {
                out.push((w * 64) as u32 + bits.trailing_zeros());
                bits &= bits - 1;
            }
        }
        Some(out)
    }
}

/// An observed point `t` and its ray to the sensor scaled to unit climb,
/// `u = (sensor - t) / (sensor - t).z`, so the ray's point at height `h` is `t + u (h - t.z)`.
#[derive(Debug, Clone, Copy)]
pub struct ProbeRay {
    /// The observed point, plane frame.
    pub t: DVec3,
    /// Direction to the sensor per metre of climb.
    pub u: DVec3,
    /// Which object the point belongs to (its own rays are skipped).
    pub label: u32,
}

impl ProbeRay {
    /// Whether the ray may pass over the box `lo..hi` between heights `h0` and `h1`: false when
    /// both ends of that stretch lie beyond the same side of the box (a cheap, conservative test).
    pub fn may_cross(&self, lo: DVec2, hi: DVec2, h0: f64, h1: f64) -> bool {
        if h1 <= h0 {
            return false;
        }
        let (t, u) = (self.t, self.u);
        let a = t.truncate() + u.truncate() * (h0 - t.z);
        let b = t.truncate() + u.truncate() * (h1 - t.z);
        !((a.x < lo.x && b.x < lo.x)
            || (a.x > hi.x && b.x > hi.x)
            || (a.y < lo.y && b.y < lo.y)
            || (a.y > hi.y && b.y > hi.y))
    }
}

/// Another object's bounding box on the table and its top, for the visibility of rim probes.
#[derive(Debug, Clone, Copy)]
pub struct Occluder {
    /// Which object (an object never occludes itself).
    pub label: u32,
    /// Footprint box, plane frame, metres.
    pub lo: DVec2,
    /// Footprint box, plane frame, metres.
    pub hi: DVec2,
    /// Height of its top above the table, metres.
    pub top_m: f64,
}

impl Occluder {
    /// Whether the ray from `q` to `sensor` passes through this object's box below its top.
    fn blocks(&self, q: DVec3, sensor: DVec3) -> bool {
        let d = sensor - q;
        if self.top_m <= q.z || d.z <= 0.0 {
            return false;
        }
        // The ray's 2D trace while it is below the top: q.xy .. q.xy + d.xy (top - q.z) / d.z.
        let a = q.truncate();
        let b = a + d.truncate() * ((self.top_m - q.z) / d.z).min(1.0);
        segment_hits_box(a, b, self.lo, self.hi)
    }
}

/// Liang-Barsky: whether the segment `a..b` meets the box `lo..hi`.
fn segment_hits_box(a: DVec2, b: DVec2, lo: DVec2, hi: DVec2) -> bool {
    let d = b - a;
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for k in 0..2 {
        if d[k].abs() < 1e-15 {
            if a[k] < lo[k] || a[k] > hi[k] {
                return false;
            }
            continue;
        }
        let (ta, tb) = ((lo[k] - a[k]) / d[k], (hi[k] - a[k]) / d[k]);
        t0 = t0.max(ta.min(tb));
        t1 = t1.min(ta.max(tb));
        if t1 < t0 {
            return false;
        }
    }
    true
}

/// The rays from labelled observed points that climb to the sensor at more than ~3 degrees (the
/// others never pass over an object on the table). Computed once per frame.
pub fn probe_rays(sensor: DVec3, points: impl IntoIterator<Item = (u32, DVec3)>) -> Vec<ProbeRay> {
    points
        .into_iter()
        .filter_map(|(label, t)| {
            let d = sensor - t;
            // No sqrt: compare squares.
            (d.z > 0.0 && d.z * d.z > 0.0025 * d.length_squared() && t.is_finite()).then(|| ProbeRay {
                t,
                u: d * (1.0 / d.z),
                label,
            })
        })
        .collect()
}

/// [`free_space_probes`] from the rays `seen`, skipping those labelled with one of `own` (the
/// object's own points); rim probes hidden from the sensor by one of the occluders (other than
/// those of `own`) are dropped.
pub fn free_space_probes_from_rays(
    seen: &Seen<'_>,
    own: &[u32],
    object: &ProbeObject<'_>,
    opts: &ProbeOptions,
) -> Vec<DVec3> {
    let Seen { sensor, rays, occluders, index } = *seen;
    let ProbeObject { points: object, footprint_min, footprint_max, foot_area_m2: foot_area, top_m } = *object;
    let mut out = Vec::new();
    let lo = footprint_min - DVec2::splat(opts.ring_m);
    let hi = footprint_max + DVec2::splat(opts.ring_m);
    let zmax = top_m + 0.02;
    // For each ray: the interval of heights [h0, h1] inside the grown box.
    let mut crossing: Vec<(DVec3, DVec3, f64, f64)> = Vec::new();
    let h_lo = opts.min_height_m;
    let h_hi = zmax.min(sensor.z);
    let mut visit = |ray: &ProbeRay| {
        if own.contains(&ray.label) {
            return;
        }
        let (t, u) = (ray.t, ray.u);
        let (mut h0, mut h1) = (h_lo.max(t.z + 0.01), h_hi);
        if !ray.may_cross(lo, hi, h0, h1) {
            return;
        }
        for k in 0..2 {
            let slope = u[k];
            let base = t[k] - slope * t.z;
            if slope.abs() < 1e-12 {
                if base < lo[k] || base > hi[k] {
                    h1 = f64::NEG_INFINITY;
                }
                continue;
            }
            let inv = 1.0 / slope;
            let (ha, hb) = ((lo[k] - base) * inv, (hi[k] - base) * inv);
            h0 = h0.max(ha.min(hb));
            h1 = h1.min(ha.max(hb));
        }
        if h1 > h0 {
            crossing.push((t, u, h0, h1));
        }
    };
    match index.and_then(|ix| ix.candidates(lo, hi)) {
        Some(candidates) => candidates.iter().filter_map(|&i| rays.get(i as usize)).for_each(visit),
        None => rays.iter().for_each(&mut visit),
    }
    let stride = (crossing.len() as f64 / opts.max_table_rays.max(1) as f64).max(1.0);
    let mut i = 0.0;
    while (i as usize) < crossing.len() {
        let (t, dir, h0, h1) = crossing[i as usize];
        i += stride;
        for k in 0..opts.per_ray {
            let h = h0 + (h1 - h0) * (k as f64 + 0.5) / opts.per_ray as f64;
            out.push(t + dir * (h - t.z)); // dir is scaled to unit height
        }
    }
    if opts.top_rim_m > 0.0 && sensor.z > top_m + 0.05 {
        // Points within 6 mm of the top; the probes sit 3 mm below it. On a rounded top (jar
        // shoulders) the cross-section 3 mm down is still narrower than the band 6 mm down, so the
        // probes stay outside the true shape.
        let top_face: Vec<DVec2> = object.iter().filter(|p| p.z > top_m - 0.006).map(|p| p.truncate()).collect();
        let hull = convex_hull(&top_face);
        // Only flat tops: a gable (a milk carton's roof) or a dome has a top band much narrower
        // than the footprint, and its rim says nothing about the body below.
        let top_area = polygon_area(&hull);
        let flat = top_area >= opts.flat_top_fraction * foot_area;
        // The seen top reaches to within about one point spacing of the true rim: keep the probes
        // at least two spacings out, so a far or sparsely sampled top is not shrunk.
        let spacing = (top_area / top_face.len().max(1) as f64).sqrt();
        let rim = opts.top_rim_m.max(2.0 * spacing);
        if hull.len() >= 3 && flat {
            let centroid = hull.iter().copied().sum::<DVec2>() / hull.len() as f64;
            for i in 0..hull.len() {
                let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
                let steps = ((b - a).length() / 0.005).ceil().max(1.0) as usize;
                for s in 0..steps {
                    let p = a.lerp(b, s as f64 / steps as f64);
                    let Some(out_dir) = (p - centroid).try_normalize() else {
                        continue;
                    };
                    let q = (p + out_dir * rim).extend(top_m - 0.003);
                    // A rim the camera could not see (another object in front) says nothing.
                    if occluders.iter().any(|o| !own.contains(&o.label) && o.blocks(q, sensor)) {
                        continue;
                    }
                    out.push(q);
                }
            }
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::superquadric::Superquadric;

    #[test]
    fn probes_lie_on_seen_rays_inside_the_probe_box_and_outside_the_object() {
        let gt = Superquadric::upright([0.05, 0.03, 0.1], [0.1, 0.1], DVec3::new(0.8, 0.0, 0.1), 0.3);
        let sensor = DVec3::new(0.0, 0.0, 0.5);
        // Table points the sensor can see: a grid, minus those whose ray passes through the box.
        let mut table = Vec::new();
        for i in 0..120 {
            for j in 0..120 {
                let t = DVec3::new(0.5 + i as f64 * 0.005, -0.3 + j as f64 * 0.005, 0.0);
                let hidden = (1..100).any(|k| gt.inside_outside(t.lerp(sensor, k as f64 / 100.0)) < 1.0);
                if !hidden && gt.inside_outside(t) > 1.0 {
                    table.push(t);
                }
            }
        }
        let object = gt.sample_even(400);
        // Sparse on purpose: 400 points leave the top face with a spacing near 1 cm.
        let (lo, hi) = (DVec2::new(0.74, -0.06), DVec2::new(0.86, 0.06));
        let opts = ProbeOptions::default();
        let probes = free_space_probes(
            sensor,
            table.iter().copied(),
            &ProbeObject { points: &object, footprint_min: lo, footprint_max: hi, foot_area_m2: 0.01, top_m: 0.2 },
            &opts,
        );
        assert!(probes.len() > 100, "{} probes", probes.len());
        for p in &probes {
            assert!(p.x >= lo.x - opts.ring_m - 1e-9 && p.x <= hi.x + opts.ring_m + 1e-9, "{p}");
            assert!(p.z >= opts.min_height_m - 1e-9 && p.z <= 0.22 + 1e-9, "{p}");
            assert!(gt.radial_distance(*p) > -1e-6, "probe {p} inside the object");
        }
        // Some probes sit behind the object (away from the sensor), where a partial-view fit grows.
        assert!(probes.iter().any(|p| p.x > 0.85 && p.y.abs() < 0.03));
    }

    #[test]
    fn occluders_block_the_rays_that_pass_through_them_below_their_top() {
        let o = Occluder { label: 1, lo: DVec2::new(0.5, -0.05), hi: DVec2::new(0.6, 0.05), top_m: 0.25 };
        let sensor = DVec3::new(0.0, 0.0, 0.5);
        // Behind the occluder and lower than its top: hidden.
        assert!(o.blocks(DVec3::new(0.8, 0.0, 0.1), sensor));
        // Behind it but so high that the ray clears its top: seen.
        assert!(!o.blocks(DVec3::new(0.8, 0.0, 0.3), sensor));
        // Beside it: seen. In front of it: seen.
        assert!(!o.blocks(DVec3::new(0.8, 0.3, 0.1), sensor));
        assert!(!o.blocks(DVec3::new(0.3, 0.0, 0.1), sensor));
        assert!(segment_hits_box(DVec2::new(-1.0, 0.0), DVec2::new(1.0, 0.0), DVec2::splat(-0.1), DVec2::splat(0.1)));
        assert!(!segment_hits_box(DVec2::new(-1.0, 0.2), DVec2::new(1.0, 0.2), DVec2::splat(-0.1), DVec2::splat(0.1)));
    }

    #[test]
    fn the_azimuth_index_gives_the_probes_of_a_full_scan() {
        let mut rng = crate::base::rng::SplitMix64::new(7);
        let gt = Superquadric::upright([0.05, 0.03, 0.1], [0.1, 0.1], DVec3::new(0.8, 0.0, 0.1), 0.3);
        let object = gt.sample_even(400);
        // Sensors beside, behind (the azimuths wrap at +-pi) and above the boxes.
        for sensor in [DVec3::new(0.0, 0.0, 0.5), DVec3::new(1.6, 0.01, 0.6), DVec3::new(0.8, 0.0, 0.9)] {
            let points = (0..20_000).map(|k| {
                let t = DVec3::new(rng.uniform(0.3, 1.3), rng.uniform(-0.5, 0.5), rng.uniform(0.0, 0.2));
                ((k % 3) as u32, t)
            });
            let rays = probe_rays(sensor, points);
            let index = RayIndex::new(sensor, &rays);
            for (lo, hi) in [
                (DVec2::new(0.74, -0.06), DVec2::new(0.86, 0.06)),
                (DVec2::new(1.0, 0.2), DVec2::new(1.1, 0.45)),
                (DVec2::new(0.35, -0.45), DVec2::new(0.5, -0.3)),
            ] {
                let object = ProbeObject {
                    points: &object,
                    footprint_min: lo,
                    footprint_max: hi,
                    foot_area_m2: 0.01,
                    top_m: 0.2,
                };
                let opts = ProbeOptions { max_table_rays: 150, ..ProbeOptions::default() };
                let seen = |index| Seen { sensor, rays: &rays, occluders: &[], index };
                let full = free_space_probes_from_rays(&seen(None), &[1], &object, &opts);
                let fast = free_space_probes_from_rays(&seen(Some(&index)), &[1], &object, &opts);
                assert!(!full.is_empty(), "sensor {sensor}, box {lo}..{hi}: no probes");
                assert_eq!(full, fast, "sensor {sensor}, box {lo}..{hi}");
            }
        }
    }
}
