//! The superquadric (paper §4.2, DESIGN.md).
//!
//! Object frame: centred, `z` along the table normal. Semi-axes `a1, a2, a3` (m), shape exponents
//! `e1` (vertical profile) and `e2` (horizontal cross-section):
//!
//! ```text
//! F(x, y, z) = ( |x/a1|^(2/e2) + |y/a2|^(2/e2) )^(e2/e1) + |z/a3|^(2/e1)      (F < 1 inside)
//! ```
//!
//! All powers are taken in the log domain (`exp(e ln x)`), so far-away points do not overflow.

use glam::{DQuat, DVec3};
use serde::Serialize;

/// A posed superquadric: shape in its object frame and the pose of that frame in a parent frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Superquadric {
    /// Semi-axes `[a1, a2, a3]`, metres; `a3` is vertical.
    pub size_m: [f64; 3],
    /// Shape exponents `[e1, e2]`.
    pub shape: [f64; 2],
    /// Object centre in the parent frame, metres.
    pub center_m: DVec3,
    /// `parent_from_object` rotation.
    pub rotation: DQuat,
}

/// `ln F` and its gradient with respect to the local point and the shape parameters.
#[derive(Debug, Clone, Copy)]
pub struct LnFGrad {
    /// `ln F(q)`.
    pub ln_f: f64,
    /// `d ln F / d q` (object frame).
    pub d_q: DVec3,
    /// `d ln F / d [a1, a2, a3]`.
    pub d_a: [f64; 3],
    /// `d ln F / d [e1, e2]`.
    pub d_e: [f64; 2],
}

/// `ln(e^a + e^b)` and the weights `e^a / (e^a + e^b)`, `e^b / (e^a + e^b)`, with one `exp`
/// and one `ln`.
fn log_add_exp_weights(a: f64, b: f64) -> (f64, f64, f64) {
    let (hi, lo, a_is_hi) = if a >= b { (a, b, true) } else { (b, a, false) };
    let t = (lo - hi).exp();
    // t is in (0, 1]: ln(1 + t) loses nothing that matters here and is much cheaper than ln_1p.
    let s = hi + (1.0 + t).ln();
    let w_hi = 1.0 / (1.0 + t);
    let w_lo = t * w_hi;
    if a_is_hi {
        (s, w_hi, w_lo)
    } else {
        (s, w_lo, w_hi)
    }
}

/// Guarded `ln |x / a|`: |x| is floored at 1e-12 m, where the term's contribution is negligible.
fn ln_ratio(x: f64, a: f64) -> f64 {
    (x.abs().max(1e-12) / a).ln()
}

/// `ln F` at `q` (object frame) with its gradient. Sizes and exponents must be positive.
pub fn ln_inside_outside_grad(q: DVec3, a: [f64; 3], e: [f64; 2]) -> LnFGrad {
    let [a1, a2, a3] = a;
    let [e1, e2] = e;
    let (lx, ly, lz) = (ln_ratio(q.x, a1), ln_ratio(q.y, a2), ln_ratio(q.z, a3));
    let lnu = 2.0 / e2 * lx;
    let lnv = 2.0 / e2 * ly;
    let (lns, pu, pv) = log_add_exp_weights(lnu, lnv);
    let ln_g = e2 / e1 * lns;
    let ln_w = 2.0 / e1 * lz;
    let (ln_f, sg, sw) = log_add_exp_weights(ln_g, ln_w);
    let safe = |x: f64| {
        if x.abs() < 1e-12 {
            1e-12f64.copysign(x)
        } else {
            x
        }
    };
    let d_q =
        DVec3::new(sg * (2.0 / e1) * pu / safe(q.x), sg * (2.0 / e1) * pv / safe(q.y), sw * (2.0 / e1) / safe(q.z));
    let d_a = [-sg * (2.0 / e1) * pu / a1, -sg * (2.0 / e1) * pv / a2, -sw * (2.0 / e1) / a3];
    let d_e1 = -(sg * ln_g + sw * ln_w) / e1;
    let d_e2 = sg * (lns / e1 - 2.0 / (e1 * e2) * (pu * lx + pv * ly));
    LnFGrad { ln_f, d_q, d_a, d_e: [d_e1, d_e2] }
}

impl Superquadric {
    /// An upright superquadric (object `z` = parent `z`) rotated by `yaw_rad` about `z`.
    pub fn upright(size_m: [f64; 3], shape: [f64; 2], center_m: DVec3, yaw_rad: f64) -> Self {
        Self { size_m, shape, center_m, rotation: DQuat::from_rotation_z(yaw_rad) }
    }

    /// A point of the parent frame in the object frame.
    pub fn to_local(&self, p: DVec3) -> DVec3 {
        self.rotation.inverse() * (p - self.center_m)
    }

    /// A point of the object frame in the parent frame.
    pub fn to_parent(&self, q: DVec3) -> DVec3 {
        self.rotation * q + self.center_m
    }

