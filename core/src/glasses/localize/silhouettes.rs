//! The objects' outlines in the glasses frame: how far the gaze is from each, and how they
//! cover the frame's objects.

use glam::{DAffine3, DVec2};
use serde::{Deserialize, Serialize};

use crate::base::camera::CameraModel;
use crate::robot::superquadric::Superquadric;

use super::blobs::*;

/// How the gaze relates to one object, given the glasses' pose.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct GazeGeometry {
    /// The object's index in the input.
    pub object: usize,
    /// Distance from the gaze to the projected outline of the superquadric, px (0 inside it).
    pub distance_px: f64,
    /// Distance from the gaze to the centroid of the object's visible part, px.
    pub centre_distance_px: f64,
    /// That centroid, px.
    pub centre_px: [f64; 2],
    /// RMS distance of the visible part's pixels from their centroid, px (its size in the image).
    pub spread_px: f64,
    /// Distance from the camera to the object's centre, m.
    pub range_m: f64,
}

/// For each superquadric (`base`), how far the gaze pixel is from the part of it the glasses at
/// `base_from_camera` see: its projected silhouette less the objects in front of it (per-pixel
/// depth order), 0 on it. Objects hidden or out of view get no entry.
pub fn gaze_geometry(
    camera: &CameraModel,
    base_from_camera: &DAffine3,
    gaze_px: DVec2,
    objects: &[Superquadric],
) -> Vec<GazeGeometry> {
    let camera_from_base = base_from_camera.inverse();
    let listed: Vec<(usize, Superquadric)> = objects.iter().copied().enumerate().collect();
    let opts = crate::robot::project::MaskOptions {
        mode: crate::robot::project::MaskMode::Projection,
        order: crate::robot::project::DepthOrder::PerPixel,
        eta_steps: 12,
        omega_steps: 24,
        margin_px: 0,
        ..crate::robot::project::MaskOptions::default()
    };
    let Ok(masks) = crate::robot::project::object_masks(&listed, camera, &camera_from_base, None, &opts) else {
        return Vec::new();
    };
    masks
        .iter()
        .filter(|m| m.visible_px > 0)
        .map(|m| {
            let b = m.crop_box_px;
            let bw = (b.u1 - b.u0) as usize;
            let (mut d2, mut sum, mut sum_sq, mut n) = (f64::INFINITY, DVec2::ZERO, 0.0, 0.0);
            for (i, _) in m.mask.iter().enumerate().filter(|(_, &on)| on) {
                let p = DVec2::new((b.u0 as usize + i % bw) as f64, (b.v0 as usize + i / bw) as f64);
                d2 = d2.min(p.distance_squared(gaze_px));
                sum += p;
                sum_sq += p.length_squared();
                n += 1.0;
            }
            let centroid = sum / n;
            GazeGeometry {
                object: m.id,
                distance_px: d2.sqrt(),
                centre_distance_px: centroid.distance(gaze_px),
                centre_px: centroid.to_array(),
                spread_px: (sum_sq / n - centroid.length_squared()).max(0.0).sqrt(),
                range_m: camera_from_base.transform_point3(objects[m.id].center_m).length(),
            }
        })
        .collect()
}

/// How well the robot's objects, seen from a pose, cover the objects of the glasses frame:
/// the convex outlines of the projected superquadrics ([`crate::robot::project::silhouette_outline`])
/// against the cells of a [`BlobMap`]. A pose that lands every object's centre on a blob can
/// still put a box where only its lid is seen; this measures the whole shapes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SilhouetteFit {
    /// Share of the outlines' cells in the frame that the object mask holds (0 without any).
    pub precision: f64,
    /// Share of the blobs' cells inside some outline (0 without blobs).
    pub recall: f64,
    /// Their harmonic mean.
    pub f1: f64,
}

/// [`SilhouetteFit`] of the superquadrics `objects` (`base`) seen by `camera` at
/// `base_from_camera`. All zero for an empty map or no object in view.
pub fn silhouette_fit(
    camera: &CameraModel,
    base_from_camera: &DAffine3,
    objects: &[Superquadric],
    map: &BlobMap,
) -> SilhouetteFit {
    let (w, h) = (map.width as usize, map.height as usize);
    if w == 0 || h == 0 || map.mask.len() != w * h || map.blob_cells.len() != w * h {
        return SilhouetteFit::default();
    }
    let camera_from_base = base_from_camera.inverse();
    let step = f64::from(map.step.max(1));
    let mut covered = vec![false; w * h];
    for sq in objects {
        let hull: Vec<DVec2> = crate::robot::project::silhouette_outline(sq, camera, &camera_from_base, 8)
            .iter()
            .map(|p| *p / step)
            .collect();
        fill_convex(&hull, w, h, &mut covered);
    }
    let (mut outline, mut on_mask, mut blob, mut blob_hit) = (0usize, 0usize, 0usize, 0usize);
    for ((&c, &m), &b) in covered.iter().zip(&map.mask).zip(&map.blob_cells) {
        outline += usize::from(c);
        on_mask += usize::from(c && m);
        blob += usize::from(b);
        blob_hit += usize::from(b && c);
    }
    let share = |a: usize, b: usize| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    let (precision, recall) = (share(on_mask, outline), share(blob_hit, blob));
    let f1 = if precision + recall > 0.0 { 2.0 * precision * recall / (precision + recall) } else { 0.0 };
    SilhouetteFit { precision, recall, f1 }
}

/// Set the cells (centres at integer coordinates) inside the convex polygon `hull` (cells).
pub(super) fn fill_convex(hull: &[DVec2], w: usize, h: usize, cells: &mut [bool]) {
    if hull.len() < 3 || hull.iter().any(|p| !p.is_finite()) {
        return;
    }
    let (lo, hi) = hull.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.y), b.max(p.y)));
    let (v0, v1) = (lo.ceil().max(0.0), hi.floor().min(h as f64 - 1.0));
    if v0 > v1 {
        return;
    }
    for v in v0 as usize..=v1 as usize {
        let y = v as f64;
        let (mut a, mut b) = (f64::INFINITY, f64::NEG_INFINITY);
        for (k, p) in hull.iter().enumerate() {
            let q = hull[(k + 1) % hull.len()];
            if (p.y - y) * (q.y - y) > 0.0 {
                continue;
            }
            let x = if (q.y - p.y).abs() < 1e-12 {
                a = a.min(p.x.min(q.x));
                p.x.max(q.x)
            } else {
                p.x + (y - p.y) / (q.y - p.y) * (q.x - p.x)
            };
            a = a.min(x);
            b = b.max(x);
        }
        let (u0, u1) = (a.ceil().max(0.0), b.floor().min(w as f64 - 1.0));
        if u0 > u1 {
            continue;
        }
        cells[v * w + u0 as usize..=v * w + u1 as usize].fill(true);
    }
}
