//! A moving robot's views in one frame (the paper's §6 "several frames" and "robot movement to
//! refine the estimates"): each view's cloud is already in the fused frame (the base frame,
//! through that view's own TF), the objects are tracked across views by their footprints on the
//! table, and each object is fitted on the points of every view that saw it and the free space
//! of every view's rays (a ray that ran past an object in any view bounds its far side).
//!
//! Views may arrive in any order: the state is always the one the views give in stamp order, so
//! a late view is folded in like any other when it is the newest (the common case: segmented
//! once, matched to the tracked objects, every object refitted) and the views are matched again
//! in stamp order when it is not. The table plane and the fused plane frame are the earliest
//! view's. Views are held, newest [`FusionOptions::max_views`] at most, so memory does not grow
//! with the log.
//!
//! A part that covers two tracked objects (two objects merged into one cluster from this view)
//! is split between them by footprint cell; a track that a later view sees as one object standing
//! on another is split in two at that view's support height, in every view ([`split`]). Weak: two
//! objects merged side by side in the first view that sees them stay one track; the views' TF is
//! trusted (an error of a centimetre puts the same surface twice, a centimetre apart).

use std::collections::{BTreeMap, HashSet};
use std::hash::{BuildHasherDefault, Hasher};

use glam::{DAffine3, DVec2, DVec3, Vec3};
use serde::Serialize;

use crate::base::cloud::PointCloud;
use crate::robot::estimate::{
    carrier_points, fit_part, object_estimate, plane_frame, view_parts, EstimateOptions, ObjectEstimate, SceneEstimate,
    Timing, ViewParts,
};
use crate::robot::plane::{fit_plane, PlaneFit};
use crate::robot::probes::Seen;
use crate::robot::segment::decimated_valid;
use crate::{Error, Result};

/// Options of [`Fusion`].
#[derive(Debug, Clone)]
pub struct FusionOptions {
    /// The single-view stage's options (segmentation and fit of every view).
    pub estimate: EstimateOptions,
    /// Views held; beyond it the oldest is dropped.
    pub max_views: usize,
    /// Footprint cells for matching a view's parts to the tracked objects, m.
    pub cell_m: f64,
    /// A part is the tracked object whose footprint cells cover at least this share of the
    /// smaller of the two footprints.
    pub min_share: f64,
}

impl Default for FusionOptions {
    fn default() -> Self {
        Self { estimate: EstimateOptions::default(), max_views: 8, cell_m: 0.01, min_share: 0.3 }
    }
}

/// One view held: its cloud (fused frame) and, once segmented in the fused plane frame, its parts.
#[derive(Debug)]
struct View {
    stamp_ns: i64,
    cloud: PointCloud,
    parts: Option<ViewParts>,
}

/// One object tracked across views.
#[derive(Debug, Clone)]
struct Track {
    /// Stable id: the order in which objects were first seen (in stamp order of the views).
    id: usize,
    /// Per view it was seen in (index into the views in stamp order): the parts that are it.
    seen_in: BTreeMap<usize, Vec<Share>>,
    /// Footprint cells of all its points.
    cells: Cells,
    /// Height of its support above the table (a stack's upper part), m.
    base_m: f64,
    /// Height of its highest point, m.
    top_m: f64,
    /// The track it stands on.
    below: Option<usize>,
    /// Its last fit (plane frame), `None` when degenerate.
    fit: Option<ObjectEstimate>,
}

/// A view's part, or the points of it (indices into the part) that are one track's.
#[derive(Debug, Clone)]
struct Share {
    part: usize,
    members: Option<Vec<u32>>,
}

impl Share {
    /// Indices into the part's points.
    fn members<'a>(&'a self, parts: &'a ViewParts) -> Box<dyn Iterator<Item = usize> + 'a> {
        match &self.members {
            Some(m) => Box::new(m.iter().map(|&i| i as usize)),
            None => Box::new(0..parts.points[self.part].len()),
        }
    }
}

