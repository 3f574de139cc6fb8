//! Superquadric fitting by Levenberg-Marquardt with an analytic Jacobian (paper §4.2, improved).
//!
//! Everything here works in the *plane frame*: `z` along the table normal, the table at `z = 0`,
//! metres. The fitted parameters are `[a1, a2, a3, e1, e2, px, py, pz, yaw, tilt_x, tilt_y]` with
//! `parent_from_object = T(p) Rz(yaw) Ry(tilt_y) Rx(tilt_x)`.
//!
//! Two costs are available:
//!
//! * [`FitCost::Radial`] (default, ours): the distance of each observed point to the surface
//!   (the radial distance scaled to a first-order Euclidean one, metres, Huber-robust), plus
//!   **free-space** terms that forbid the shape from occupying space the camera saw through (probe
//!   points on the rays to other observed points where they pass the object, and just outside the
//!   rim of a flat observed top), plus terms that put the base on the table and the top at the
//!   observed top. A partial view alone lets a box grow into the unseen space behind it; the
//!   free-space terms stop exactly that, without the convex hull's bias toward the camera.
//! * [`FitCost::Paper`]: the paper's Eq. 2, `sum a1 a2 a3 (F^e1 - 1)^2`, meant for the hull
//!   extrusion of [`crate::robot::hull::extrude_hull`]. Kept as the baseline we compare against.

use glam::{DMat3, DQuat, DVec2, DVec3};

use crate::base::linalg::cholesky_solve;
use crate::robot::hull::Rect;
use crate::robot::superquadric::{ln_inside_outside_grad, Superquadric};

const N: usize = 11;

/// Which cost the fit minimises.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FitCost {
    /// Radial distance + free space + table contact (ours).
    Radial,
    /// The paper's Eq. 2 on whatever points are given (the hull extrusion, in the paper).
    Paper,
}

/// Fit options. Defaults are ours; [`FitOptions::paper`] gives the paper's configuration.
#[derive(Debug, Clone)]
pub struct FitOptions {
    /// The cost.
    pub cost: FitCost,
    /// Most LM iterations per start.
    pub max_iterations: usize,
    /// Semi-axis bounds, metres.
    pub size_bounds_m: (f64, f64),
    /// Exponent bounds (0.1 keeps the log-domain powers well conditioned; 1.0 keeps shapes convex).
    pub shape_bounds: (f64, f64),
    /// Fit a small tilt about the plane's x and y axes too (objects are upright by default).
    pub allow_tilt: bool,
    /// Bound on each tilt angle, radians.
    pub max_tilt_rad: f64,
    /// Huber threshold on the radial residual, metres.
    pub huber_m: f64,
    /// Weight of one free-space probe relative to one surface point.
    pub free_space_weight: f64,
    /// A probe counts only when it is deeper than this inside the shape, metres (absorbs noise).
    pub free_space_margin_m: f64,
    /// Cauchy scale of the free-space term, metres: probes much deeper inside than this (rays
    /// through see-through gaps of non-convex objects) lose their pull.
    pub free_space_scale_m: f64,
    /// Weight of the base-on-table term, as a multiple of `sqrt(points)`.
    pub contact_weight: f64,
    /// Weight of the top-at-observed-height term, as a multiple of `sqrt(points)`. The camera
    /// looks down, so the highest observed point is the object's top; without this term a gable
    /// (a milk carton's roof) or a dome is traded off against the walls and the top sinks.
    pub height_weight: f64,
    /// Surface points used (a deterministic even subsample above this).
    pub max_points: usize,
    /// Points of the coarse subsample on which every start runs first; the best start is then
    /// refined on all `max_points`.
    pub coarse_points: usize,
    /// Most LM iterations of each coarse start.
    pub coarse_iterations: usize,
    /// Starting shape exponents `[e1, e2]`; the fit runs once from each and keeps the best.
    pub shape_starts: Vec<[f64; 2]>,
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            cost: FitCost::Radial,
            max_iterations: 20,
            size_bounds_m: (0.004, 0.8),
            shape_bounds: (0.1, 1.0),
            allow_tilt: false,
            max_tilt_rad: 0.2,
            huber_m: 0.003,
            free_space_weight: 20.0,
            free_space_margin_m: 0.0015,
            free_space_scale_m: 0.01,
            contact_weight: 0.3,
            height_weight: 0.3,
            max_points: 250,
            coarse_points: 150,
            coarse_iterations: 12,
            shape_starts: vec![[0.2, 0.5]],
        }
    }
}

