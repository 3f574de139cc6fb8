//! Gaze snapping (ours, beyond the paper): when the measured gaze lands on the table beside an
//! object, the glasses crop is centred on that object instead.
//!
//! Eye trackers are off by a few degrees (Pupil Invisible: a per-wearer offset of about 0.5-3°
//! plus a per-fixation error), which at arm's length is a jam jar's width. On generated
//! occlusion200 scenes about four trials in ten have the measured gaze on the table, not on the
//! target; the crop then sits off-centre and the match is worse. The robot's table-colour model
//! ([`crate::robot::background::TableColourModel::foreground`]) says which pixels of the glasses image are
//! not table; the nearest such blob within a radius of the gaze is what the wearer looked at.
//!
//! The snap is geometric only: it never moves a gaze that is already on an object blob, and it
//! ignores specks (too small: a shadow's edge, a highlight) and the room behind the table (too
//! large a share of the region); a gaze on either is snapped like one on the table.

use glam::DVec2;

use crate::base::image::RgbImage;
use crate::base::image::{components, NONE};
use crate::robot::background::TableColourModel;

/// Options of [`snap_gaze`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SnapOptions {
    /// Snap only to a blob within this of the gaze, px (0: snapping off).
    pub radius_px: u32,
    /// Blobs smaller than this are noise, px.
    pub min_area_px: u32,
    /// Blobs covering more than this share of the region are the room, not an object.
    pub max_area_fraction: f32,
    /// The snapped point is the centroid of the blob's pixels within this of its pixel nearest to
    /// the gaze, px (so a long blob, or two objects touching in the image, pull it only locally).
    pub local_px: u32,
}

impl Default for SnapOptions {
    fn default() -> Self {
        Self { radius_px: 0, min_area_px: 60, max_area_fraction: 0.4, local_px: 24 }
    }
}

impl SnapOptions {
    /// Whether snapping is on.
    pub fn enabled(&self) -> bool {
        self.radius_px > 0
    }
    /// How far a snapped crop's centre can be from the gaze, px: a region of `side + 2 * reach`
    /// around the gaze holds every crop snapping can cut (0 when off).
    pub fn reach_px(&self) -> u32 {
        if self.enabled() {
            self.radius_px + self.local_px + 1
        } else {
            0
        }
    }
}

/// What [`snap_gaze`] did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Snap {
    /// The gaze is on an object blob (or snapping is off, or the input is unusable): kept.
    Kept,
    /// No object blob within the radius: kept.
    NothingNear,
    /// Moved onto a blob.
    Moved {
        /// The new point (region pixel coordinates).
        to: DVec2,
        /// Distance from the gaze to the blob's nearest pixel, px.
        distance_px: f32,
    },
}

impl Snap {
    /// The point to centre on: the snapped one, or `gaze`.
    pub fn point(&self, gaze: DVec2) -> DVec2 {
        match *self {
            Snap::Moved { to, .. } => to,
            _ => gaze,
        }
    }
}

/// Snap `gaze` (pixel coordinates in the region) onto the nearest object blob of `foreground`
/// (`width x height`, row-major, `true` = not table). Errors never: a mask of the wrong length,
/// a gaze outside the region or non-finite, or snapping off give [`Snap::Kept`].
pub fn snap_gaze(foreground: &[bool], width: u32, height: u32, gaze: DVec2, opts: &SnapOptions) -> Snap {
    let (w, h) = (width as usize, height as usize);
    if !opts.enabled() || foreground.len() != w * h || w == 0 || h == 0 || !gaze.is_finite() {
        return Snap::Kept;
    }
    let (gu, gv) = (gaze.x.round(), gaze.y.round());
    if gu < 0.0 || gv < 0.0 || gu >= w as f64 || gv >= h as f64 {
        return Snap::Kept;
    }
    let (gu, gv) = (gu as usize, gv as usize);
    let (labels, areas) = components(foreground, w, h);
    let max_area = (opts.max_area_fraction.clamp(0.0, 1.0) * (w * h) as f32) as usize;
    let is_object = |l: u32| {
        let a = areas[l as usize];
        a >= opts.min_area_px as usize && a <= max_area
    };
    let at_gaze = labels[gv * w + gu];
    if at_gaze != NONE && is_object(at_gaze) {
        return Snap::Kept;
    }
    let r = opts.radius_px as i64;
    let window = |cu: usize, cv: usize, r: i64| {
        let u0 = (cu as i64 - r).max(0) as usize;
        let u1 = ((cu as i64 + r) as usize).min(w - 1);
        let v0 = (cv as i64 - r).max(0) as usize;
        let v1 = ((cv as i64 + r) as usize).min(h - 1);
        (v0..=v1).flat_map(move |v| (u0..=u1).map(move |u| (u, v)))
    };
    let d2 = |u: usize, v: usize, cu: usize, cv: usize| {
        let (du, dv) = (u as i64 - cu as i64, v as i64 - cv as i64);
        du * du + dv * dv
    };
    let nearest = window(gu, gv, r)
        .filter(|&(u, v)| labels[v * w + u] != NONE && is_object(labels[v * w + u]))
        .map(|(u, v)| (d2(u, v, gu, gv), u, v))
        .filter(|&(d, _, _)| d <= r * r)
        .min();
    let Some((d, nu, nv)) = nearest else { return Snap::NothingNear };
    let label = labels[nv * w + nu];
    let l = i64::from(opts.local_px.max(1));
    let (mut su, mut sv, mut n) = (0.0, 0.0, 0.0);
    for (u, v) in window(nu, nv, l).filter(|&(u, v)| labels[v * w + u] == label && d2(u, v, nu, nv) <= l * l) {
        su += u as f64;
        sv += v as f64;
        n += 1.0;
    }
    Snap::Moved { to: DVec2::new(su / n, sv / n), distance_px: (d as f64).sqrt() as f32 }
}