/// What [`Fusion::add_view`] did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Folded {
    /// Views held now.
    pub views: usize,
    /// Objects tracked now.
    pub objects: usize,
    /// Of them, seen in the new view.
    pub seen: usize,
    /// Of them, first seen in the new view.
    pub new: usize,
    /// Whether the views were matched again from the first (the view was not the newest, or one
    /// was dropped).
    pub rebuilt: bool,
    /// Segmenting the new view (plane search only for the first), ms (the caller's clock).
    pub segment_ms: f64,
    /// Matching and refitting every object on all views, ms.
    pub fold_ms: f64,
}

/// The fused estimate of several views. See the module documentation.
#[derive(Debug)]
pub struct Fusion {
    opts: FusionOptions,
    /// In stamp order.
    views: Vec<View>,
    plane: Option<PlaneFit>,
    plane_from_base: DAffine3,
    tracks: Vec<Track>,
}

impl Fusion {
    /// No views yet. Errors on options out of range.
    pub fn new(opts: FusionOptions) -> Result<Self> {
        if opts.max_views == 0 {
            return Err(Error::BadOption { name: "max_views", value: "0".into(), message: "must be at least 1" });
        }
        if !(opts.cell_m > 0.0 && opts.cell_m <= 0.1) {
            return Err(Error::BadOption {
                name: "cell_m",
                value: opts.cell_m.to_string(),
                message: "must be in (0, 0.1] m",
            });
        }
        Ok(Self { opts, views: Vec::new(), plane: None, plane_from_base: DAffine3::IDENTITY, tracks: Vec::new() })
    }

    /// Views held.
    pub fn views(&self) -> usize {
        self.views.len()
    }

    /// The views' stamps, in order.
    pub fn stamps_ns(&self) -> Vec<i64> {
        self.views.iter().map(|v| v.stamp_ns).collect()
    }

    /// Fold in the view with stamp `stamp_ns` whose cloud is in the fused frame (its sensor origin
    /// too). A view with a stamp already held replaces it. Errors: the first view has no valid
    /// points or no plane (later views without points add nothing).
    pub fn add_view(&mut self, stamp_ns: i64, cloud: PointCloud, now_ms: &dyn Fn() -> f64) -> Result<Folded> {
        self.insert(View { stamp_ns, cloud, parts: None }, now_ms)
    }

    fn insert(&mut self, view: View, now_ms: &dyn Fn() -> f64) -> Result<Folded> {
        let stamp_ns = view.stamp_ns;
        let t0 = now_ms();
        let held = !self.views.is_empty();
        let first_before = self.views.first().map(|v| v.stamp_ns);
        let newest = self.views.last().is_none_or(|v| v.stamp_ns < stamp_ns);
        self.views.retain(|v| v.stamp_ns != stamp_ns);
        let at = self.views.partition_point(|v| v.stamp_ns < stamp_ns);
        self.views.insert(at, view);
        let mut rebuilt = !newest;
        if self.views.len() > self.opts.max_views {
            self.views.remove(0);
            rebuilt = true;
        }
        // The plane and every segmentation come from the first view: kept unless it changed.
        let first_changed = self.views.first().map(|v| v.stamp_ns) != first_before || first_before == Some(stamp_ns);
        if rebuilt && !first_changed && self.plane.is_some() {
            self.tracks.clear();
        } else if rebuilt || self.plane.is_none() {
            if let Err(e) = self.restart() {
                // The view the plane would come from is not usable: fused without it.
                self.views.retain(|v| v.stamp_ns != stamp_ns);
                self.restart()?;
                return Err(e);
            }
            rebuilt = true;
        }
        let segment_opts = &self.opts.estimate;
        // The plane is there whenever a view is (the first view's, or an error above).
        if let Some(plane) = &self.plane {
            for v in self.views.iter_mut().filter(|v| v.parts.is_none()) {
                v.parts = Some(segment(&v.cloud, plane, &self.plane_from_base, segment_opts));
            }
        }
        let t1 = now_ms();
        let before = self.tracks.len();
        // Views in stamp order, each matched, every track refitted and duplicates merged, as they
        // came: a rebuild replays that from the first view, so the state is the one stamp order
        // gives whatever the order of arrival.
        let n = self.views.len();
        let mut seen = 0;
        for k in if rebuilt { 0 } else { n - 1 }..n {
            seen = self.match_view(k);
            self.refit(k + 1);
            self.merge_duplicates(k + 1);
        }
        let new = if rebuilt { self.tracks.len() } else { self.tracks.len().saturating_sub(before) };
        let t2 = now_ms();
        Ok(Folded {
            views: self.views.len(),
            objects: self.tracks.len(),
            seen,
            new,
            rebuilt: rebuilt && held,
            segment_ms: t1 - t0,
            fold_ms: t2 - t1,
        })
    }