    /// The inside-outside function `F` at a parent-frame point (`< 1` inside, `1` on the surface);
    /// saturates at `f64::MAX` far away instead of overflowing. NaN in, NaN out.
    pub fn inside_outside(&self, p: DVec3) -> f64 {
        if !p.is_finite() {
            return f64::NAN;
        }
        ln_inside_outside_grad(self.to_local(p), self.size_m, self.shape).ln_f.exp().min(f64::MAX)
    }

    /// Radial distance to the surface along the ray from the centre, metres: negative inside.
    /// The standard fitting metric (Solina & Bajcsy's radial Euclidean distance).
    pub fn radial_distance(&self, p: DVec3) -> f64 {
        let q = self.to_local(p);
        let g = ln_inside_outside_grad(q, self.size_m, self.shape);
        q.length() * (1.0 - (-0.5 * self.shape[0] * g.ln_f).exp())
    }

    /// The surface point in direction `dir` (object frame) from the centre: `dir * F(dir)^(-e1/2)`.
    pub fn radial_surface_point(&self, dir: DVec3) -> DVec3 {
        let g = ln_inside_outside_grad(dir, self.size_m, self.shape);
        dir * (-0.5 * self.shape[0] * g.ln_f).exp()
    }

    /// The surface as a triangle list (three points a triangle, parent frame): the parametric
    /// grid's `n_eta x n_omega` cells, two triangles each (what the Foxglove annotations and the
    /// live node's markers draw).
    pub fn triangle_list(&self, n_eta: usize, n_omega: usize) -> Vec<DVec3> {
        let g = self.sample_parametric(n_eta + 1, n_omega);
        let p = |i: usize, j: usize| g[i * n_omega + j % n_omega];
        let mut out = Vec::with_capacity(n_eta * n_omega * 6);
        for i in 0..n_eta {
            for j in 0..n_omega {
                out.extend([p(i, j), p(i, j + 1), p(i + 1, j + 1), p(i, j), p(i + 1, j + 1), p(i + 1, j)]);
            }
        }
        out
    }

    /// Surface samples by the paper's parametrisation (Eq. 3) on an `n_eta x n_omega` grid, in the
    /// parent frame. Dense near edges for small exponents, as the parametrisation is.
    pub fn sample_parametric(&self, n_eta: usize, n_omega: usize) -> Vec<DVec3> {
        let spow = |x: f64, e: f64| x.signum() * x.abs().powf(e);
        let [a1, a2, a3] = self.size_m;
        let [e1, e2] = self.shape;
        let mut out = Vec::with_capacity(n_eta * n_omega);
        for i in 0..n_eta {
            let eta = -std::f64::consts::FRAC_PI_2 + std::f64::consts::PI * i as f64 / (n_eta.max(2) - 1) as f64;
            for j in 0..n_omega {
                let omega = -std::f64::consts::PI + std::f64::consts::TAU * j as f64 / n_omega.max(1) as f64;
                let q = DVec3::new(
                    a1 * spow(eta.cos(), e1) * spow(omega.cos(), e2),
                    a2 * spow(eta.cos(), e1) * spow(omega.sin(), e2),
                    a3 * spow(eta.sin(), e1),
                );
                out.push(self.to_parent(q));
            }
        }
        out
    }

    /// `n` surface samples spread evenly in direction over the unit ellipsoid of the semi-axes
    /// (a Fibonacci sphere scaled by `a`, projected radially onto the surface), parent frame.
    /// Much more even than Eq. 3 for box-like shapes; used by [`surface_distance`].
    pub fn sample_even(&self, n: usize) -> Vec<DVec3> {
        let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
        let a = DVec3::from(self.size_m);
        (0..n)
            .map(|i| {
                let z = 1.0 - 2.0 * (i as f64 + 0.5) / n as f64;
                let r = (1.0 - z * z).max(0.0).sqrt();
                let phi = golden * i as f64;
                let dir = DVec3::new(r * phi.cos(), r * phi.sin(), z) * a;
                self.to_parent(self.radial_surface_point(dir))
            })
            .collect()
    }

    /// Yaw of the object's x axis about the parent's z axis, radians in `(-pi, pi]`.
    pub fn yaw_rad(&self) -> f64 {
        let x = self.rotation * DVec3::X;
        x.y.atan2(x.x)
    }

    /// Volume, m³ (Jaklič et al.: `2 a1 a2 a3 e1 e2 B(e1/2 + 1, e1) B(e2/2, e2/2)`).
    pub fn volume_m3(&self) -> f64 {
        let [a1, a2, a3] = self.size_m;
        let [e1, e2] = self.shape;
        2.0 * a1 * a2 * a3 * e1 * e2 * beta(e1 / 2.0 + 1.0, e1) * beta(e2 / 2.0, e2 / 2.0)
    }
}

fn beta(x: f64, y: f64) -> f64 {
    (ln_gamma(x) + ln_gamma(y) - ln_gamma(x + y)).exp()
}

