//! The overhang test of [`super::split_cluster`]: a top hidden by a wider object standing on it,
//! found by the cluster's extent across the view and the free space under the step.

use glam::{DVec2, DVec3, Vec3};

use super::StackOptions;

/// What the sensor saw round a cluster (plane frame): where it was and where its rays ended.
#[derive(Debug, Clone, Copy)]
pub struct Sight<'a> {
    /// The sensor, plane frame.
    pub sensor: DVec3,
    /// The observed points (each a ray's end), plane frame.
    pub targets: &'a [Vec3],
}

impl Sight<'_> {
    /// At least `enough` rays pass within `radius_m` of `q` and end at least `beyond_m` past it:
    /// `q` was seen to be empty.
    pub fn seen_free(&self, q: DVec3, radius_m: f64, beyond_m: f64, enough: usize) -> bool {
        let s = self.sensor.as_vec3();
        let sq = q.as_vec3() - s;
        let (r2, beyond) = ((radius_m * radius_m) as f32, beyond_m as f32);
        let sq2 = sq.length_squared();
        let mut n = 0;
        for t in self.targets {
            let d = *t - s;
            // Reject rays pointing away before the square root.
            if sq.dot(d) <= 0.0 {
                continue;
            }
            let len = d.length();
            let a = sq.dot(d) / len;
            if a > len - beyond || sq2 - a * a > r2 {
                continue;
            }
            n += 1;
            if n >= enough {
                return true;
            }
        }
        false
    }
}

/// The `q`-quantile of `v` (reordered).
fn quantile(v: &mut [f64], q: f64) -> f64 {
    let k = ((v.len() as f64 - 1.0) * q).round() as usize;
    *v.select_nth_unstable_by(k, f64::total_cmp).1
}

/// Each slice's sideways extent (across the view, about the cluster's centre `c` along `u`), m:
/// the 2nd and 98th percentiles, `None` for slices of under 15 points.
fn slice_extents(points: &[DVec3], c: DVec2, u: DVec2, slices: usize, opts: &StackOptions) -> Vec<Option<(f64, f64)>> {
    let mut lateral: Vec<Vec<f64>> = vec![Vec::new(); slices];
    for p in points.iter().filter(|p| p.z.is_finite() && p.z >= 0.0) {
        lateral[((p.z / opts.slice_m) as usize).min(slices - 1)].push((p.truncate() - c).dot(u));
    }
    lateral.iter_mut().map(|l| (l.len() >= 15).then(|| (quantile(l, 0.02), quantile(l, 0.98)))).collect()
}

/// The axes of the overhang search: the cluster's centre `c` (plan), `u` across the view, `v`
/// along it, and the height `base_m` its part stands on.
#[derive(Debug, Clone, Copy)]
struct Across {
    c: DVec2,
    u: DVec2,
    v: DVec2,
    base_m: f64,
}

/// A candidate overhang: the boundary slice, how far above reaches past below on each side
/// (`-u`, `+u`), and the extents below.
#[derive(Debug, Clone, Copy)]
struct Step {
    slice: usize,
    over_m: [f64; 2],
    below: (f64, f64),
}

/// The height of a support the object on it hides: the cluster's slices above it reach further
/// sideways than those below (a box on a narrower carton), and the space under the overhang is
/// seen empty (a lower part merely hidden by something in front is not: nothing is seen there).
/// `None` when there is no such step. The height is where the wider part's lowest points are.
/// `points` are heights above `base_m` (the cluster's part that stands there); `sight` is in the
/// plane frame.
pub fn overhang_height(points: &[DVec3], sight: &Sight<'_>, base_m: f64, opts: &StackOptions) -> Option<f64> {
    if !opts.enabled || points.len() < opts.min_face_points + opts.min_above_points {
        return None;
    }
    let c = points.iter().map(|p| p.truncate()).sum::<DVec2>() / points.len() as f64;
    let v = (c - sight.sensor.truncate()).try_normalize()?;
    let u = v.perp();
    let top = points.iter().map(|p| p.z).filter(|z| z.is_finite()).fold(0.0f64, f64::max);
    let slices = ((top / opts.slice_m).ceil() as usize).clamp(1, 512);
    let ext = slice_extents(points, c, u, slices, opts);
    let steps: Vec<Step> = (1..slices).filter_map(|k| step_at(&ext, k, top, opts)).collect();
    // One candidate per step: the slice where it is largest (the windows see a step over three
    // slices); the largest first.
    let reach = |s: &Step| s.over_m[0].max(s.over_m[1]);
    let mut peaks: Vec<Step> = steps
        .iter()
        .filter(|s| !steps.iter().any(|o| o.slice.abs_diff(s.slice) <= 2 && (reach(o), s.slice) > (reach(s), o.slice)))
        .copied()
        .collect();
    peaks.sort_by(|a, b| reach(b).total_cmp(&reach(a)));
    let frame = Across { c, u, v, base_m };
    peaks.into_iter().take(4).find_map(|step| confirm_overhang(points, sight, &frame, &step, opts))
}

