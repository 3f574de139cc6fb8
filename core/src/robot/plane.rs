//! Table plane: RANSAC on three-point hypotheses, least-squares refinement, oriented normal.
//!
//! The plane is `normal · p + offset_m = 0` with a unit `normal` pointing to the side of the sensor
//! (the camera looks down at the table), so `height_m(p) = normal · p + offset_m` is the height of
//! `p` above the table. No table height or camera tilt is assumed.

use glam::{DMat3, DVec3, Vec3};
use serde::Serialize;

use crate::base::linalg::sym_eigen3;
use crate::base::rng::SplitMix64;
use crate::{Error, Result};

/// An oriented plane `normal · p + offset_m = 0`, in the cloud's frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Plane {
    /// Unit normal, pointing to the sensor's side.
    pub normal: Vec3,
    /// Offset, metres.
    pub offset_m: f32,
}

impl Plane {
    /// Signed height of `p` above the plane, metres (positive on the sensor's side).
    pub fn height_m(&self, p: Vec3) -> f32 {
        self.normal.dot(p) + self.offset_m
    }
}

/// RANSAC options. Defaults suit Kinect-class sensors at 0.5-2 m.
#[derive(Debug, Clone)]
pub struct PlaneOptions {
    /// Inlier distance, metres (PCL's tabletop examples use 1-2 cm for Kinect-class noise).
    pub distance_threshold_m: f32,
    /// Most hypotheses.
    pub max_iterations: usize,
    /// Stop once the chance of having missed a better plane falls below `1 - confidence`.
    pub confidence: f64,
    /// Hypotheses are scored on this many random points (then refined on all points).
    pub score_sample: usize,
    /// Smallest inlier count accepted, as a fraction of the valid points.
    pub min_inlier_fraction: f32,
    /// When set, only planes whose normal is within `max_tilt_rad` of this direction are accepted
    /// (use the frame's up, `+z` in `base`, when the cloud is in the robot frame).
    pub up_hint: Option<Vec3>,
    /// Allowed angle between the normal and `up_hint`, radians.
    pub max_tilt_rad: f32,
    /// RNG seed; the same seed gives the same plane.
    pub seed: u64,
}

impl Default for PlaneOptions {
    fn default() -> Self {
        Self {
            distance_threshold_m: 0.012,
            max_iterations: 400,
            confidence: 0.999,
            score_sample: 3000,
            min_inlier_fraction: 0.1,
            up_hint: None,
            max_tilt_rad: 0.35,
            seed: 0x7ab1e,
        }
    }
}

/// A detected plane and its support.
#[derive(Debug, Clone)]
pub struct PlaneFit {
    /// The refined, oriented plane.
    pub plane: Plane,
    /// Number of inliers among the points searched.
    pub inliers: usize,
    /// RANSAC hypotheses tried.
    pub iterations: usize,
}

/// Find the dominant plane among `points` (non-finite points are ignored), oriented toward
/// `sensor_origin`. Errors with [`Error::TooFewPoints`] under three valid points and
/// [`Error::NoPlane`] when no hypothesis reaches the minimum support.
pub fn fit_plane(points: &[Vec3], sensor_origin: Vec3, opts: &PlaneOptions) -> Result<PlaneFit> {
    if !(opts.distance_threshold_m.is_finite() && opts.distance_threshold_m > 0.0) {
        return Err(Error::BadOption {
            name: "distance_threshold_m",
            value: opts.distance_threshold_m.to_string(),
            message: "must be finite and positive",
        });
    }
    let valid: Vec<Vec3> = points.iter().copied().filter(|p| p.is_finite()).collect();
    if valid.len() < 3 {
        return Err(Error::TooFewPoints { what: "table plane", needed: 3, got: valid.len() });
    }
    let mut rng = SplitMix64::new(opts.seed);
    let sample: Vec<Vec3> = if valid.len() > opts.score_sample {
        (0..opts.score_sample).map(|_| valid[rng.below(valid.len())]).collect()
    } else {
        valid.clone()
    };
    let thr = opts.distance_threshold_m;
    let up = opts.up_hint.and_then(|u| u.try_normalize());
    let cos_tilt = opts.max_tilt_rad.cos();
    let mut best: Option<(Vec3, f32, usize)> = None;
    let mut needed_iters = opts.max_iterations;
    let mut it = 0;
    while it < needed_iters.min(opts.max_iterations) {
        it += 1;
        let a = sample[rng.below(sample.len())];
        let b = sample[rng.below(sample.len())];
        let c = sample[rng.below(sample.len())];
        let Some(n) = (b - a).cross(c - a).try_normalize() else {
            continue;
        };
        if let Some(up) = up {
            if n.dot(up).abs() < cos_tilt {
                continue;
            }
        }
        let d = -n.dot(a);
        let count = sample.iter().filter(|p| (n.dot(**p) + d).abs() < thr).count();
        if best.is_none_or(|(_, _, c)| count > c) {
            best = Some((n, d, count));
            let w = count as f64 / sample.len() as f64;
            let p_miss = 1.0 - w * w * w;
            if p_miss <= 1e-12 {
                needed_iters = it;
            } else {
                let k = ((1.0 - opts.confidence).ln() / p_miss.ln()).ceil();
                needed_iters = if k.is_finite() { (k as usize).max(30) } else { opts.max_iterations };
            }
        }
    }
    let needed = ((opts.min_inlier_fraction * valid.len() as f32).ceil() as usize).max(3);
    let Some((mut n, mut d, _)) = best else {
        return Err(Error::NoPlane { best_inliers: 0, points: valid.len(), needed });
    };
    // Least-squares refinement on all inliers, twice (the inlier set moves with the plane).
    let mut inliers = 0;
    for _ in 0..3 {
        let (centroid, cov, count) = moments(valid.iter().copied().filter(|p| (n.dot(*p) + d).abs() < thr));
        inliers = count;
        if count < 3 {
            break;
        }
        let (_, vecs) = sym_eigen3(cov);
        let Some(n_ls) = vecs[0].as_vec3().try_normalize() else {
            break;
        };
        let n_ls = if n_ls.dot(n) < 0.0 { -n_ls } else { n_ls };
        n = n_ls;
        d = -n.dot(centroid.as_vec3());
    }
    if inliers < needed {
        return Err(Error::NoPlane { best_inliers: inliers, points: valid.len(), needed });
    }
    if n.dot(sensor_origin) + d < 0.0 {
        n = -n;
        d = -d;
    }
    Ok(PlaneFit { plane: Plane { normal: n, offset_m: d }, inliers, iterations: it })
}