/// Lanczos approximation of ln Γ(x) for x > 0 (|error| < 1e-13).
fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        return (std::f64::consts::PI / (std::f64::consts::PI * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let mut a = G[0];
    let t = x + 7.5;
    for (i, g) in G.iter().enumerate().skip(1) {
        a += g / (x + i as f64);
    }
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + a.ln()
}

/// The paper's error metric: mean symmetric surface distance between two superquadrics, metres.
/// Each surface is sampled evenly with `n` points; the distance of each sample to the nearest
/// sample of the other surface is averaged over both directions. Returns NaN if either has NaN.
pub fn surface_distance(a: &Superquadric, b: &Superquadric, n: usize) -> f64 {
    let pa = a.sample_even(n);
    let pb = b.sample_even(n);
    if pa.iter().chain(&pb).any(|p| !p.is_finite()) || n == 0 {
        return f64::NAN;
    }
    let one_way = |from: &[DVec3], to: &[DVec3]| -> f64 {
        from.iter().map(|p| to.iter().map(|q| p.distance_squared(*q)).fold(f64::INFINITY, f64::min).sqrt()).sum::<f64>()
            / from.len() as f64
    };
    0.5 * (one_way(&pa, &pb) + one_way(&pb, &pa))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sq() -> Superquadric {
        Superquadric::upright([0.1, 0.04, 0.15], [0.3, 0.6], DVec3::new(0.5, -0.2, 0.15), 0.7)
    }

    #[test]
    fn parametric_samples_lie_on_the_surface() {
        let s = sq();
        for p in s.sample_parametric(20, 40) {
            let f = s.inside_outside(p);
            assert!((f - 1.0).abs() < 1e-6, "F = {f} at {p}");
            assert!(s.radial_distance(p).abs() < 1e-9);
        }
        for p in s.sample_even(500) {
            assert!((s.inside_outside(p) - 1.0).abs() < 1e-9);
        }
        assert!(s.inside_outside(s.center_m + DVec3::new(0.0, 0.0, 0.05)) < 1.0);
        assert!(s.inside_outside(s.center_m + DVec3::new(0.0, 0.0, 0.5)) > 1.0);
        assert!(s.inside_outside(DVec3::splat(1e6)).is_finite(), "no overflow far away");
        assert!(s.inside_outside(DVec3::NAN).is_nan());
        let r = s.radial_distance(s.center_m + DVec3::new(0.0, 0.0, 0.25));
        assert!((r - 0.10).abs() < 1e-9, "{r}");
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let q = DVec3::new(0.03, -0.02, 0.07);
        let a = [0.1, 0.04, 0.15];
        let e = [0.3, 0.6];
        let g = ln_inside_outside_grad(q, a, e);
        let h = 1e-7;
        let f = |q: DVec3, a: [f64; 3], e: [f64; 2]| ln_inside_outside_grad(q, a, e).ln_f;
        for k in 0..3 {
            let mut dq = DVec3::ZERO;
            dq[k] = h;
            let num = (f(q + dq, a, e) - f(q - dq, a, e)) / (2.0 * h);
            assert!((num - g.d_q[k]).abs() < 1e-5 * num.abs().max(1.0), "dq{k}: {num} vs {}", g.d_q[k]);
            let (mut ap, mut am) = (a, a);
            ap[k] += h;
            am[k] -= h;
            let num = (f(q, ap, e) - f(q, am, e)) / (2.0 * h);
            assert!((num - g.d_a[k]).abs() < 1e-5 * num.abs().max(1.0), "da{k}");
        }
        for k in 0..2 {
            let (mut ep, mut em) = (e, e);
            ep[k] += h;
            em[k] -= h;
            let num = (f(q, a, ep) - f(q, a, em)) / (2.0 * h);
            assert!((num - g.d_e[k]).abs() < 1e-5 * num.abs().max(1.0), "de{k}: {num} vs {}", g.d_e[k]);
        }
    }

    #[test]
    fn volume_of_known_shapes_and_surface_distance() {
        let sphere = Superquadric::upright([0.1; 3], [1.0, 1.0], DVec3::ZERO, 0.0);
        let v = 4.0 / 3.0 * std::f64::consts::PI * 1e-3;
        assert!((sphere.volume_m3() - v).abs() < 1e-9 * v.max(1.0));
        let cyl = Superquadric::upright([0.1, 0.1, 0.1], [1e-3, 1.0], DVec3::ZERO, 0.0);
        assert!((cyl.volume_m3() - std::f64::consts::PI * 0.01 * 0.2).abs() < 1e-4);
        assert!(surface_distance(&sphere, &sphere, 300) < 0.01);
        let mut moved = sphere;
        moved.center_m.x += 0.02;
        let d = surface_distance(&sphere, &moved, 1500);
        assert!((0.008..0.02).contains(&d), "{d}");
    }
}
