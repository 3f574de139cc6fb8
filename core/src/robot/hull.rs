//! 2D convex hulls, minimum-area rectangles and the paper's hull extrusion (§4.1).
//!
//! 2D points are table-plane coordinates (metres) in the plane frame of [`crate::robot::estimate`].

use glam::{DVec2, DVec3};

/// Convex hull, counter-clockwise, without repeated or collinear points (Andrew's monotone chain).
/// NaN points are dropped; fewer than three distinct points give those points.
pub fn convex_hull(points: &[DVec2]) -> Vec<DVec2> {
    let mut pts = akl_toussaint(points);
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: DVec2, a: DVec2, b: DVec2| (a - o).perp_dot(b - o);
    let mut hull: Vec<DVec2> = Vec::with_capacity(2 * pts.len());
    for &p in &pts {
        while hull.len() >= 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
            hull.pop();
        }
        hull.push(p);
    }
    let lower = hull.len() + 1;
    for &p in pts.iter().rev().skip(1) {
        while hull.len() >= lower && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
            hull.pop();
        }
        hull.push(p);
    }
    hull.pop();
    hull
}

/// The finite points that may be hull vertices: those not strictly inside the octagon of the
/// extreme points in eight directions (Akl & Toussaint 1978). Dense clouds lose almost all their
/// points here, so the sort that follows is short.
fn akl_toussaint(points: &[DVec2]) -> Vec<DVec2> {
    const DIRS: [DVec2; 8] = [
        DVec2::new(1.0, 0.0),
        DVec2::new(1.0, 1.0),
        DVec2::new(0.0, 1.0),
        DVec2::new(-1.0, 1.0),
        DVec2::new(-1.0, 0.0),
        DVec2::new(-1.0, -1.0),
        DVec2::new(0.0, -1.0),
        DVec2::new(1.0, -1.0),
    ];
    let finite = || points.iter().copied().filter(|p| p.is_finite());
    let mut ext = [DVec2::NAN; 8];
    let mut best = [f64::NEG_INFINITY; 8];
    for p in finite() {
        for k in 0..8 {
            let v = DIRS[k].dot(p);
            if v > best[k] {
                best[k] = v;
                ext[k] = p;
            }
        }
    }
    if !best[0].is_finite() {
        return Vec::new();
    }
    let mut poly: Vec<DVec2> = ext.to_vec();
    poly.dedup();
    if poly.len() > 1 && poly.first() == poly.last() {
        poly.pop();
    }
    if poly.len() < 3 {
        return finite().collect();
    }
    // The extremes in angular order form a convex polygon (counter-clockwise); keep points on or
    // outside any of its edges.
    finite()
        .filter(|&p| (0..poly.len()).any(|i| (poly[(i + 1) % poly.len()] - poly[i]).perp_dot(p - poly[i]) <= 0.0))
        .collect()
}

/// Whether `p` lies inside the counter-clockwise convex polygon `poly` or within `margin_m` of
/// its outline; false for a polygon of fewer than 3 corners.
pub fn within_convex(poly: &[DVec2], p: DVec2, margin_m: f64) -> bool {
    let n = poly.len();
    if n < 3 {
        return false;
    }
    let inside = (0..n).all(|k| (poly[(k + 1) % n] - poly[k]).perp_dot(p - poly[k]) >= 0.0);
    inside
        || (0..n).any(|k| {
            let (a, b) = (poly[k], poly[(k + 1) % n]);
            let ab = b - a;
            let t =
                if ab.length_squared() > 0.0 { ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0) } else { 0.0 };
            (a + ab * t).distance(p) <= margin_m
        })
}

/// Area of a simple polygon (positive when counter-clockwise), m².
pub fn polygon_area(poly: &[DVec2]) -> f64 {
    let n = poly.len();
    (0..n).map(|i| poly[i].perp_dot(poly[(i + 1) % n])).sum::<f64>() * 0.5
}

/// A rectangle on the plane.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    /// Centre, m.
    pub center: DVec2,
    /// Half side lengths along the rectangle's own axes, m (`half.x >= half.y`).
    pub half: DVec2,
    /// Angle of the long axis from the plane's x axis, radians in `[0, pi)`.
    pub angle_rad: f64,
}

/// Minimum-area enclosing rectangle of a convex hull (rotating calipers over the hull's edges).
/// `None` for an empty hull.
pub fn min_area_rect(hull: &[DVec2]) -> Option<Rect> {
    match hull.len() {
        0 => return None,
        1 => return Some(Rect { center: hull[0], half: DVec2::ZERO, angle_rad: 0.0 }),
        _ => {}
    }
    let mut best: Option<(f64, Rect)> = None;
    for i in 0..hull.len() {
        let Some(dir) = (hull[(i + 1) % hull.len()] - hull[i]).try_normalize() else {
            continue;
        };
        let nrm = dir.perp();
        let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
        for p in hull {
            let q = DVec2::new(p.dot(dir), p.dot(nrm));
            lo = lo.min(q);
            hi = hi.max(q);
        }
        let area = (hi.x - lo.x) * (hi.y - lo.y);
        if best.as_ref().is_none_or(|(a, _)| area < *a - 1e-15) {
            let mid = (lo + hi) * 0.5;
            let center = dir * mid.x + nrm * mid.y;
            let mut half = (hi - lo) * 0.5;
            let mut angle = dir.y.atan2(dir.x);
            if half.y > half.x {
                half = DVec2::new(half.y, half.x);
                angle += std::f64::consts::FRAC_PI_2;
            }
            best = Some((area, Rect { center, half, angle_rad: angle.rem_euclid(std::f64::consts::PI) }));
        }
    }
    best.map(|(_, r)| r)
}