/// Centroid and covariance (f64) of a point stream, and its length.
fn moments(points: impl Iterator<Item = Vec3>) -> (DVec3, DMat3, usize) {
    let mut n = 0usize;
    let mut sum = DVec3::ZERO;
    let mut outer = DMat3::ZERO;
    let mut first: Option<DVec3> = None;
    for p in points {
        let p = p.as_dvec3();
        // Shift by the first point to keep the covariance well conditioned far from the origin.
        let o = *first.get_or_insert(p);
        let q = p - o;
        sum += q;
        outer += DMat3::from_cols(q * q.x, q * q.y, q * q.z);
        n += 1;
    }
    if n == 0 {
        return (DVec3::ZERO, DMat3::ZERO, 0);
    }
    let mean = sum / n as f64;
    let cov = outer * (1.0 / n as f64) - DMat3::from_cols(mean * mean.x, mean * mean.y, mean * mean.z);
    (mean + first.unwrap_or(DVec3::ZERO), cov, n)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tilted_table(seed: u64) -> (Vec<Vec3>, Vec3, f32) {
        let mut rng = SplitMix64::new(seed);
        let n = Vec3::new(0.1, -0.8, -0.5).normalize();
        let d = 0.9;
        let (u, v) = (n.any_orthonormal_pair().0, n.any_orthonormal_pair().1);
        let mut pts = Vec::new();
        for _ in 0..5000 {
            let p = -n * d + u * rng.uniform(-0.5, 0.5) as f32 + v * rng.uniform(-0.5, 0.5) as f32;
            pts.push(p + n * (rng.normal() as f32 * 0.002));
        }
        for _ in 0..2000 {
            pts.push(Vec3::new(
                rng.uniform(-1.0, 1.0) as f32,
                rng.uniform(-1.0, 1.0) as f32,
                rng.uniform(0.2, 2.0) as f32,
            ));
        }
        (pts, n, d)
    }

    #[test]
    fn finds_a_tilted_plane_with_outliers_and_orients_it() {
        let (pts, n, d) = tilted_table(3);
        let fit = fit_plane(&pts, Vec3::ZERO, &PlaneOptions::default()).expect("plane");
        // The origin is on the side n·0 + d = 0.9 > 0, so the normal keeps its sign.
        assert!(fit.plane.normal.dot(n) > 0.9999, "{:?}", fit.plane);
        assert!((fit.plane.offset_m - d).abs() < 0.002);
        assert!(fit.inliers >= 5000 && fit.inliers < 5200, "{}", fit.inliers);
        // Seen from the other side, it flips.
        let flipped = fit_plane(&pts, -n * 3.0, &PlaneOptions::default()).expect("plane");
        assert!(flipped.plane.normal.dot(n) < -0.9999);
        // Deterministic.
        let again = fit_plane(&pts, Vec3::ZERO, &PlaneOptions::default()).expect("plane");
        assert_eq!(again.plane, fit.plane);
    }

    #[test]
    fn up_hint_rejects_walls_and_errors_are_typed() {
        let (pts, _, _) = tilted_table(5);
        let opts = PlaneOptions { up_hint: Some(Vec3::Z), max_tilt_rad: 0.2, ..Default::default() };
        assert!(matches!(fit_plane(&pts, Vec3::ZERO, &opts), Err(Error::NoPlane { .. })));
        assert!(matches!(
            fit_plane(&[Vec3::ONE], Vec3::ZERO, &PlaneOptions::default()),
            Err(Error::TooFewPoints { got: 1, .. })
        ));
        assert!(matches!(
            fit_plane(&[Vec3::NAN; 100], Vec3::ZERO, &PlaneOptions::default()),
            Err(Error::TooFewPoints { got: 0, .. })
        ));
        // A random blob has no plane with 10 % support at 1.2 cm.
        let mut rng = SplitMix64::new(1);
        let blob: Vec<Vec3> =
            (0..3000).map(|_| Vec3::new(rng.normal() as f32, rng.normal() as f32, rng.normal() as f32)).collect();
        assert!(matches!(fit_plane(&blob, Vec3::ZERO, &PlaneOptions::default()), Err(Error::NoPlane { .. })));
    }
}
