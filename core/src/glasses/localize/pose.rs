//! The glasses' pose from two objects and gravity (closed form), a RANSAC over blob-object
//! matches, and its Gauss-Newton refinement.

use glam::{DAffine3, DMat3, DVec2, DVec3, Vec3Swizzles};
use serde::{Deserialize, Serialize};

use crate::base::camera::CameraModel;
use crate::robot::superquadric::Superquadric;

use super::blobs::*;

/// The rotation from the camera frame to a gravity-levelled frame (z up, x the camera's forward
/// axis made horizontal). `None` for a zero or non-finite gravity, or a camera looking straight
/// up or down.
pub fn levelling(gravity_in_camera: DVec3) -> Option<DMat3> {
    let up = (-gravity_in_camera).try_normalize()?;
    let forward = DVec3::Z - up * up.z;
    let x = forward.try_normalize().filter(|_| forward.length() > 1e-3)?;
    let y = up.cross(x);
    Some(DMat3::from_cols(x, y, up).transpose())
}

/// `base_from_camera` from yaw `psi` about `base` z, the levelling rotation and the camera's
/// position.
pub(super) fn pose_from(psi: f64, levelling: &DMat3, t: DVec3) -> DAffine3 {
    DAffine3::from_mat3_translation(DMat3::from_rotation_z(psi) * *levelling, t)
}

/// The glasses' poses that put `points[0]` and `points[1]` (`base`, m) on the levelled rays
/// `rays[0]` and `rays[1]` (the pixel rays turned by [`levelling`]): closed form, up to two.
/// Both points must be below the camera (rays pointing down); returns the camera position and yaw.
pub fn solve_two(rays: [DVec3; 2], points: [DVec3; 2]) -> Vec<(DVec3, f64)> {
    let mut out = Vec::new();
    let horizontal = |d: DVec3| d.xy().length();
    let (ha, hb) = (horizontal(rays[0]), horizontal(rays[1]));
    if rays[0].z >= -1e-6 || rays[1].z >= -1e-6 || ha < 1e-9 || hb < 1e-9 {
        return out;
    }
    // Horizontal distance to point i at camera height u: rho_i = k_i (u - z_i).
    let (ka, kb) = (ha / -rays[0].z, hb / -rays[1].z);
    let (aa, ab) = (rays[0].y.atan2(rays[0].x), rays[1].y.atan2(rays[1].x));
    let c = (ab - aa).cos();
    let (za, zb) = (points[0].z, points[1].z);
    let d2 = (points[1].xy() - points[0].xy()).length_squared();
    // Law of cosines in the horizontal triangle: d^2 = rho_a^2 + rho_b^2 - 2 rho_a rho_b cos.
    let qa = ka * ka + kb * kb - 2.0 * ka * kb * c;
    let qb = -2.0 * ka * ka * za - 2.0 * kb * kb * zb + 2.0 * ka * kb * c * (za + zb);
    let qc = ka * ka * za * za + kb * kb * zb * zb - 2.0 * ka * kb * c * za * zb - d2;
    let mut roots = Vec::new();
    if qa.abs() < 1e-12 {
        if qb.abs() > 1e-12 {
            roots.push(-qc / qb);
        }
    } else {
        let disc = qb * qb - 4.0 * qa * qc;
        if disc >= 0.0 {
            let s = disc.sqrt();
            roots.push((-qb + s) / (2.0 * qa));
            roots.push((-qb - s) / (2.0 * qa));
        }
    }
    for u in roots {
        if !u.is_finite() || u <= za.max(zb) + 1e-3 {
            continue;
        }
        let pa = DVec2::from_angle(aa) * (ka * (u - za));
        let pb = DVec2::from_angle(ab) * (kb * (u - zb));
        let (local, world) = (pb - pa, points[1].xy() - points[0].xy());
        if local.length() < 1e-9 {
            continue;
        }
        let psi = world.y.atan2(world.x) - local.y.atan2(local.x);
        let cxy = points[0].xy() - DVec2::from_angle(psi).rotate(pa);
        out.push((DVec3::new(cxy.x, cxy.y, u), psi));
    }
    out
}