/// Snap `gaze` (full-image pixels) inside `region`, a part of the frame whose top-left pixel is
/// `origin` in it, with the robot's table colours; [`Snap::Moved::to`] is in full-image pixels.
pub fn snap_in_region(
    region: &RgbImage,
    origin: [u32; 2],
    gaze: DVec2,
    model: &TableColourModel,
    opts: &SnapOptions,
) -> Snap {
    if !opts.enabled() {
        return Snap::Kept;
    }
    let o = DVec2::new(f64::from(origin[0]), f64::from(origin[1]));
    // The raw mask: the embedders' fallback (all foreground when under MIN_FOREGROUND of the
    // crop is) would hide a lone small object in a wide region of table.
    let fg = model.foreground(region, 0.0);
    match snap_gaze(&fg, region.width_px, region.height_px, gaze - o, opts) {
        Snap::Moved { to, distance_px } => Snap::Moved { to: to + o, distance_px },
        other => other,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A `w x h` mask with filled axis-aligned rectangles `[u0, u1) x [v0, v1)`.
    fn mask(w: usize, h: usize, rects: &[(usize, usize, usize, usize)]) -> Vec<bool> {
        let mut m = vec![false; w * h];
        for &(u0, u1, v0, v1) in rects {
            for v in v0..v1 {
                for u in u0..u1 {
                    m[v * w + u] = true;
                }
            }
        }
        m
    }

    fn on() -> SnapOptions {
        SnapOptions { radius_px: 40, ..SnapOptions::default() }
    }

    #[test]
    fn a_gaze_beside_an_object_moves_onto_it() {
        // A 20 x 30 object at u 100..120, v 50..80; the gaze 15 px to its left.
        let m = mask(200, 200, &[(100, 120, 50, 80)]);
        let Snap::Moved { to, distance_px } = snap_gaze(&m, 200, 200, DVec2::new(85.0, 65.0), &on()) else {
            panic!("expected a snap")
        };
        assert!((distance_px - 15.0).abs() < 1e-3, "{distance_px}");
        assert!((100.0..120.0).contains(&to.x) && (50.0..80.0).contains(&to.y), "{to}");
    }

    #[test]
    fn the_nearer_of_two_objects_wins_and_far_ones_are_ignored() {
        let m = mask(200, 200, &[(100, 120, 50, 80), (40, 60, 50, 80)]);
        // 70 is 10 px from the left object's edge (59) and 30 from the right one's (100).
        let s = snap_gaze(&m, 200, 200, DVec2::new(69.0, 65.0), &on());
        assert!(matches!(s, Snap::Moved { to, .. } if to.x < 60.0), "{s:?}");
        // Beyond the radius: nothing.
        let far = snap_gaze(&m, 200, 200, DVec2::new(180.0, 180.0), &on());
        assert_eq!(far, Snap::NothingNear);
    }

    #[test]
    fn on_an_object_off_specks_and_the_room_it_stays() {
        let m = mask(200, 200, &[(100, 120, 50, 80)]);
        assert_eq!(snap_gaze(&m, 200, 200, DVec2::new(110.0, 60.0), &on()), Snap::Kept);
        // Off by default, and for bad input.
        let off = SnapOptions::default();
        assert_eq!(snap_gaze(&m, 200, 200, DVec2::new(85.0, 65.0), &off), Snap::Kept);
        assert_eq!(snap_gaze(&m, 200, 200, DVec2::new(f64::NAN, 65.0), &on()), Snap::Kept);
        assert_eq!(snap_gaze(&m, 200, 200, DVec2::new(-5.0, 65.0), &on()), Snap::Kept);
        assert_eq!(snap_gaze(&m[1..], 200, 200, DVec2::new(85.0, 65.0), &on()), Snap::Kept);
        // A 5 x 5 speck is noise; the room (top half of the region) is too large to be an object.
        let m = mask(200, 200, &[(90, 95, 60, 65), (0, 200, 0, 100)]);
        assert_eq!(snap_gaze(&m, 200, 200, DVec2::new(80.0, 130.0), &on()), Snap::NothingNear);
        // A gaze on the speck or on the room is snapped like one on the table.
        let m = mask(200, 200, &[(90, 95, 140, 145), (0, 200, 0, 100), (100, 120, 150, 180)]);
        let s = snap_gaze(&m, 200, 200, DVec2::new(92.0, 142.0), &on());
        assert!(matches!(s, Snap::Moved { to, .. } if to.x >= 100.0 && to.y >= 150.0), "{s:?}");
        assert_eq!(snap_gaze(&m, 200, 200, DVec2::new(20.0, 20.0), &on()), Snap::NothingNear);
    }

    #[test]
    fn a_long_blob_pulls_only_locally() {
        // A 160 px long horizontal bar; the gaze below its left end.
        let m = mask(200, 200, &[(20, 180, 100, 110)]);
        let s = snap_gaze(&m, 200, 200, DVec2::new(25.0, 125.0), &on());
        let Snap::Moved { to, .. } = s else { panic!("{s:?}") };
        assert!(to.x < 50.0 && (100.0..110.0).contains(&to.y), "{to}");
        assert_eq!(s.point(DVec2::ZERO), to);
        assert_eq!(Snap::Kept.point(DVec2::ONE), DVec2::ONE);
    }
}