    /// Everything but the views dropped; the table plane and the fused plane frame from the
    /// earliest view.
    fn restart(&mut self) -> Result<()> {
        self.plane = None;
        self.tracks.clear();
        self.views.iter_mut().for_each(|v| v.parts = None);
        let Some(first) = self.views.first() else { return Ok(()) };
        let cloud = &first.cloud;
        let work = decimated_valid(cloud, self.opts.estimate.decimate);
        if work.is_empty() {
            return Err(Error::NoValidPoints { what: "first view's cloud", total: cloud.points.len() });
        }
        let pts: Vec<Vec3> = work.iter().map(|&i| cloud.points[i as usize]).collect();
        let plane = fit_plane(&pts, cloud.sensor_origin, &self.opts.estimate.plane)?;
        self.plane_from_base = plane_frame(&plane.plane, cloud.sensor_origin);
        self.plane = Some(plane);
        Ok(())
    }

    /// Match view `k`'s parts to the tracks (new tracks for those that match none, a part over
    /// several split between them); returns how many tracks it saw.
    fn match_view(&mut self, k: usize) -> usize {
        let Some(parts) = self.views.get(k).and_then(|v| v.parts.as_ref()) else { return 0 };
        let cell = self.opts.cell_m;
        let mut track_of_part: Vec<Option<usize>> = vec![None; parts.parts.len()];
        let mut seen: Vec<usize> = Vec::new();
        // Tracks seen before this view only: two parts of one view are two objects unless the
        // same earlier track covers both.
        let earlier = self.tracks.len();
        for (pid, pts) in parts.points.iter().enumerate() {
            let cells = footprint_cells(pts, cell);
            if cells.is_empty() {
                continue;
            }
            // One level of a stack is the track of that level: the footprints of a jar and the
            // box it stands on overlap, their heights do not.
            let (lo, hi) = height_span(pts);
            let over: Vec<usize> = (0..earlier)
                .filter(|&t| {
                    let tr = &self.tracks[t];
                    hi.min(tr.top_m) - lo.max(tr.base_m) >= MIN_HEIGHT_OVERLAP_M
                        && overlap_share(&cells, &tr.cells) >= self.opts.min_share
                })
                .collect();
            let shares: Vec<(usize, Share)> = match over.len() {
                0 => {
                    let id = self.tracks.len();
                    self.tracks.push(Track {
                        id,
                        seen_in: BTreeMap::new(),
                        cells: Cells::default(),
                        base_m: parts.parts[pid].base_m,
                        top_m: hi,
                        below: None,
                        fit: None,
                    });
                    vec![(id, Share { part: pid, members: None })]
                }
                1 => vec![(over[0], Share { part: pid, members: None })],
                _ => split_part(pid, pts, &over, &self.tracks, cell),
            };
            track_of_part[pid] = shares.first().map(|s| s.0);
            for (t, share) in shares {
                let track = &mut self.tracks[t];
                track.cells.extend(share.members(parts).map(|i| cell_of(pts[i], cell)));
                let share_pts: Vec<DVec3> = share.members(parts).map(|i| pts[i]).collect();
                track.top_m = track.top_m.max(height_span(&share_pts).1);
                track.seen_in.entry(k).or_default().push(share);
                seen.push(t);
            }
        }
        let before = self.tracks.len();
        split::split_stacked(&mut self.tracks, &self.views, k, &mut track_of_part, cell);
        seen.extend(before..self.tracks.len());
        let Some(parts) = self.views.get(k).and_then(|v| v.parts.as_ref()) else { return 0 };
        for (pid, part) in parts.parts.iter().enumerate() {
            if let (Some(t), Some(b)) = (track_of_part[pid], part.below.and_then(|b| track_of_part[b])) {
                if t != b {
                    self.tracks[t].below.get_or_insert(b);
                }
            }
        }
        seen.sort_unstable();
        seen.dedup();
        seen.len()
    }

