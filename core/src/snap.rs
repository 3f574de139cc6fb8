//! Gaze snapping (ours, beyond the paper): when the measured gaze lands on the table beside an
//! object, the glasses crop is centred on that object instead.
//!
//! Eye trackers are off by a few degrees (Pupil Invisible: a per-wearer offset of about 0.5-3°
//! plus a per-fixation error), which at arm's length is a jam jar's width. On generated
//! occlusion200 scenes about four trials in ten have the measured gaze on the table, not on the
//! target; the crop then sits off-centre and the match is worse. The robot's table-colour model
//! ([`crate::embed::TableColourModel::foreground`]) says which pixels of the glasses image are
//! not table; the nearest such blob within a radius of the gaze is what the wearer looked at.
//!
//! The snap is geometric only: it never moves a gaze that is already on an object blob, and it
//! ignores specks (too small: a shadow's edge, a highlight) and the room behind the table (too
//! large a share of the region); a gaze on either is snapped like one on the table.

use glam::DVec2;

use crate::embed::TableColourModel;
use crate::project::RgbImage;
use crate::trigger::{glasses_crop, glasses_crop_box, GlassesCrop};
use crate::Result;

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

/// The `side_px` glasses crop of `frame` around `gaze`, snapped onto the nearest object when
/// snapping is on and the robot's table colours are known (`model`); the crop keeps the measured
/// gaze in [`GlassesCrop::gaze_px`] and says where it was cut in its box. Errors as
/// [`glasses_crop_box`] (gaze outside the frame).
pub fn snapped_glasses_crop(
    frame: &RgbImage,
    stamp_ns: i64,
    gaze: DVec2,
    side_px: u32,
    model: Option<&TableColourModel>,
    opts: &SnapOptions,
) -> Result<(GlassesCrop, Snap)> {
    let (w, h) = (frame.width_px, frame.height_px);
    let snap = match model.filter(|_| opts.enabled()) {
        Some(m) => {
            let wide = glasses_crop_box(w, h, gaze, side_px + 2 * opts.reach_px())?;
            snap_in_region(&frame.cut(wide, |_, _| true), [wide.u0, wide.v0], gaze, m, opts)
        }
        None => Snap::Kept,
    };
    let mut crop = glasses_crop(frame, stamp_ns, snap.point(gaze), side_px)?;
    crop.gaze_px = [gaze.x as f32, gaze.y as f32];
    Ok((crop, snap))
}

pub(crate) const NONE: u32 = u32::MAX;

/// 4-connected components of `mask`: (label per pixel, [`NONE`] off the mask; area per label).
pub(crate) fn components(mask: &[bool], w: usize, h: usize) -> (Vec<u32>, Vec<usize>) {
    let mut labels = vec![NONE; mask.len()];
    let mut areas = Vec::new();
    let mut stack = Vec::new();
    for start in 0..mask.len() {
        if !mask[start] || labels[start] != NONE {
            continue;
        }
        let label = areas.len() as u32;
        let mut area = 0;
        labels[start] = label;
        stack.push(start);
        while let Some(i) = stack.pop() {
            area += 1;
            let (u, v) = (i % w, i / w);
            let mut visit = |j: usize| {
                if mask[j] && labels[j] == NONE {
                    labels[j] = label;
                    stack.push(j);
                }
            };
            if u > 0 {
                visit(i - 1);
            }
            if u + 1 < w {
                visit(i + 1);
            }
            if v > 0 {
                visit(i - w);
            }
            if v + 1 < h {
                visit(i + w);
            }
        }
        areas.push(area);
    }
    (labels, areas)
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
    fn a_frame_crop_is_recentred_on_the_object_beside_the_gaze() {
        const TABLE: [u8; 3] = [150, 100, 60];
        const RED: [u8; 3] = [200, 30, 30];
        let robot = RgbImage::new(40, 10, (0..400).flat_map(|i| if i % 40 < 20 { TABLE } else { RED }).collect())
            .expect("robot");
        let model = TableColourModel::learn(&robot, |i| Some(i % 40 < 20)).expect("model");
        // A 400 x 300 frame of table with a 30 x 30 red object at u 200..230, v 100..130.
        let frame = RgbImage::new(
            400,
            300,
            (0..400 * 300)
                .flat_map(|i| {
                    let (u, v) = (i % 400, i / 400);
                    if (200..230).contains(&u) && (100..130).contains(&v) {
                        RED
                    } else {
                        TABLE
                    }
                })
                .collect(),
        )
        .expect("frame");
        let gaze = DVec2::new(185.0, 115.0);
        let opts = SnapOptions { radius_px: 30, ..SnapOptions::default() };
        let (crop, snap) = snapped_glasses_crop(&frame, 7, gaze, 64, Some(&model), &opts).expect("crop");
        let Snap::Moved { to, distance_px } = snap else { panic!("{snap:?}") };
        assert!((distance_px - 15.0).abs() < 1e-3 && (200.0..230.0).contains(&to.x), "{snap:?}");
        // Centred on the snapped point, not the gaze; the measured gaze is kept.
        assert_eq!((crop.box_px.u1 - crop.box_px.u0, crop.box_px.v1 - crop.box_px.v0), (64, 64));
        assert!((f64::from(crop.box_px.u0 + 32) - to.x).abs() <= 1.0, "{:?}", crop.box_px);
        assert_eq!(crop.gaze_px, [185.0, 115.0]);
        assert_eq!((crop.image.width_px, crop.stamp_ns), (64, 7));
        // Without a model, or off, the plain crop around the gaze.
        let (plain, kept) = snapped_glasses_crop(&frame, 7, gaze, 64, None, &opts).expect("plain");
        assert_eq!((kept, plain.box_px.u0), (Snap::Kept, 185 - 32));
        let off = SnapOptions::default();
        assert_eq!(snapped_glasses_crop(&frame, 7, gaze, 64, Some(&model), &off).expect("off").1, Snap::Kept);
        // Outside the frame: the crop's own error.
        assert!(snapped_glasses_crop(&frame, 7, DVec2::new(500.0, 5.0), 64, Some(&model), &opts).is_err());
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
