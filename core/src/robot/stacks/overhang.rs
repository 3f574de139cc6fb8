//! The slice tests of [`super::split_cluster`]: a top hidden by a wider object standing on it or
//! jutting out over it towards the sensor (the cluster's extent across and along the view, and
//! the free space under the step), or a narrower object on a top seen too thinly for the face
//! test (the extent narrowing at once between upright walls).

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

/// One slice of a cluster in the axes of the view: its sideways extent (across the view, about
/// the cluster's centre) and its near edge (along the view, towards the sensor), m; the 2nd and
/// 98th percentiles.
#[derive(Debug, Clone, Copy)]
struct Slice {
    lo_u: f64,
    hi_u: f64,
    near_v: f64,
}

/// Each slice's [`Slice`], `None` for slices of under 15 points.
fn slices_of(points: &[DVec3], frame: &Across, slices: usize, opts: &StackOptions) -> Vec<Option<Slice>> {
    let mut at: Vec<(Vec<f64>, Vec<f64>)> = vec![(Vec::new(), Vec::new()); slices];
    for p in points.iter().filter(|p| p.z.is_finite() && p.z >= 0.0) {
        let (u, v) = frame.uv(p);
        let slice = &mut at[((p.z / opts.slice_m) as usize).min(slices - 1)];
        slice.0.push(u);
        slice.1.push(v);
    }
    at.iter_mut()
        .map(|(u, v)| {
            (u.len() >= 15).then(|| Slice {
                lo_u: quantile(u, 0.02),
                hi_u: quantile(u, 0.98),
                near_v: quantile(v, 0.02),
            })
        })
        .collect()
}

/// The axes of the overhang search: the cluster's centre `c` (plan), `u` across the view, `v`
/// along it (away from the sensor), and the height `base_m` its part stands on.
#[derive(Debug, Clone, Copy)]
struct Across {
    c: DVec2,
    u: DVec2,
    v: DVec2,
    base_m: f64,
}

impl Across {
    /// A point's coordinates across and along the view, m.
    fn uv(&self, p: &DVec3) -> (f64, f64) {
        let d = p.truncate() - self.c;
        (d.dot(self.u), d.dot(self.v))
    }
}

/// How the part above a height differs from the part below.
#[derive(Debug, Clone, Copy, PartialEq)]
enum StepKind {
    /// It reaches further sideways (`over_m`: on the `-u` and `+u` sides).
    Sideways,
    /// It reaches nearer the sensor (`over_m[0]`).
    Forward,
    /// It is narrower on both sides, with upright walls above and below (`over_m`: how far
    /// inside on each side): a convex object's width cannot shrink at once and then stay.
    Inward,
}

/// A candidate step: the boundary slice, its kind and size, and the median extents of the
/// windows below (sideways, and the near edge) and above (sideways).
#[derive(Debug, Clone, Copy)]
struct Step {
    slice: usize,
    kind: StepKind,
    over_m: [f64; 2],
    below: (f64, f64),
    near_below_m: f64,
    above: (f64, f64),
}

impl Step {
    fn reach(&self) -> f64 {
        self.over_m[0].max(self.over_m[1])
    }
}