    /// Every track fitted on the points of the views `..upto` that saw it and the free space of
    /// all of them.
    fn refit(&mut self, upto: usize) {
        let views: Vec<&ViewParts> = self.views[..upto].iter().filter_map(|v| v.parts.as_ref()).collect();
        let (opts, pfb) = (&self.opts.estimate, self.plane_from_base);
        let tracks = &self.tracks;
        let fit_one = |k: usize| fit_track(tracks, k, &views, opts, &pfb);
        #[cfg(feature = "parallel")]
        let fits: Vec<Option<ObjectEstimate>> = {
            use rayon::prelude::*;
            (0..tracks.len()).into_par_iter().map(fit_one).collect()
        };
        #[cfg(not(feature = "parallel"))]
        let fits: Vec<Option<ObjectEstimate>> = (0..tracks.len()).map(fit_one).collect();
        for (t, f) in self.tracks.iter_mut().zip(fits) {
            t.fit = f;
        }
    }

    /// Tracks that are one object merged (each refitted): one's fitted centre inside the other's
    /// fitted shape, which two objects on a table never are (an object seen in two pieces past
    /// an occluder in one view, whole in the next, had its points split between the pieces).
    fn merge_duplicates(&mut self, upto: usize) {
        loop {
            let inside = |a: &Track, b: &Track| match (&a.fit, &b.fit) {
                (Some(fa), Some(fb)) => {
                    fa.superquadric_in_plane.inside_outside(fb.superquadric_in_plane.center_m) < 1.0
                }
                _ => false,
            };
            let n = self.tracks.len();
            let pair = (0..n)
                .flat_map(|a| (a + 1..n).map(move |b| (a, b)))
                .find(|&(a, b)| inside(&self.tracks[a], &self.tracks[b]) || inside(&self.tracks[b], &self.tracks[a]));
            let Some((a, b)) = pair else { return };
            let gone = self.tracks.remove(b);
            let keep = &mut self.tracks[a];
            for (k, shares) in gone.seen_in {
                let held = keep.seen_in.entry(k).or_default();
                for share in shares {
                    merge_share(held, share);
                }
            }
            keep.cells.extend(gone.cells);
            keep.top_m = keep.top_m.max(gone.top_m);
            keep.base_m = keep.base_m.min(gone.base_m);
            for (i, t) in self.tracks.iter_mut().enumerate() {
                t.id = i;
                t.below = t.below.and_then(|x| match x.cmp(&b) {
                    std::cmp::Ordering::Less => Some(x),
                    std::cmp::Ordering::Equal => (a != i).then_some(a),
                    std::cmp::Ordering::Greater => Some(x - 1),
                });
            }
            let views: Vec<&ViewParts> = self.views[..upto].iter().filter_map(|v| v.parts.as_ref()).collect();
            self.tracks[a].fit = fit_track(&self.tracks, a, &views, &self.opts.estimate, &self.plane_from_base);
        }
    }

    /// The fused estimate, with each object's point indices those of the view stamped `stamp_ns`
    /// (its masks and crops are cut from that view's images); `None` before the first view or for
    /// a stamp not held. Objects are numbered in track order; one that the view does not see has
    /// no indices.
    pub fn estimate_in(&self, stamp_ns: i64) -> Option<SceneEstimate> {
        let k = self.views.iter().position(|v| v.stamp_ns == stamp_ns)?;
        let plane = self.plane.clone()?;
        let parts = self.views[k].parts.as_ref()?;
        let fitted: Vec<&Track> = self.tracks.iter().filter(|t| t.fit.is_some()).collect();
        let number = |track: usize| fitted.iter().position(|t| t.id == track);
        let objects = fitted
            .iter()
            .enumerate()
            .filter_map(|(n, t)| {
                let mut e = t.fit.clone()?;
                e.id = n;
                e.supported_by = t.below.and_then(number);
                let mut indices: Vec<u32> = t.seen_in.get(&k).map_or(Vec::new(), |shares| {
                    shares.iter().flat_map(|s| s.members(parts).map(|i| parts.parts[s.part].indices[i])).collect()
                });
                indices.sort_unstable();
                e.indices = indices;
                Some(e)
            })
            .collect();
        Some(SceneEstimate { plane, plane_from_input: self.plane_from_base, objects, timing: Timing::default() })
    }