impl FitOptions {
    /// The paper's configuration: Eq. 2 cost, no free space, no contact term (the extruded hull
    /// carries the base), one start.
    pub fn paper() -> Self {
        Self {
            cost: FitCost::Paper,
            free_space_weight: 0.0,
            contact_weight: 0.0,
            height_weight: 0.0,
            max_iterations: 100,
            max_points: 250,
            coarse_points: 4000,
            coarse_iterations: 100,
            shape_starts: vec![[0.5, 0.5]],
            ..Self::default()
        }
    }
}

/// The initial pose and size: the footprint rectangle and the top's height above the table.
#[derive(Debug, Clone, Copy)]
pub struct FitInit {
    /// Minimum-area rectangle of the footprint, plane frame.
    pub rect: Rect,
    /// Height of the top above the table, m.
    pub top_m: f64,
}

/// A fit's result, in the plane frame.
#[derive(Debug, Clone, Copy)]
pub struct FitReport {
    /// The canonical superquadric (`a1 >= a2`, yaw in `[0, pi)`).
    pub superquadric: Superquadric,
    /// Yaw about the plane normal, radians in `[0, pi)`.
    pub yaw_rad: f64,
    /// Tilt about the plane's x and y axes, radians.
    pub tilt_rad: DVec2,
    /// Final cost.
    pub cost: f64,
    /// Root-mean-square radial distance of the surface points, metres.
    pub rms_m: f64,
    /// LM iterations over all starts.
    pub iterations: usize,
    /// Passes over the coarse subsample and over the refinement points (diagnostics: the fit's
    /// cost is about `coarse_points * coarse + max_points * refine`).
    pub evaluations: [usize; 2],
}

#[derive(Clone, Copy)]
struct Params([f64; N]);

impl Params {
    fn size(&self) -> [f64; 3] {
        [self.0[0], self.0[1], self.0[2]]
    }
    fn shape(&self) -> [f64; 2] {
        [self.0[3], self.0[4]]
    }
    fn center(&self) -> DVec3 {
        DVec3::new(self.0[5], self.0[6], self.0[7])
    }
    /// Rotation and its derivatives by yaw, tilt_x, tilt_y.
    fn rotation(&self) -> (DMat3, [DMat3; 3]) {
        let (yaw, tx, ty) = (self.0[8], self.0[9], self.0[10]);
        let rz = DMat3::from_rotation_z(yaw);
        let ry = DMat3::from_rotation_y(ty);
        let rx = DMat3::from_rotation_x(tx);
        let (sz, cz) = yaw.sin_cos();
        let drz = DMat3::from_cols(DVec3::new(-sz, cz, 0.0), DVec3::new(-cz, -sz, 0.0), DVec3::ZERO);
        let (sy, cy) = ty.sin_cos();
        let dry = DMat3::from_cols(DVec3::new(-sy, 0.0, -cy), DVec3::ZERO, DVec3::new(cy, 0.0, -sy));
        let (sx, cx) = tx.sin_cos();
        let drx = DMat3::from_cols(DVec3::ZERO, DVec3::new(0.0, -sx, cx), DVec3::new(0.0, -cx, -sx));
        (rz * ry * rx, [drz * ry * rx, rz * ry * drx, rz * dry * rx])
    }
}