/// The step at slice `k` of the slices' extents `ext` (the cluster's top at `top`, m): the three
/// slices above against the three below, when one side reaches `overhang_m` further above and
/// what is below is wide enough to carry it.
fn step_at(ext: &[Option<(f64, f64)>], k: usize, top: f64, opts: &StackOptions) -> Option<Step> {
    const WINDOW: usize = 3;
    let h = k as f64 * opts.slice_m;
    if h < opts.min_support_height_m || top - h < opts.min_upper_height_m {
        return None;
    }
    let median_ends = |range: &[Option<(f64, f64)>]| {
        let (mut lo, mut hi): (Vec<f64>, Vec<f64>) = range.iter().flatten().copied().unzip();
        (lo.len() >= 2).then(|| (quantile(&mut lo, 0.5), quantile(&mut hi, 0.5)))
    };
    let (lo_b, hi_b) = median_ends(&ext[k.saturating_sub(WINDOW)..k])?;
    let (lo_a, hi_a) = median_ends(&ext[k..(k + WINDOW).min(ext.len())])?;
    let over_m = [lo_b - lo_a, hi_a - hi_b];
    let wide_enough = hi_b - lo_b >= opts.min_carrier_width_m;
    (over_m[0].max(over_m[1]) >= opts.overhang_m && wide_enough).then_some(Step {
        slice: k,
        over_m,
        below: (lo_b, hi_b),
    })
}

/// [`overhang_height`] for one step: enough points on either side, the space under the
/// overhang seen empty on a side that overhangs; the height refined to the wider part's foot.
fn confirm_overhang(
    points: &[DVec3],
    sight: &Sight<'_>,
    frame: &Across,
    step: &Step,
    opts: &StackOptions,
) -> Option<f64> {
    let Across { c, u, v, base_m } = *frame;
    let h = step.slice as f64 * opts.slice_m;
    let above = points.iter().filter(|p| p.z >= h).count();
    if above < opts.min_above_points || points.len() - above < opts.min_face_points {
        return None;
    }
    let (lo_b, hi_b) = step.below;
    // The wider part's points beyond the narrower one's extent: the lowest of them is its foot.
    let beyond = |p: &&DVec3| {
        let l = (p.truncate() - c).dot(u);
        (step.over_m[0] >= opts.overhang_m && l < lo_b - 0.003)
            || (step.over_m[1] >= opts.overhang_m && l > hi_b + 0.003)
    };
    let mut feet: Vec<f64> =
        points.iter().filter(|p| p.z >= h - 2.0 * opts.slice_m).filter(beyond).map(|p| p.z).collect();
    if feet.len() < 15 {
        return None;
    }
    let foot = quantile(&mut feet, 0.02).clamp(h - opts.slice_m, h + opts.slice_m);
    // Under the wider part's lowest walls, a little behind them: a stack leaves that empty and
    // the rays to the table beyond pass there; one object partly hidden in front has its own
    // wall there, unseen (nothing passes) or seen (the rays end on it).
    let walls: Vec<DVec2> =
        points.iter().filter(|p| p.z >= foot && p.z <= foot + 0.02).filter(beyond).map(|p| p.truncate()).collect();
    let stride = (walls.len() / 12).max(1);
    let probes: Vec<DVec3> = walls
        .iter()
        .step_by(stride)
        .flat_map(|w| {
            [0.015, 0.03]
                .into_iter()
                .map(move |down_m| foot - down_m)
                .filter(|&z| z >= opts.min_support_height_m)
                .map(move |z| (*w + v * 0.005).extend(z + base_m))
        })
        .collect();
    let free =
        probes.iter().filter(|&&q| sight.seen_free(q, opts.free_radius_m, opts.free_beyond_m, opts.free_rays)).count();
    (probes.len() >= 4 && free as f64 >= opts.free_share * probes.len() as f64).then_some(foot)
}