    /// The cloud of the view stamped `stamp_ns` (in the fused frame), when held.
    pub fn cloud_in(&self, stamp_ns: i64) -> Option<&PointCloud> {
        self.views.iter().find(|v| v.stamp_ns == stamp_ns).map(|v| &v.cloud)
    }

    /// [`Fusion::estimate_in`] the newest view.
    pub fn estimate(&self) -> Option<SceneEstimate> {
        self.estimate_in(self.views.last()?.stamp_ns)
    }

    /// Per object (in [`Fusion::estimate`]'s numbering), how many views saw it.
    pub fn views_per_object(&self) -> Vec<usize> {
        self.tracks.iter().filter(|t| t.fit.is_some()).map(|t| t.seen_in.len()).collect()
    }
}

/// Track `k` of `tracks` fitted on the points of the views (`views`: in stamp order) that saw it
/// and the free space of all of them; on the tracks standing on it too (its top, its contact
/// patches: [`carrier_points`]).
fn fit_track(
    tracks: &[Track],
    k: usize,
    views: &[&ViewParts],
    opts: &EstimateOptions,
    pfb: &DAffine3,
) -> Option<ObjectEstimate> {
    let track = &tracks[k];
    let own_points = track_points(track, views);
    let upper: Vec<(f64, Vec<DVec3>)> =
        tracks.iter().filter(|t| t.below == Some(k)).map(|t| (t.base_m, track_points(t, views))).collect();
    let above: Vec<(f64, &[DVec3])> = upper.iter().map(|(b, p)| (*b, &p[..])).collect();
    let (points, top_m) = carrier_points(&own_points, &above);
    let own: Vec<Vec<u32>> = (0..views.len())
        .map(|k| track.seen_in.get(&k).map_or(Vec::new(), |s| s.iter().map(|s| s.part as u32).collect()))
        .collect();
    let seen: Vec<(Seen<'_>, &[u32])> = views
        .iter()
        .zip(&own)
        .map(|(v, own)| {
            (Seen { sensor: v.sensor, rays: &v.rays, occluders: &v.occluders, index: Some(&v.ray_index) }, &own[..])
        })
        .collect();
    let report = fit_part(&points, track.base_m, top_m, &seen, opts)?;
    let mut e = object_estimate(track.id, &[], &report, pfb);
    e.points = own_points.len();
    Some(e)
}

/// A track's points in the views (`views`: in stamp order) that saw it, plane frame.
fn track_points(track: &Track, views: &[&ViewParts]) -> Vec<DVec3> {
    track
        .seen_in
        .iter()
        .filter(|(&k, _)| k < views.len())
        .flat_map(|(&k, shares)| {
            let v = views[k];
            shares.iter().flat_map(move |s| s.members(v).map(move |i| v.points[s.part][i]))
        })
        .collect()
}

/// `share` added to a view's shares of one track: with another share of the same part, the
/// union of their points.
fn merge_share(held: &mut Vec<Share>, share: Share) {
    let Some(same) = held.iter_mut().find(|h| h.part == share.part) else {
        held.push(share);
        return;
    };
    same.members = match (same.members.take(), share.members) {
        (Some(mut a), Some(b)) => {
            a.extend(b);
            a.sort_unstable();
            a.dedup();
            Some(a)
        }
        _ => None,
    };
}

/// One view segmented in the fused plane frame.
fn segment(cloud: &PointCloud, plane: &PlaneFit, pfb: &DAffine3, opts: &EstimateOptions) -> ViewParts {
    let work = decimated_valid(cloud, opts.decimate);
    let pts: Vec<Vec3> = work.iter().map(|&i| cloud.points[i as usize]).collect();
    view_parts(cloud, &work, &pts, &plane.plane, pfb, opts)
}

/// Footprint cells, hashed by a multiply (the cells are small integers: SipHash's defence against
/// chosen keys buys nothing here and cost a tenth of a fold).
type Cells = HashSet<(i32, i32), BuildHasherDefault<CellHasher>>;

/// [`Cells`]' hasher: each written integer folded in by a multiply-rotate (Fx-style).
#[derive(Debug, Default, Clone, Copy)]
struct CellHasher(u64);

impl Hasher for CellHasher {
    fn finish(&self) -> u64 {
        self.0
    }
    fn write(&mut self, bytes: &[u8]) {
        bytes.iter().for_each(|&b| self.write_u64(u64::from(b)));
    }
    fn write_i32(&mut self, v: i32) {
        self.write_u64(u64::from(v as u32));
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x51_7c_c1_b7_27_22_0a_95);
    }
}