/// Normal-equation accumulator.
struct Normal {
    /// Parameters in use: 9 without tilt (the last two Jacobian columns are zero), 11 with.
    n: usize,
    a: [[f64; N]; N],
    g: [f64; N],
    cost: f64,
    sq_surface: f64,
}

impl Normal {
    fn new(n: usize) -> Self {
        Self { n, a: [[0.0; N]; N], g: [0.0; N], cost: 0.0, sq_surface: 0.0 }
    }
    fn add(&mut self, r: f64, j: &[f64; N], jac: bool) {
        self.cost += r * r;
        if jac {
            for i in 0..self.n {
                if j[i] == 0.0 {
                    continue;
                }
                self.g[i] += j[i] * r;
                for k in 0..=i {
                    self.a[i][k] += j[i] * j[k];
                }
            }
        }
    }
}

struct Problem<'a> {
    points: &'a [DVec3],
    probes: &'a [DVec3],
    opts: &'a FitOptions,
    contact_w: f64,
    height_w: f64,
    top_m: f64,
    /// Passes over the points so far (a diagnostic).
    evaluations: std::cell::Cell<usize>,
}

impl<'a> Problem<'a> {
    fn new(points: &'a [DVec3], probes: &'a [DVec3], opts: &'a FitOptions, top_m: f64) -> Self {
        let sqrt_n = (points.len() as f64).sqrt();
        Self {
            points,
            probes,
            opts,
            contact_w: opts.contact_weight * sqrt_n,
            height_w: opts.height_weight * sqrt_n,
            top_m,
            evaluations: std::cell::Cell::new(0),
        }
    }