/// Options of the paper's hull extrusion.
#[derive(Debug, Clone)]
pub struct ExtrusionOptions {
    /// Vertical spacing of the wall points, m.
    pub wall_step_m: f64,
    /// Spacing of points along the hull's edges, m.
    pub edge_step_m: f64,
    /// Scale factors (< 1) of the hull copies that fill the top and the base.
    pub cap_scales: Vec<f64>,
}

impl Default for ExtrusionOptions {
    fn default() -> Self {
        Self { wall_step_m: 0.01, edge_step_m: 0.01, cap_scales: vec![0.8, 0.6, 0.4, 0.2] }
    }
}

/// The paper's occlusion reconstruction (§4.1): the cluster's 2D hull extruded from the table
/// (`z = 0`) to `top_m`, plus top and base caps made of copies of the hull scaled about its centroid
/// by factors below 1. Points in the plane frame (z up from the table), metres.
pub fn extrude_hull(hull: &[DVec2], top_m: f64, opts: &ExtrusionOptions) -> Vec<DVec3> {
    let mut out = Vec::new();
    if hull.is_empty() || !(top_m.is_finite() && top_m > 0.0) {
        return out;
    }
    let mut ring = Vec::new();
    for i in 0..hull.len() {
        let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
        let steps = ((b - a).length() / opts.edge_step_m.max(1e-4)).ceil().max(1.0) as usize;
        for s in 0..steps {
            ring.push(a.lerp(b, s as f64 / steps as f64));
        }
    }
    let levels = (top_m / opts.wall_step_m.max(1e-4)).ceil().max(1.0) as usize;
    for l in 0..=levels {
        let z = top_m * l as f64 / levels as f64;
        out.extend(ring.iter().map(|p| p.extend(z)));
    }
    let centroid = hull.iter().copied().sum::<DVec2>() / hull.len() as f64;
    for &s in &opts.cap_scales {
        for p in &ring {
            let q = centroid + (*p - centroid) * s;
            out.push(q.extend(0.0));
            out.push(q.extend(top_m));
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_a_square_with_interior_points() {
        let mut pts = vec![DVec2::new(0.0, 0.0), DVec2::new(1.0, 0.0), DVec2::new(1.0, 1.0), DVec2::new(0.0, 1.0)];
        pts.extend([DVec2::new(0.5, 0.5), DVec2::new(0.5, 0.0), DVec2::new(0.2, 0.7), DVec2::NAN]);
        let h = convex_hull(&pts);
        assert_eq!(h.len(), 4);
        assert!((polygon_area(&h) - 1.0).abs() < 1e-12);
        assert_eq!(convex_hull(&[DVec2::ONE, DVec2::ONE]).len(), 1);
    }

    #[test]
    fn min_area_rect_of_a_rotated_rectangle() {
        let a = 0.6f64;
        let (c, s) = (a.cos(), a.sin());
        let rot = |x: f64, y: f64| DVec2::new(c * x - s * y + 0.3, s * x + c * y - 0.1);
        let pts: Vec<DVec2> = [(-0.1, -0.03), (0.1, -0.03), (0.1, 0.03), (-0.1, 0.03), (0.0, 0.01)]
            .iter()
            .map(|&(x, y)| rot(x, y))
            .collect();
        let r = min_area_rect(&convex_hull(&pts)).expect("rect");
        assert!((r.half - DVec2::new(0.1, 0.03)).length() < 1e-12);
        assert!((r.angle_rad - a).abs() < 1e-12);
        assert!((r.center - DVec2::new(0.3, -0.1)).length() < 1e-12);
    }

    #[test]
    fn extrusion_spans_table_to_top_inside_the_hull() {
        let hull =
            convex_hull(&[DVec2::new(0.0, 0.0), DVec2::new(0.1, 0.0), DVec2::new(0.1, 0.05), DVec2::new(0.0, 0.05)]);
        let pts = extrude_hull(&hull, 0.2, &ExtrusionOptions::default());
        assert!(pts.iter().all(|p| (-1e-12..=0.2 + 1e-12).contains(&p.z)));
        assert!(pts.iter().all(|p| p.x >= -1e-12 && p.x <= 0.1 + 1e-12 && p.y >= -1e-12 && p.y <= 0.05 + 1e-12));
        assert!(pts.iter().any(|p| p.z == 0.0) && pts.iter().any(|p| p.z == 0.2));
        assert!(extrude_hull(&hull, f64::NAN, &ExtrusionOptions::default()).is_empty());
    }
}
