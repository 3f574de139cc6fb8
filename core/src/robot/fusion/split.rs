//! A track that a later view sees as a stack: two objects merged into one cluster in the views
//! before (a carrier's top hidden, a flush tin) are split when a view shows one standing on the
//! other, at that view's support height, in every view that saw them.

use std::collections::BTreeMap;

use super::{cell_of, height_span, Cells, Share, Track, View};

/// Above a support, a point is the upper object's from this far up, m (the stack split's own
/// margin over a seen face is 7.5 mm, over an overhang's foot none).
const ABOVE_SUPPORT_M: f64 = 0.005;

/// The support is at least this far above the track's own base, m (the stack split's
/// `min_support_height_m`).
const MIN_SUPPORT_ABOVE_BASE_M: f64 = 0.03;

/// Where view `k`'s parts (their tracks in `track_of_part`, updated) stand one on another and
/// both are the same track, that track is split in two at the upper part's support: the points
/// of every view above it (and view `k`'s parts at or above it) become a new track standing on
/// the old one.
pub(super) fn split_stacked(
    tracks: &mut Vec<Track>,
    views: &[View],
    k: usize,
    track_of_part: &mut [Option<usize>],
    cell_m: f64,
) {
    let Some(parts) = views.get(k).and_then(|v| v.parts.as_ref()) else { return };
    for (pid, part) in parts.parts.iter().enumerate() {
        let (Some(t), Some(b)) = (track_of_part[pid], part.below.and_then(|b| track_of_part[b])) else { continue };
        let h = part.base_m;
        if t != b || h - tracks[t].base_m < MIN_SUPPORT_ABOVE_BASE_M {
            continue;
        }
        let new = tracks.len();
        let mut lower: BTreeMap<usize, Vec<Share>> = BTreeMap::new();
        let mut upper: BTreeMap<usize, Vec<Share>> = BTreeMap::new();
        let (mut lower_cells, mut upper_cells) = (Cells::default(), Cells::default());
        let (mut lower_top, mut upper_top) = (f64::NEG_INFINITY, f64::NEG_INFINITY);
        for (j, shares) in std::mem::take(&mut tracks[t].seen_in) {
            let Some(vp) = views.get(j).and_then(|v| v.parts.as_ref()) else { continue };
            for share in shares {
                let pts = &vp.points[share.part];
                // View `k` splits by its parts, the views before by height.
                let (up, down): (Vec<u32>, Vec<u32>) = if j == k {
                    let all: Vec<u32> = share.members(vp).map(|i| i as u32).collect();
                    if vp.parts[share.part].base_m >= h {
                        (all, Vec::new())
                    } else {
                        (Vec::new(), all)
                    }
                } else {
                    share.members(vp).map(|i| i as u32).partition(|&i| pts[i as usize].z > h + ABOVE_SUPPORT_M)
                };
                for (members, seen, cells, top) in [
                    (up, &mut upper, &mut upper_cells, &mut upper_top),
                    (down, &mut lower, &mut lower_cells, &mut lower_top),
                ] {
                    if members.is_empty() {
                        continue;
                    }
                    let own: Vec<_> = members.iter().map(|&i| pts[i as usize]).collect();
                    cells.extend(own.iter().map(|&p| cell_of(p, cell_m)));
                    *top = top.max(height_span(&own).1);
                    seen.entry(j).or_default().push(Share { part: share.part, members: Some(members) });
                }
            }
        }
        if upper.is_empty() || lower.is_empty() {
            // Nothing of it on one side after all: left as it was.
            let mut back = lower;
            back.extend(upper);
            tracks[t].seen_in = back;
            continue;
        }
        for other in tracks.iter_mut().filter(|o| o.below == Some(t) && o.base_m >= h) {
            other.below = Some(new);
        }
        let old = &mut tracks[t];
        let upper_track = Track {
            id: new,
            seen_in: upper,
            cells: upper_cells,
            base_m: h,
            top_m: upper_top.max(h),
            below: Some(t),
            fit: None,
        };
        old.seen_in = lower;
        old.cells = lower_cells;
        old.top_m = lower_top;
        tracks.push(upper_track);
        for (q, p) in parts.parts.iter().enumerate() {
            if track_of_part[q] == Some(t) && p.base_m >= h {
                track_of_part[q] = Some(new);
            }
        }
    }
}