/// The footprint cell (plane frame) of `p`.
fn cell_of(p: DVec3, cell_m: f64) -> (i32, i32) {
    let c: DVec2 = (p.truncate() / cell_m).floor();
    (c.x as i32, c.y as i32)
}

/// The footprint cells of `points`.
fn footprint_cells(points: &[DVec3], cell_m: f64) -> Cells {
    points.iter().map(|&p| cell_of(p, cell_m)).collect()
}

/// Two heights spans overlap by at least this to be one object's, m.
const MIN_HEIGHT_OVERLAP_M: f64 = 0.01;

/// The 2nd and 98th percentiles of the points' heights (a few flying pixels aside), m.
fn height_span(pts: &[DVec3]) -> (f64, f64) {
    let mut z: Vec<f64> = pts.iter().map(|p| p.z).filter(|z| z.is_finite()).collect();
    if z.is_empty() {
        return (0.0, 0.0);
    }
    let mut at = |q: f64| {
        let k = ((z.len() - 1) as f64 * q).round() as usize;
        *z.select_nth_unstable_by(k, f64::total_cmp).1
    };
    (at(0.02), at(0.98))
}

/// A part's points (`pts`) over several tracks (`over`) split between them: each point to the
/// track whose footprint holds its cell, the highest-based one it stands above when several do
/// (a stack seen as one part from this view), else to the one whose footprint's centre is
/// nearest among those it stands above. Tracks that get no point are left out.
fn split_part(pid: usize, pts: &[DVec3], over: &[usize], tracks: &[Track], cell_m: f64) -> Vec<(usize, Share)> {
    let centres: Vec<DVec2> = over
        .iter()
        .map(|&t| {
            let c = &tracks[t].cells;
            let sum = c.iter().fold(DVec2::ZERO, |s, &(x, y)| s + DVec2::new(f64::from(x), f64::from(y)));
            (sum / c.len().max(1) as f64 + 0.5) * cell_m
        })
        .collect();
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); over.len()];
    for (i, &p) in pts.iter().enumerate() {
        let c = cell_of(p, cell_m);
        let under = |j: &usize| tracks[over[*j]].base_m <= p.z + 0.005;
        let highest = |a: &usize, b: &usize| tracks[over[*a]].base_m.total_cmp(&tracks[over[*b]].base_m);
        let holder = (0..over.len()).filter(under).filter(|&j| tracks[over[j]].cells.contains(&c)).max_by(highest);
        let j = holder.or_else(|| {
            (0..over.len())
                .filter(under)
                .min_by(|&a, &b| centres[a].distance(p.truncate()).total_cmp(&centres[b].distance(p.truncate())))
        });
        members[j.unwrap_or(0)].push(i as u32);
    }
    over.iter()
        .zip(members)
        .filter(|(_, m)| !m.is_empty())
        .map(|(&t, m)| (t, Share { part: pid, members: Some(m) }))
        .collect()
}

/// The share of the smaller footprint that the other covers, each cell of `b` grown by one.
fn overlap_share(a: &Cells, b: &Cells) -> f64 {
    let grown = |c: &(i32, i32)| (-1..=1).any(|dx| (-1..=1).any(|dy| b.contains(&(c.0 + dx, c.1 + dy))));
    let hit = a.iter().filter(|c| grown(c)).count();
    hit as f64 / a.len().min(b.len()).max(1) as f64
}

mod split;
#[cfg(test)]
mod tests;