/// One of the robot's objects as a landmark: its centre and the radius of its bounding sphere
/// (`base`, m). A blob may show only part of an object (a box's lid, a jar's label), so the
/// radius sets how far from the projected centre a blob may lie.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Landmark {
    /// Centre, m.
    pub center_m: DVec3,
    /// Bounding radius, m.
    pub radius_m: f64,
}

impl Landmark {
    /// The landmark of a superquadric (its largest semi-axis as the radius).
    pub fn of(sq: &Superquadric) -> Self {
        Self { center_m: sq.center_m, radius_m: sq.size_m.iter().copied().fold(0.0, f64::max) }
    }
}

/// Options of [`localize`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalizeOptions {
    /// Hypotheses pair each blob with its this many best-matching objects.
    pub candidates: usize,
    /// A projected object centre within this of a blob's centroid (or within half the blob's
    /// size, whichever is larger) is on it, px.
    pub inlier_px: f64,
    /// A pose needs this many blobs explained.
    pub min_inliers: usize,
    /// A blob is on an object whose projected centre is within this share of the object's
    /// projected bounding radius (when that is more than [`Self::inlier_px`]).
    pub radius_share: f64,
    /// Appearance distance scale: a blob-object pair weighs `exp(-d / scale)`.
    pub distance_scale: f32,
    /// The camera must be this far above the highest matched object centre, and at most this
    /// far, m. (A seated wearer's eyes are some 0.4 m above a table's objects, a standing one's
    /// about 0.9 m; most wrong poses on generated scenes are outside 0.6-1.1 m, but a tighter
    /// default is not measured yet.)
    pub height_range_m: [f64; 2],
}

impl Default for LocalizeOptions {
    fn default() -> Self {
        Self {
            candidates: 3,
            inlier_px: 35.0,
            min_inliers: 3,
            radius_share: 0.7,
            distance_scale: 0.3,
            height_range_m: [0.05, 1.5],
        }
    }
}

/// The glasses' pose found by [`localize`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GlassesPose {
    /// `base_from_camera` (the scene camera's optical frame). Not in the JSON: a pose read back
    /// from it has the identity here (its `position_m` stays).
    #[serde(skip)]
    pub base_from_camera: DAffine3,
    /// Camera position in `base`, m.
    pub position_m: [f64; 3],
    /// (blob index, object index) pairs that agree with the pose.
    pub matches: Vec<(usize, usize)>,
    /// RMS reprojection error of the matches, px.
    pub rms_px: f64,
    /// Sum of the matches' appearance weights.
    pub score: f64,
}

/// A scored pose: agreement, pose, (blob, object) matches.
type Hypothesis = (f64, DAffine3, Vec<(usize, usize)>);

/// Where the glasses are: RANSAC over pairs of blob-object matches ([`solve_two`]), scored by
/// the appearance weights of the blobs the objects project onto, refined on the inliers.
///
/// `blobs` are centroids (px), `distances[b][o]` the appearance distance of blob `b` to object
/// `o`, `objects` the robot's object centres (`base`, m), `gravity_in_camera` the unit down
/// vector. `None` when gravity is unusable, there are fewer than two blobs or objects, or no pose
/// explains [`LocalizeOptions::min_inliers`] blobs.
pub fn localize(
    camera: &CameraModel,
    gravity_in_camera: DVec3,
    blobs: &[Blob],
    distances: &[Vec<f32>],
    objects: &[Landmark],
    opts: &LocalizeOptions,
) -> Option<GlassesPose> {
    localize_ranked(camera, gravity_in_camera, blobs, distances, objects, opts, 1)
        .into_iter()
        .next()
        .filter(|p| p.matches.len() >= opts.min_inliers)
}

