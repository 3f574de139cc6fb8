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
/// * `probes`: free-space probe points, plane frame (see [`free_space_probes`]); ignored by the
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

/// Options for generating free-space probes.
#[derive(Debug, Clone)]
pub struct ProbeOptions {
    /// Probes are placed inside the object's footprint box grown by this much, metres.
    pub ring_m: f64,
    /// Most rays to other points (those crossing the grown box below the object's top).
    pub max_table_rays: usize,
    /// Probes per table ray, spread over the part of the ray inside the grown box.
    pub per_ray: usize,
    /// Lowest probe height, metres (below it the table's own noise rules).
    pub min_height_m: f64,
    /// Top-rim probes: outside the hull of the top-face points grown by this much, metres, or by
    /// two point spacings of the top face when that is more (0 disables them).
    pub top_rim_m: f64,
    /// Top-rim probes only when the top band covers at least this fraction of the footprint.
    pub flat_top_fraction: f64,
}

impl Default for ProbeOptions {
    fn default() -> Self {
        Self {
            ring_m: 0.04,
            max_table_rays: 250,
            per_ray: 3,
            min_height_m: 0.012,
            top_rim_m: 0.004,
            flat_top_fraction: 0.4,
        }
    }
}

/// Free-space probe points (plane frame). The camera saw through every one of them, so the
/// object's shape must not contain them:
///
/// * points on the rays from the sensor to observed points *not* of this object (the table, other
///   objects, the room behind), where those rays pass through the object's footprint box (grown
///   by `ring_m`) below the object's top: this is the space behind and beside a partial view into
///   which an unconstrained fit grows;
/// * when the sensor is above the object, points just outside the rim of the observed top face,
///   slightly below the top: a camera above a flat top sees all of it (unless something in front
///   hides part of it), so the top does not reach beyond what was seen. This is the strong form
///   of the ray constraint at grazing angles, where the rays over the far edge descend too slowly
///   to stop a fit that grows backwards by a centimetre.
///
/// `sensor` is the sensor origin, `others` observed points not of this object, `object` the
/// object's points, `footprint_min..footprint_max` its footprint box, `foot_area` the area of its
/// footprint's convex hull (m²), `top_m` its top height.
///
/// (Probes just in front of the object's own points were tried and dropped: at grazing angles a
/// noisy point's ray runs inside the true surface, and those probes pushed fits off by a
/// centimetre.)
#[allow(clippy::too_many_arguments)] // each is a distinct geometric input, documented above
pub fn free_space_probes(
    sensor: DVec3,
    others: impl IntoIterator<Item = DVec3>,
    object: &[DVec3],
    footprint_min: DVec2,
    footprint_max: DVec2,
    foot_area: f64,
    top_m: f64,
    opts: &ProbeOptions,
) -> Vec<DVec3> {
    let rays = probe_rays(sensor, others.into_iter().map(|p| (0, p)));
    free_space_probes_from_rays(
        sensor,
        &rays,
        u32::MAX,
        &[],
        object,
        footprint_min,
        footprint_max,
        foot_area,
        top_m,
        opts,
    )
}

/// An observed point `t` and its ray to the sensor scaled to unit climb,
/// `u = (sensor - t) / (sensor - t).z`, so the ray's point at height `h` is `t + u (h - t.z)`.
#[derive(Debug, Clone, Copy)]
pub struct ProbeRay {
    /// The observed point, plane frame.
    pub t: DVec3,
    /// Direction to the sensor per metre of climb.
    pub u: DVec3,
    /// Which object the point belongs to (its own rays are skipped).
    pub label: u32,
}

impl ProbeRay {
    /// Whether the ray may pass over the box `lo..hi` between heights `h0` and `h1`: false when
    /// both ends of that stretch lie beyond the same side of the box (a cheap, conservative test).
    pub fn may_cross(&self, lo: DVec2, hi: DVec2, h0: f64, h1: f64) -> bool {
        if h1 <= h0 {
            return false;
        }
        let (t, u) = (self.t, self.u);
        let a = t.truncate() + u.truncate() * (h0 - t.z);
        let b = t.truncate() + u.truncate() * (h1 - t.z);
        !((a.x < lo.x && b.x < lo.x)
            || (a.x > hi.x && b.x > hi.x)
            || (a.y < lo.y && b.y < lo.y)
            || (a.y > hi.y && b.y > hi.y))
    }
}

/// Another object's bounding box on the table and its top, for the visibility of rim probes.
#[derive(Debug, Clone, Copy)]
pub struct Occluder {
    /// Which object (an object never occludes itself).
    pub label: u32,
    /// Footprint box, plane frame, metres.
    pub lo: DVec2,
    /// Footprint box, plane frame, metres.
    pub hi: DVec2,
    /// Height of its top above the table, metres.
    pub top_m: f64,
}