/// The height of a support the object on it hides or narrows past: the cluster's slices above
/// it reach further sideways or nearer the sensor than those below (a box on a narrower carton,
/// a tin jutting out over its carton's front), and the space under the overhang is seen empty
/// (a lower part merely hidden by something in front is not: nothing is seen there); or they
/// are narrower on both sides at once between upright walls (a jar on a carton seen from low
/// down, its top's rim too thin for the face test). `None` when there is no such step. The
/// height is where the upper part's lowest points are. `points` are heights above `base_m` (the
/// cluster's part that stands there); `sight` is in the plane frame.
pub fn overhang_height(points: &[DVec3], sight: &Sight<'_>, base_m: f64, opts: &StackOptions) -> Option<f64> {
    if !opts.enabled || points.len() < opts.min_face_points + opts.min_above_points {
        return None;
    }
    let c = points.iter().map(|p| p.truncate()).sum::<DVec2>() / points.len() as f64;
    let v = (c - sight.sensor.truncate()).try_normalize()?;
    let frame = Across { c, u: v.perp(), v, base_m };
    let top = points.iter().map(|p| p.z).filter(|z| z.is_finite()).fold(0.0f64, f64::max);
    let slices = ((top / opts.slice_m).ceil() as usize).clamp(1, 512);
    let ext = slices_of(points, &frame, slices, opts);
    let steps: Vec<Step> = (1..slices).flat_map(|k| steps_at(&ext, k, top, opts)).collect();
    // One candidate per step and kind: the slice where it is largest (the windows see a step
    // over three slices); the largest first.
    let mut peaks: Vec<Step> = steps
        .iter()
        .filter(|s| {
            !steps.iter().any(|o| {
                o.kind == s.kind && o.slice.abs_diff(s.slice) <= 2 && (o.reach(), s.slice) > (s.reach(), o.slice)
            })
        })
        .copied()
        .collect();
    peaks.sort_by(|a, b| b.reach().total_cmp(&a.reach()));
    peaks.into_iter().take(4).find_map(|step| confirm_step(points, sight, &frame, &step, opts))
}

/// The median ends of the slices `range` (sideways), and their near edge: `None` with under two
/// slices of points.
fn median_ends(range: &[Option<Slice>]) -> Option<(f64, f64, f64)> {
    let mut lo: Vec<f64> = range.iter().flatten().map(|s| s.lo_u).collect();
    let mut hi: Vec<f64> = range.iter().flatten().map(|s| s.hi_u).collect();
    let mut near: Vec<f64> = range.iter().flatten().map(|s| s.near_v).collect();
    (lo.len() >= 2).then(|| (quantile(&mut lo, 0.5), quantile(&mut hi, 0.5), quantile(&mut near, 0.5)))
}

/// The slices `range` have upright sides: each end within `tol_m` of its median.
fn upright(range: &[Option<Slice>], (lo, hi): (f64, f64), tol_m: f64) -> bool {
    range.iter().flatten().count() >= 2
        && range.iter().flatten().all(|s| (s.lo_u - lo).abs() <= tol_m && (s.hi_u - hi).abs() <= tol_m)
}

/// The steps at slice `k` of the slices `ext` (the cluster's top at `top`, m): the three slices
/// above against the three below, when what is below is wide enough to carry what is above.
fn steps_at(ext: &[Option<Slice>], k: usize, top: f64, opts: &StackOptions) -> Vec<Step> {
    const WINDOW: usize = 3;
    let h = k as f64 * opts.slice_m;
    if h < opts.min_support_height_m || top - h < opts.min_upper_height_m {
        return Vec::new();
    }
    let (below_range, above_range) = (&ext[k.saturating_sub(WINDOW)..k], &ext[k..(k + WINDOW).min(ext.len())]);
    let (Some((lo_b, hi_b, near_b)), Some((lo_a, hi_a, near_a))) = (median_ends(below_range), median_ends(above_range))
    else {
        return Vec::new();
    };
    if hi_b - lo_b < opts.min_carrier_width_m {
        return Vec::new();
    }
    let step = |kind, over_m: [f64; 2]| Step {
        slice: k,
        kind,
        over_m,
        below: (lo_b, hi_b),
        near_below_m: near_b,
        above: (lo_a, hi_a),
    };
    let mut out = Vec::new();
    let sideways = [lo_b - lo_a, hi_a - hi_b];
    if sideways[0].max(sideways[1]) >= opts.overhang_m {
        out.push(step(StepKind::Sideways, sideways));
    }
    if near_b - near_a >= opts.overhang_m && sideways[0].max(sideways[1]) < opts.overhang_m {
        out.push(step(StepKind::Forward, [near_b - near_a, 0.0]));
    }
    let inward = [lo_a - lo_b, hi_b - hi_a];
    let walls =
        upright(below_range, (lo_b, hi_b), opts.upright_m) && upright(above_range, (lo_a, hi_a), opts.upright_m);
    if inward[0].min(inward[1]) >= opts.inward_side_m
        && inward[0].max(inward[1]) >= opts.overhang_m
        && hi_a - lo_a >= opts.min_carried_width_m
        && walls
    {
        out.push(step(StepKind::Inward, inward));
    }
    out
}