/// The `keep` best hypotheses of [`localize`]'s RANSAC with distinct matches, best first, each
/// refined, whatever their number of matches. Empty where [`localize`] gives `None` for want of
/// gravity, blobs or objects.
pub fn localize_ranked(
    camera: &CameraModel,
    gravity_in_camera: DVec3,
    blobs: &[Blob],
    distances: &[Vec<f32>],
    objects: &[Landmark],
    opts: &LocalizeOptions,
    keep: usize,
) -> Vec<GlassesPose> {
    let Some(level) = levelling(gravity_in_camera) else { return Vec::new() };
    if blobs.len() < 2 || objects.len() < 2 || distances.len() != blobs.len() {
        return Vec::new();
    }
    if distances.iter().any(|d| d.len() != objects.len()) {
        return Vec::new();
    }
    let rays: Vec<Option<DVec3>> = blobs
        .iter()
        .map(|b| camera.unproject(DVec2::from(b.centroid_px)).and_then(|r| (level * r).try_normalize()))
        .collect();
    let ranked: Vec<Vec<usize>> = distances
        .iter()
        .map(|d| {
            let mut idx: Vec<usize> = (0..d.len()).collect();
            idx.sort_by(|&a, &b| d[a].total_cmp(&d[b]));
            idx.truncate(opts.candidates.max(1));
            idx
        })
        .collect();
    let weight = |b: usize, o: usize| f64::from((-distances[b][o] / opts.distance_scale.max(1e-6)).exp());
    let mut all: Vec<Hypothesis> = Vec::new();
    for i in 0..blobs.len() {
        for j in i + 1..blobs.len() {
            let (Some(ri), Some(rj)) = (rays[i], rays[j]) else { continue };
            for &oi in &ranked[i] {
                for &oj in &ranked[j] {
                    if oi == oj {
                        continue;
                    }
                    for (t, psi) in solve_two([ri, rj], [objects[oi].center_m, objects[oj].center_m]) {
                        let top = objects[oi].center_m.z.max(objects[oj].center_m.z);
                        if t.z - top < opts.height_range_m[0] || t.z - top > opts.height_range_m[1] {
                            continue;
                        }
                        let pose = pose_from(psi, &level, t);
                        let (score, matches) = agreement(camera, &pose, blobs, objects, opts, &weight);
                        all.push((score, pose, matches));
                    }
                }
            }
        }
    }
    // Best first; of equal scores the first found (as a running maximum would keep it).
    all.sort_by(|a, b| b.0.total_cmp(&a.0));
    // Distinct in their matches before refinement (the same pose found from other pairs) and
    // after it (two poses that refine to the same).
    let key = |m: &[(usize, usize)]| {
        let mut k = m.to_vec();
        k.sort_unstable();
        k
    };
    let (mut tried, mut kept) = (Vec::new(), Vec::new());
    let mut out = Vec::new();
    for (_, pose, matches) in all {
        if out.len() >= keep.max(1) {
            break;
        }
        let k = key(&matches);
        if tried.contains(&k) {
            continue;
        }
        tried.push(k);
        // Refine on the inliers, then take the inliers of the refined pose.
        let refined = refine(camera, &level, &pose, blobs, objects, &matches).unwrap_or(pose);
        let (score, matches) = agreement(camera, &refined, blobs, objects, opts, &weight);
        let k = key(&matches);
        if kept.contains(&k) {
            continue;
        }
        kept.push(k);
        let camera_from_base = refined.inverse();
        let sq: f64 = matches
            .iter()
            .filter_map(|&(b, o)| {
                let p = camera.project(camera_from_base.transform_point3(objects[o].center_m))?;
                Some((p - DVec2::from(blobs[b].centroid_px)).length_squared())
            })
            .sum();
        out.push(GlassesPose {
            base_from_camera: refined,
            position_m: refined.translation.to_array(),
            rms_px: if matches.is_empty() { 0.0 } else { (sq / matches.len() as f64).sqrt() },
            matches,
            score,
        });
    }
    out
}