impl Occluder {
    /// Whether the ray from `q` to `sensor` passes through this object's box below its top.
    fn blocks(&self, q: DVec3, sensor: DVec3) -> bool {
        let d = sensor - q;
        if self.top_m <= q.z || d.z <= 0.0 {
            return false;
        }
        // The ray's 2D trace while it is below the top: q.xy .. q.xy + d.xy (top - q.z) / d.z.
        let a = q.truncate();
        let b = a + d.truncate() * ((self.top_m - q.z) / d.z).min(1.0);
        segment_hits_box(a, b, self.lo, self.hi)
    }
}

/// Liang-Barsky: whether the segment `a..b` meets the box `lo..hi`.
fn segment_hits_box(a: DVec2, b: DVec2, lo: DVec2, hi: DVec2) -> bool {
    let d = b - a;
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for k in 0..2 {
        if d[k].abs() < 1e-15 {
            if a[k] < lo[k] || a[k] > hi[k] {
                return false;
            }
            continue;
        }
        let (ta, tb) = ((lo[k] - a[k]) / d[k], (hi[k] - a[k]) / d[k]);
        t0 = t0.max(ta.min(tb));
        t1 = t1.min(ta.max(tb));
        if t1 < t0 {
            return false;
        }
    }
    true
}

/// The rays from labelled observed points that climb to the sensor at more than ~3 degrees (the
/// others never pass over an object on the table). Computed once per frame.
pub fn probe_rays(sensor: DVec3, points: impl IntoIterator<Item = (u32, DVec3)>) -> Vec<ProbeRay> {
    points
        .into_iter()
        .filter_map(|(label, t)| {
            let d = sensor - t;
            // No sqrt: compare squares.
            (d.z > 0.0 && d.z * d.z > 0.0025 * d.length_squared() && t.is_finite()).then(|| ProbeRay {
                t,
                u: d * (1.0 / d.z),
                label,
            })
        })
        .collect()
}