    /// Cost and (optionally) the normal equations at `x`.
    fn eval(&self, x: &Params, jac: bool) -> Normal {
        self.evaluations.set(self.evaluations.get() + 1);
        let mut ne = Normal::new(if self.opts.allow_tilt { N } else { 9 });
        let (rot, drot) = x.rotation();
        let rt = rot.transpose();
        let c = x.center();
        let a = x.size();
        let e = x.shape();
        let e1 = e[0];
        let mut j = [0.0; N];
        // d q / d params for pose parameters: q = R^T (p - c).
        let drt = [drot[0].transpose(), drot[1].transpose(), drot[2].transpose()];
        let tilt = self.opts.allow_tilt;
        let local = |p: DVec3| -> (DVec3, [DVec3; 6]) {
            let d = p - c;
            let q = rt * d;
            let (dx, dy) = if tilt { (drt[1] * d, drt[2] * d) } else { (DVec3::ZERO, DVec3::ZERO) };
            (q, [-rt.x_axis, -rt.y_axis, -rt.z_axis, drt[0] * d, dx, dy])
        };
        // rt.x_axis etc. are columns of R^T; d q / d c_k = -R^T e_k = -(column k of R^T).
        let fill_pose = |j: &mut [f64; N], dr_dq: DVec3, dq: &[DVec3; 6]| {
            for k in 0..6 {
                j[5 + k] = dr_dq.dot(dq[k]);
            }
        };
        for &p in self.points {
            let (q, dq) = local(p);
            let g = ln_inside_outside_grad(q, a, e);
            let (r, scale) = match self.opts.cost {
                FitCost::Radial => {
                    let len = q.length().max(1e-12);
                    let k = (-0.5 * e1 * g.ln_f).exp();
                    // The radial distance overstates the distance to the surface by 1 / cos of the
                    // angle between the radial direction and the surface normal (by 5x on the side
                    // walls of a tall, slim object). Scale it back: a first-order Euclidean
                    // distance. The factor is held fixed in the Jacobian (Gauss-Newton on a
                    // reweighted problem).
                    let gl = g.d_q.length();
                    let cos = if gl > 0.0 { (g.d_q.dot(q) / (gl * len)).abs().max(0.05) } else { 1.0 };
                    let r = len * (1.0 - k) * cos;
                    // Huber as IRLS weight on residual and Jacobian alike.
                    let w = if r.abs() > self.opts.huber_m { (self.opts.huber_m / r.abs()).sqrt() } else { 1.0 };
                    let w_rad = w * cos;
                    ne.sq_surface += r * r;
                    if jac {
                        let lk = len * k * 0.5 * e1;
                        let dr_dq = q / len * (1.0 - k) + g.d_q * lk;
                        for i in 0..3 {
                            j[i] = lk * g.d_a[i];
                        }
                        j[3] = len * k * (0.5 * e1 * g.d_e[0] + 0.5 * g.ln_f);
                        j[4] = lk * g.d_e[1];
                        fill_pose(&mut j, dr_dq, &dq);
                        for v in &mut j {
                            *v *= cos;
                        }
                    }
                    let _ = w_rad;
                    (r, w)
                }
                FitCost::Paper => {
                    let sv = (a[0] * a[1] * a[2]).sqrt();
                    let fe = (e1 * g.ln_f).min(40.0).exp();
                    let r = sv * (fe - 1.0);
                    if jac {
                        let k = sv * fe;
                        for i in 0..3 {
                            j[i] = k * e1 * g.d_a[i] + sv / (2.0 * a[i]) * (fe - 1.0);
                        }
                        j[3] = k * (e1 * g.d_e[0] + g.ln_f);
                        j[4] = k * e1 * g.d_e[1];
                        fill_pose(&mut j, g.d_q * (k * e1), &dq);
                    }
                    let len = q.length();
                    let radial = len * (1.0 - (-0.5 * e1 * g.ln_f).exp());
                    ne.sq_surface += radial * radial;
                    (r, 1.0)
                }
            };
            if jac {
                for v in &mut j {
                    *v *= scale;
                }
            }
            ne.add(r * scale, &j, jac);
        }
        let w_fs = self.opts.free_space_weight;
        if w_fs > 0.0 {
            let margin = self.opts.free_space_margin_m;
            // Cheap reject: a superquadric lies inside its bounding box [-a, a].
            let reach = DVec3::from(a);
            for &p in self.probes {
                let d = p - c;
                let ql = rt * d;
                if ql.x.abs() >= reach.x || ql.y.abs() >= reach.y || ql.z.abs() >= reach.z {
                    continue;
                }
                let (q, dq) = local(p);
                let g = ln_inside_outside_grad(q, a, e);
                let len = q.length().max(1e-12);
                let k = (-0.5 * e1 * g.ln_f).exp();
                let radial = len * (1.0 - k);
                if radial >= -margin {
                    continue;
                }
                // Cauchy-robust: a shallow violation (the shape growing a few mm into seen space)
                // costs fully, a deep one (a ray through a handle's gap, through the middle of a
                // convex fit) is mostly ignored, so see-through gaps cannot collapse the shape.
                let depth = radial + margin;
                let robust = self.opts.free_space_scale_m;
                let w_fs = w_fs / (1.0 + (depth / robust).powi(2)).sqrt();
                let r = w_fs * depth;
                if jac {
                    let lk = len * k * 0.5 * e1;
                    let dr_dq = (q / len * (1.0 - k) + g.d_q * lk) * w_fs;
                    for i in 0..3 {
                        j[i] = w_fs * lk * g.d_a[i];
                    }
                    j[3] = w_fs * len * k * (0.5 * e1 * g.d_e[0] + 0.5 * g.ln_f);
                    j[4] = w_fs * lk * g.d_e[1];
                    fill_pose(&mut j, dr_dq, &dq);
                }
                ne.add(r, &j, jac);
            }
        }
        if self.contact_w > 0.0 {
            // Base on the table: the lowest point of an upright shape is pz - a3.
            let r = self.contact_w * (x.0[7] - x.0[2]);
            let mut jc = [0.0; N];
            jc[7] = self.contact_w;
            jc[2] = -self.contact_w;
            ne.add(r, &jc, jac);
        }
        if self.height_w > 0.0 {
            // Top at the observed top: pz + a3 = top.
            let r = self.height_w * (x.0[7] + x.0[2] - self.top_m);
            let mut jh = [0.0; N];
            jh[7] = self.height_w;
            jh[2] = self.height_w;
            ne.add(r, &jh, jac);
        }
        ne
    }
}