/// [`overhang_height`] for one step: enough points on either side; under an overhang, the space
/// seen empty on a side that overhangs; the height refined to the upper part's foot.
fn confirm_step(points: &[DVec3], sight: &Sight<'_>, frame: &Across, step: &Step, opts: &StackOptions) -> Option<f64> {
    let h = step.slice as f64 * opts.slice_m;
    let above = points.iter().filter(|p| p.z >= h).count();
    if above < opts.min_above_points || points.len() - above < opts.min_face_points {
        return None;
    }
    let (lo_b, hi_b) = step.below;
    match step.kind {
        StepKind::Inward => {
            // The carrier's top: the highest of its points beside the narrower part.
            let (lo_a, hi_a) = step.above;
            let mut beside: Vec<f64> = points
                .iter()
                .filter(|p| p.z >= h - 2.0 * opts.slice_m && p.z < h + 1.5 * opts.slice_m)
                .filter(|p| {
                    let u = frame.uv(p).0;
                    u < lo_a - 0.003 || u > hi_a + 0.003
                })
                .map(|p| p.z)
                .collect();
            (beside.len() >= 15).then(|| quantile(&mut beside, 0.98).clamp(h - opts.slice_m, h + opts.slice_m))
        }
        StepKind::Sideways => {
            // The wider part's points beyond the narrower one's extent: the lowest of them is its foot.
            let beyond = |p: &&DVec3| {
                let u = frame.uv(p).0;
                (step.over_m[0] >= opts.overhang_m && u < lo_b - 0.003)
                    || (step.over_m[1] >= opts.overhang_m && u > hi_b + 0.003)
            };
            under_is_free(points, sight, frame, h, beyond, (0.005, opts.free_beyond_m), opts)
        }
        StepKind::Forward => {
            let beyond = |p: &&DVec3| frame.uv(p).1 < step.near_below_m - 0.003;
            // The probes go 3 mm behind the jutting front: the carrier's face is `over - 3 mm`
            // further on.
            let past_m = (0.5 * step.over_m[0]).min(opts.free_beyond_m);
            under_is_free(points, sight, frame, h, beyond, (0.003, past_m), opts)
        }
    }
}

/// The foot of the upper part (its points `beyond` what is below, the lowest of them) when the
/// space under its lowest walls, `behind_m` behind them, is seen empty by rays that go on
/// `past_m` further (`probe: (behind_m, past_m)`): a stack leaves that empty and the rays to what
/// is beyond pass there; one object partly hidden in front has its own wall there, unseen
/// (nothing passes) or seen (the rays end on it).
fn under_is_free(
    points: &[DVec3],
    sight: &Sight<'_>,
    frame: &Across,
    h: f64,
    beyond: impl Fn(&&DVec3) -> bool,
    (behind_m, past_m): (f64, f64),
    opts: &StackOptions,
) -> Option<f64> {
    let mut feet: Vec<f64> =
        points.iter().filter(|p| p.z >= h - 2.0 * opts.slice_m).filter(&beyond).map(|p| p.z).collect();
    if feet.len() < 15 {
        return None;
    }
    let foot = quantile(&mut feet, 0.02).clamp(h - opts.slice_m, h + opts.slice_m);
    let walls: Vec<DVec2> =
        points.iter().filter(|p| p.z >= foot && p.z <= foot + 0.02).filter(&beyond).map(|p| p.truncate()).collect();
    let stride = (walls.len() / 12).max(1);
    let probes: Vec<DVec3> = walls
        .iter()
        .step_by(stride)
        .flat_map(|w| {
            [0.015, 0.03]
                .into_iter()
                .map(move |down_m| foot - down_m)
                .filter(|&z| z >= opts.min_support_height_m)
                .map(move |z| (*w + frame.v * behind_m).extend(z + frame.base_m))
        })
        .collect();
    let free = probes.iter().filter(|&&q| sight.seen_free(q, opts.free_radius_m, past_m, opts.free_rays)).count();
    (probes.len() >= 4 && free as f64 >= opts.free_share * probes.len() as f64).then_some(foot)
}