/// [`free_space_probes`] from precomputed rays, skipping those labelled `skip_label`; rim probes
/// hidden from the sensor by one of `occluders` (other than `skip_label`) are dropped.
#[allow(clippy::too_many_arguments)] // each is a distinct geometric input, documented above
pub fn free_space_probes_from_rays(
    sensor: DVec3,
    rays: &[ProbeRay],
    skip_label: u32,
    occluders: &[Occluder],
    object: &[DVec3],
    footprint_min: DVec2,
    footprint_max: DVec2,
    foot_area: f64,
    top_m: f64,
    opts: &ProbeOptions,
) -> Vec<DVec3> {
    let mut out = Vec::new();
    let lo = footprint_min - DVec2::splat(opts.ring_m);
    let hi = footprint_max + DVec2::splat(opts.ring_m);
    let zmax = top_m + 0.02;
    // For each ray: the interval of heights [h0, h1] inside the grown box.
    let mut crossing: Vec<(DVec3, DVec3, f64, f64)> = Vec::new();
    let h_lo = opts.min_height_m;
    let h_hi = zmax.min(sensor.z);
    for ray in rays {
        if ray.label == skip_label {
            continue;
        }
        let (t, u) = (ray.t, ray.u);
        let (mut h0, mut h1) = (h_lo.max(t.z + 0.01), h_hi);
        if !ray.may_cross(lo, hi, h0, h1) {
            continue;
        }
        for k in 0..2 {
            let slope = u[k];
            let base = t[k] - slope * t.z;
            if slope.abs() < 1e-12 {
                if base < lo[k] || base > hi[k] {
                    h1 = f64::NEG_INFINITY;
                }
                continue;
            }
            let inv = 1.0 / slope;
            let (ha, hb) = ((lo[k] - base) * inv, (hi[k] - base) * inv);
            h0 = h0.max(ha.min(hb));
            h1 = h1.min(ha.max(hb));
        }
        if h1 > h0 {
            crossing.push((t, u, h0, h1));
        }
    }
    let stride = (crossing.len() as f64 / opts.max_table_rays.max(1) as f64).max(1.0);
    let mut i = 0.0;
    while (i as usize) < crossing.len() {
        let (t, dir, h0, h1) = crossing[i as usize];
        i += stride;
        for k in 0..opts.per_ray {
            let h = h0 + (h1 - h0) * (k as f64 + 0.5) / opts.per_ray as f64;
            out.push(t + dir * (h - t.z)); // dir is scaled to unit height
        }
    }
    if opts.top_rim_m > 0.0 && sensor.z > top_m + 0.05 {
        // Points within 6 mm of the top; the probes sit 3 mm below it. On a rounded top (jar
        // shoulders) the cross-section 3 mm down is still narrower than the band 6 mm down, so the
        // probes stay outside the true shape.
        let top_face: Vec<DVec2> = object.iter().filter(|p| p.z > top_m - 0.006).map(|p| p.truncate()).collect();
        let hull = crate::robot::hull::convex_hull(&top_face);
        // Only flat tops: a gable (a milk carton's roof) or a dome has a top band much narrower
        // than the footprint, and its rim says nothing about the body below.
        let top_area = crate::robot::hull::polygon_area(&hull);
        let flat = top_area >= opts.flat_top_fraction * foot_area;
        // The seen top reaches to within about one point spacing of the true rim: keep the probes
        // at least two spacings out, so a far or sparsely sampled top is not shrunk.
        let spacing = (top_area / top_face.len().max(1) as f64).sqrt();
        let rim = opts.top_rim_m.max(2.0 * spacing);
        if hull.len() >= 3 && flat {
            let centroid = hull.iter().copied().sum::<DVec2>() / hull.len() as f64;
            for i in 0..hull.len() {
                let (a, b) = (hull[i], hull[(i + 1) % hull.len()]);
                let steps = ((b - a).length() / 0.005).ceil().max(1.0) as usize;
                for s in 0..steps {
                    let p = a.lerp(b, s as f64 / steps as f64);
                    let Some(out_dir) = (p - centroid).try_normalize() else {
                        continue;
                    };
                    let q = (p + out_dir * rim).extend(top_m - 0.003);
                    // A rim the camera could not see (another object in front) says nothing.
                    if occluders.iter().any(|o| o.label != skip_label && o.blocks(q, sensor)) {
                        continue;
                    }
                    out.push(q);
                }
            }
        }
    }
    out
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
    fn probes_lie_on_seen_rays_inside_the_probe_box_and_outside_the_object() {
        let gt = Superquadric::upright([0.05, 0.03, 0.1], [0.1, 0.1], DVec3::new(0.8, 0.0, 0.1), 0.3);
        let sensor = DVec3::new(0.0, 0.0, 0.5);
        // Table points the sensor can see: a grid, minus those whose ray passes through the box.
        let mut table = Vec::new();
        for i in 0..120 {
            for j in 0..120 {
                let t = DVec3::new(0.5 + i as f64 * 0.005, -0.3 + j as f64 * 0.005, 0.0);
                let hidden = (1..100).any(|k| gt.inside_outside(t.lerp(sensor, k as f64 / 100.0)) < 1.0);
                if !hidden && gt.inside_outside(t) > 1.0 {
                    table.push(t);
                }
            }
        }
        let object = gt.sample_even(400);
        // Sparse on purpose: 400 points leave the top face with a spacing near 1 cm.
        let (lo, hi) = (DVec2::new(0.74, -0.06), DVec2::new(0.86, 0.06));
        let opts = ProbeOptions::default();
        let probes = free_space_probes(sensor, table.iter().copied(), &object, lo, hi, 0.01, 0.2, &opts);
        assert!(probes.len() > 100, "{} probes", probes.len());
        for p in &probes {
            assert!(p.x >= lo.x - opts.ring_m - 1e-9 && p.x <= hi.x + opts.ring_m + 1e-9, "{p}");
            assert!(p.z >= opts.min_height_m - 1e-9 && p.z <= 0.22 + 1e-9, "{p}");
            assert!(gt.radial_distance(*p) > -1e-6, "probe {p} inside the object");
        }
        // Some probes sit behind the object (away from the sensor), where a partial-view fit grows.
        assert!(probes.iter().any(|p| p.x > 0.85 && p.y.abs() < 0.03));
    }

    #[test]
    fn occluders_block_the_rays_that_pass_through_them_below_their_top() {
        let o = Occluder { label: 1, lo: DVec2::new(0.5, -0.05), hi: DVec2::new(0.6, 0.05), top_m: 0.25 };
        let sensor = DVec3::new(0.0, 0.0, 0.5);
        // Behind the occluder and lower than its top: hidden.
        assert!(o.blocks(DVec3::new(0.8, 0.0, 0.1), sensor));
        // Behind it but so high that the ray clears its top: seen.
        assert!(!o.blocks(DVec3::new(0.8, 0.0, 0.3), sensor));
        // Beside it: seen. In front of it: seen.
        assert!(!o.blocks(DVec3::new(0.8, 0.3, 0.1), sensor));
        assert!(!o.blocks(DVec3::new(0.3, 0.0, 0.1), sensor));
        assert!(segment_hits_box(DVec2::new(-1.0, 0.0), DVec2::new(1.0, 0.0), DVec2::splat(-0.1), DVec2::splat(0.1)));
        assert!(!segment_hits_box(DVec2::new(-1.0, 0.2), DVec2::new(1.0, 0.2), DVec2::splat(-0.1), DVec2::splat(0.1)));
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