fn clamp_params(x: &mut Params, opts: &FitOptions) {
    let (smin, smax) = opts.size_bounds_m;
    let (emin, emax) = opts.shape_bounds;
    for i in 0..3 {
        x.0[i] = x.0[i].clamp(smin, smax);
    }
    for i in 3..5 {
        x.0[i] = x.0[i].clamp(emin, emax);
    }
    if opts.allow_tilt {
        for i in 9..11 {
            x.0[i] = x.0[i].clamp(-opts.max_tilt_rad, opts.max_tilt_rad);
        }
    } else {
        x.0[9] = 0.0;
        x.0[10] = 0.0;
    }
}

fn solve_lm(problem: &Problem, mut x: Params, max_iterations: usize, iterations: &mut usize) -> (Params, f64) {
    let opts = problem.opts;
    // Heavily damped first steps (gradient-descent-like) keep the fit in the basin of its start:
    // from 1e-3, measured on the 48 views and the PCL frame, it took 50 % more passes over the
    // points and ended 0.4 mm worse in the mean centre error.
    let mut lambda = 10.0;
    let mut cur = problem.eval(&x, true);
    let fixed = |i: usize| !opts.allow_tilt && i >= 9;
    for _ in 0..max_iterations {
        *iterations += 1;
        let mut a = cur.a;
        for i in 0..N {
            for k in 0..i {
                a[k][i] = a[i][k];
            }
        }
        let mut improved = false;
        for _try in 0..8 {
            let mut m = a;
            let mut rhs = [0.0; N];
            for i in 0..N {
                if fixed(i) {
                    m[i] = [0.0; N];
                    for row in m.iter_mut() {
                        row[i] = 0.0;
                    }
                    m[i][i] = 1.0;
                } else {
                    m[i][i] += lambda * a[i][i].max(1e-9) + 1e-12;
                    rhs[i] = -cur.g[i];
                }
            }
            let Some(delta) = cholesky_solve(&m, &rhs) else {
                lambda *= 10.0;
                continue;
            };
            let mut trial = x;
            for i in 0..N {
                trial.0[i] += delta[i];
            }
            clamp_params(&mut trial, opts);
            // Most LM steps are accepted: evaluate the trial with its Jacobian at once, so an
            // accepted step costs one pass over the points, not two.
            let next = problem.eval(&trial, true);
            if next.cost.is_finite() && next.cost < cur.cost {
                let rel = (cur.cost - next.cost) / cur.cost.max(1e-300);
                // Converged when the cost stalls or the step no longer moves the shape: under
                // 0.05 mm in size and position, 0.002 in the exponents, 0.01 deg in angle.
                let moved = (0..3).chain(5..8).any(|i| (trial.0[i] - x.0[i]).abs() > 5e-5)
                    || (3..5).any(|i| (trial.0[i] - x.0[i]).abs() > 2e-3)
                    || (8..N).any(|i| (trial.0[i] - x.0[i]).abs() > 1.7e-4);
                x = trial;
                lambda = (lambda / 3.0).max(1e-9);
                cur = next;
                improved = rel > 1e-4 && moved;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    (x, cur.cost)
}

/// A deterministic, evenly strided subsample of at most `n` points.
fn subsample(points: &[DVec3], n: usize) -> Vec<DVec3> {
    if points.len() <= n.max(1) {
        return points.to_vec();
    }
    let stride = points.len() as f64 / n as f64;
    (0..n).map(|i| points[(i as f64 * stride) as usize]).collect()
}

/// Fit one superquadric.
///
/// * `points`: the object's observed points (or the paper's extruded hull), plane frame.
/// * `probes`: free-space probe points, plane frame (see [`crate::robot::probes::free_space_probes`]); ignored by the
///   paper cost.
/// * `init`: footprint rectangle and top height.
///
/// Non-finite points are skipped. Returns `None` when fewer than 10 finite points remain.
pub fn fit_superquadric(points: &[DVec3], probes: &[DVec3], init: &FitInit, opts: &FitOptions) -> Option<FitReport> {
    let finite: Vec<DVec3> = points.iter().copied().filter(|p| p.is_finite()).collect();
    if finite.len() < 10 || !init.top_m.is_finite() || !init.rect.center.is_finite() {
        return None;
    }
    let pts = subsample(&finite, opts.max_points);
    let probes: Vec<DVec3> = probes.iter().copied().filter(|p| p.is_finite()).collect();
    let top = init.top_m.max(2.0 * opts.size_bounds_m.0);
    let coarse_pts = subsample(&pts, opts.coarse_points);
    let coarse = Problem::new(&coarse_pts, &probes, opts, top);
    let problem = Problem::new(&pts, &probes, opts, top);
    let mut best: Option<(Params, f64)> = None;
    let mut iterations = 0;
    // Starts: each shape, with the rectangle as found and turned a quarter (a1 and a2 swapped), as
    // a partial view can make the rectangle's long side the wrong one.
    for start in &opts.shape_starts {
        for swap in [false, true] {
            let (h, angle) = if swap {
                (DVec2::new(init.rect.half.y, init.rect.half.x), init.rect.angle_rad + std::f64::consts::FRAC_PI_2)
            } else {
                (init.rect.half, init.rect.angle_rad)
            };
            // A near-square footprint makes the swapped start the same start; an elongated one
            // (aspect > 1.6) is not turned by a partial view.
            let aspect = h.x.max(h.y) / h.x.min(h.y).max(1e-6);
            if swap && !(1.1..=1.6).contains(&aspect) {
                continue;
            }
            let mut x = Params([
                h.x,
                h.y,
                top / 2.0,
                start[0],
                start[1],
                init.rect.center.x,
                init.rect.center.y,
                top / 2.0,
                angle,
                0.0,
                0.0,
            ]);
            clamp_params(&mut x, opts);
            let (x, cost) = solve_lm(&coarse, x, opts.coarse_iterations, &mut iterations);
            if best.as_ref().is_none_or(|(_, c)| cost < *c) {
                best = Some((x, cost));
            }
        }
    }
    let best = best.map(|(x, _)| solve_lm(&problem, x, opts.max_iterations, &mut iterations));
    let (mut x, cost) = best?;
    // Canonical form: a1 >= a2 (swap with a quarter turn), yaw in [0, pi) (boxes and superellipses
    // are symmetric under a half turn).
    if x.0[1] > x.0[0] {
        x.0.swap(0, 1);
        x.0[8] += std::f64::consts::FRAC_PI_2;
        x.0.swap(9, 10);
        x.0[9] = -x.0[9];
    }
    let yaw = x.0[8].rem_euclid(std::f64::consts::PI);
    x.0[8] = yaw;
    let (rot, _) = x.rotation();
    let sq =
        Superquadric { size_m: x.size(), shape: x.shape(), center_m: x.center(), rotation: DQuat::from_mat3(&rot) };
    let rms = (problem.eval(&x, false).sq_surface / pts.len() as f64).sqrt();
    let evaluations = [coarse.evaluations.get(), problem.evaluations.get()];
    Some(FitReport {
        superquadric: sq,
        yaw_rad: yaw,
        tilt_rad: DVec2::new(x.0[9], x.0[10]),
        cost,
        rms_m: rms,
        iterations,
        evaluations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_a_fully_observed_superquadric() {
        let gt = Superquadric::upright([0.06, 0.035, 0.05], [0.3, 0.7], DVec3::new(0.4, 0.1, 0.05), 0.4);
        let pts = gt.sample_even(800);
        let init = FitInit {
            rect: Rect { center: DVec2::new(0.41, 0.09), half: DVec2::new(0.05, 0.03), angle_rad: 0.3 },
            top_m: 0.1,
        };
        let fit = fit_superquadric(&pts, &[], &init, &FitOptions::default()).expect("fit");
        let s = fit.superquadric;
        for i in 0..3 {
            assert!((s.size_m[i] - gt.size_m[i]).abs() < 5e-4, "{:?}", s.size_m);
        }
        assert!((s.center_m - gt.center_m).length() < 5e-4);
        assert!((fit.yaw_rad - 0.4).abs() < 0.01);
        assert!((s.shape[0] - 0.3).abs() < 0.03 && (s.shape[1] - 0.7).abs() < 0.03, "{:?}", s.shape);
        assert!(fit.rms_m < 1e-4);
    }

    #[test]
    fn recovers_a_small_tilt_when_allowed() {
        let rotation = DQuat::from_rotation_z(0.5) * DQuat::from_rotation_y(0.08) * DQuat::from_rotation_x(-0.05);
        let gt = Superquadric {
            size_m: [0.05, 0.03, 0.08],
            shape: [0.3, 0.5],
            center_m: DVec3::new(0.2, 0.0, 0.08),
            rotation,
        };
        let init = FitInit {
            rect: Rect { center: DVec2::new(0.2, 0.0), half: DVec2::new(0.05, 0.03), angle_rad: 0.5 },
            top_m: 0.16,
        };
        let opts = FitOptions { allow_tilt: true, contact_weight: 0.0, height_weight: 0.0, ..FitOptions::default() };
        let fit = fit_superquadric(&gt.sample_even(800), &[], &init, &opts).expect("fit");
        assert!((fit.tilt_rad - DVec2::new(-0.05, 0.08)).length() < 0.01, "{:?}", fit.tilt_rad);
        assert!(fit.superquadric.rotation.angle_between(rotation) < 0.01);
        // Without tilt the same points fit worse.
        let upright = fit_superquadric(
            &gt.sample_even(800),
            &[],
            &init,
            &FitOptions { contact_weight: 0.0, height_weight: 0.0, ..FitOptions::default() },
        )
        .expect("fit");
        assert_eq!(upright.tilt_rad, DVec2::ZERO);
        assert!(upright.rms_m > 3.0 * fit.rms_m, "{} vs {}", upright.rms_m, fit.rms_m);
    }

    #[test]
    fn canonicalises_swapped_axes_and_rejects_tiny_input() {
        let gt = Superquadric::upright([0.03, 0.08, 0.05], [0.2, 0.2], DVec3::new(0.0, 0.0, 0.05), 0.2);
        let init =
            FitInit { rect: Rect { center: DVec2::ZERO, half: DVec2::new(0.03, 0.07), angle_rad: 0.2 }, top_m: 0.1 };
        let fit = fit_superquadric(&gt.sample_even(600), &[], &init, &FitOptions::default()).expect("fit");
        assert!(fit.superquadric.size_m[0] >= fit.superquadric.size_m[1]);
        let want = (0.2 + std::f64::consts::FRAC_PI_2).rem_euclid(std::f64::consts::PI);
        assert!((fit.yaw_rad - want).abs() < 0.01, "{}", fit.yaw_rad);
        assert!(fit_superquadric(&[DVec3::ZERO; 5], &[], &init, &FitOptions::default()).is_none());
        assert!(fit_superquadric(&[DVec3::NAN; 50], &[], &init, &FitOptions::default()).is_none());
    }
}