/// The appearance-weighted agreement of `pose` with the blobs: each object projected into the
/// frame claims the blob it lands on (one-to-one, heaviest pairs first). Returns the sum of the
/// weights and the (blob, object) pairs.
pub(super) fn agreement(
    camera: &CameraModel,
    pose: &DAffine3,
    blobs: &[Blob],
    objects: &[Landmark],
    opts: &LocalizeOptions,
    weight: &impl Fn(usize, usize) -> f64,
) -> (f64, Vec<(usize, usize)>) {
    let camera_from_base = pose.inverse();
    let projected: Vec<Option<(DVec2, f64)>> = objects
        .iter()
        .map(|l| {
            let q = camera_from_base.transform_point3(l.center_m);
            let p = camera.project(q).filter(|p| camera.contains(*p))?;
            Some((p, opts.radius_share * l.radius_m * camera.fx / q.z))
        })
        .collect();
    let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
    for (b, blob) in blobs.iter().enumerate() {
        let c = DVec2::from(blob.centroid_px);
        for (o, p) in projected.iter().enumerate() {
            if let Some((p, r)) = p {
                let reach = opts.inlier_px.max(0.5 * f64::from(blob.area_px).sqrt()).max(*r);
                let d = (*p - c).length();
                if d < reach {
                    // Closer is better too, so a pose that lands objects on blob centres wins ties.
                    pairs.push((weight(b, o) * (1.0 - 0.5 * d / reach), b, o));
                }
            }
        }
    }
    pairs.sort_by(|a, b| b.0.total_cmp(&a.0));
    let (mut used_b, mut used_o) = (vec![false; blobs.len()], vec![false; objects.len()]);
    let mut score = 0.0;
    let mut matches = Vec::new();
    for (w, b, o) in pairs {
        if used_b[b] || used_o[o] {
            continue;
        }
        used_b[b] = true;
        used_o[o] = true;
        score += w;
        matches.push((b, o));
    }
    (score, matches)
}

/// Gauss-Newton on (yaw, position) over the matches' reprojection errors, gravity held fixed.
pub(super) fn refine(
    camera: &CameraModel,
    level: &DMat3,
    pose: &DAffine3,
    blobs: &[Blob],
    objects: &[Landmark],
    matches: &[(usize, usize)],
) -> Option<DAffine3> {
    if matches.len() < 2 {
        return None;
    }
    // Recover yaw from the pose: its rotation is Rz(psi) * level.
    let rz = pose.matrix3 * level.transpose();
    let mut x = [rz.x_axis.y.atan2(rz.x_axis.x), pose.translation.x, pose.translation.y, pose.translation.z];
    let residuals = |x: &[f64; 4]| -> Option<Vec<f64>> {
        let inv = pose_from(x[0], level, DVec3::new(x[1], x[2], x[3])).inverse();
        let mut r = Vec::with_capacity(2 * matches.len());
        for &(b, o) in matches {
            let q = inv.transform_point3(objects[o].center_m);
            let p = camera.project(q)?;
            let c = DVec2::from(blobs[b].centroid_px);
            // A big object's blob may be any part of it: its residual counts for less.
            let s = 1.0 / (1.0 + objects[o].radius_m * camera.fx / q.z.max(1e-3) / 50.0);
            r.push((p.x - c.x) * s);
            r.push((p.y - c.y) * s);
        }
        Some(r)
    };
    let cost = |r: &[f64]| r.iter().map(|v| v * v).sum::<f64>();
    let mut r = residuals(&x)?;
    let mut lambda = 1e-3;
    for _ in 0..15 {
        let mut jac = Vec::with_capacity(4);
        for k in 0..4 {
            let h = 1e-6;
            let mut xp = x;
            xp[k] += h;
            let rp = residuals(&xp)?;
            jac.push(rp.iter().zip(&r).map(|(a, b)| (a - b) / h).collect::<Vec<f64>>());
        }
        let mut jtj = [[0.0f64; 4]; 4];
        let mut jtr = [0.0f64; 4];
        for a in 0..4 {
            for b in 0..4 {
                jtj[a][b] = jac[a].iter().zip(&jac[b]).map(|(p, q)| p * q).sum();
            }
            jtr[a] = jac[a].iter().zip(&r).map(|(p, q)| p * q).sum();
        }
        let mut improved = false;
        for _ in 0..6 {
            let mut m = jtj;
            for (a, row) in m.iter_mut().enumerate() {
                row[a] *= 1.0 + lambda;
            }
            let Some(dx) = crate::base::linalg::cholesky_solve(&m, &jtr.map(|v| -v)) else { break };
            let xn = [x[0] + dx[0], x[1] + dx[1], x[2] + dx[2], x[3] + dx[3]];
            if let Some(rn) = residuals(&xn) {
                if cost(&rn) < cost(&r) {
                    x = xn;
                    r = rn;
                    lambda = (lambda * 0.3).max(1e-9);
                    improved = true;
                    break;
                }
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    Some(pose_from(x[0], level, DVec3::new(x[1], x[2], x[3])))
}
