//! Triangle meshes of superquadrics and boxes, for the renderer and the physics colliders.
//!
//! Built with `libm` rather than the platform's maths library, so the same catalog gives the same
//! vertices (and so the same colliders and layouts) on every platform.

use glam::Vec3;

/// A vertex: object-frame position and outward unit normal (metres, unitless).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct Vertex {
    /// Position, object frame, m.
    pub position: [f32; 3],
    /// Outward unit normal, object frame.
    pub normal: [f32; 3],
}

/// An indexed triangle mesh (counter-clockwise seen from outside).
#[derive(Debug, Clone, Default)]
pub struct Mesh {
    /// Vertices.
    pub vertices: Vec<Vertex>,
    /// Triangles, three indices each.
    pub indices: Vec<u32>,
}

/// Signed power `sign(x) |x|^e`, zero at (and within rounding of) zero: `cos(pi / 2)` is
/// `6e-17`, whose 0.1-th power is 0.02, which would open a hole at the poles of a box.
fn spow(x: f64, e: f64) -> f64 {
    if x.abs() < 1e-12 {
        0.0
    } else {
        libm::copysign(libm::pow(libm::fabs(x), e), x)
    }
}

/// Superquadric surface mesh (DESIGN.md, Eq. 3) in its object frame: `n_eta` rings from pole to
/// pole, `n_omega` segments around; poles are single vertices. Normals are the analytic ones
/// (gradient of the inside-outside function).
pub fn superquadric_mesh(size_m: [f64; 3], shape: [f64; 2], n_eta: usize, n_omega: usize) -> Mesh {
    let [a1, a2, a3] = size_m;
    let [e1, e2] = shape;
    let n_eta = n_eta.max(3);
    let n_omega = n_omega.max(3);
    let mut mesh = Mesh::default();
    let pi = std::f64::consts::PI;
    // Rings strictly between the poles; eta spacing denser near the equator for small e1 is
    // unnecessary because the signed powers already pull samples towards the edges.
    for i in 0..=n_eta {
        let eta = -pi / 2.0 + pi * i as f64 / n_eta as f64;
        let (se, ce) = (libm::sin(eta), libm::cos(eta).max(0.0));
        for j in 0..n_omega {
            let omega = -pi + 2.0 * pi * j as f64 / n_omega as f64;
            let (so, co) = (libm::sin(omega), libm::cos(omega));
            let p = [a1 * spow(ce, e1) * spow(co, e2), a2 * spow(ce, e1) * spow(so, e2), a3 * spow(se, e1)];
            let n = [
                spow(ce, 2.0 - e1) * spow(co, 2.0 - e2) / a1,
                spow(ce, 2.0 - e1) * spow(so, 2.0 - e2) / a2,
                spow(se, 2.0 - e1) / a3,
            ];
            let len = libm::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
            let n = if len > 1e-12 {
                [n[0] / len, n[1] / len, n[2] / len]
            } else if i == 0 {
                [0.0, 0.0, -1.0]
            } else {
                [0.0, 0.0, 1.0]
            };
            let n = if i == 0 {
                [0.0, 0.0, -1.0]
            } else if i == n_eta {
                [0.0, 0.0, 1.0]
            } else {
                n
            };
            mesh.vertices.push(Vertex { position: p.map(|v| v as f32), normal: n.map(|v| v as f32) });
        }
    }
    let ring = |i: usize, j: usize| (i * n_omega + j % n_omega) as u32;
    for i in 0..n_eta {
        for j in 0..n_omega {
            let (a, b, c, d) = (ring(i, j), ring(i, j + 1), ring(i + 1, j + 1), ring(i + 1, j));
            mesh.indices.extend_from_slice(&[a, b, c, a, c, d]);
        }
    }
    mesh
}

/// An axis-aligned box `[-h, h]` with flat-shaded faces.
pub fn box_mesh(half_m: Vec3) -> Mesh {
    let mut mesh = Mesh::default();
    let faces: [(Vec3, Vec3, Vec3); 6] = [
        (Vec3::X, Vec3::Y, Vec3::Z),
        (Vec3::NEG_X, Vec3::NEG_Y, Vec3::Z),
        (Vec3::Y, Vec3::NEG_X, Vec3::Z),
        (Vec3::NEG_Y, Vec3::X, Vec3::Z),
        (Vec3::Z, Vec3::X, Vec3::Y),
        (Vec3::NEG_Z, Vec3::NEG_X, Vec3::Y),
    ];
    for (n, u, v) in faces {
        let base = mesh.vertices.len() as u32;
        for (su, sv) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            let p = (n + u * su + v * sv) * half_m;
            mesh.vertices.push(Vertex { position: p.to_array(), normal: n.to_array() });
        }
        mesh.indices.extend_from_slice(&[base, base + 1, base + 2, base, base + 2, base + 3]);
    }
    mesh
}

#[cfg(test)]
mod tests {
    use super::*;
    use gazepick_core::robot::superquadric::Superquadric;

    #[test]
    fn mesh_vertices_lie_on_the_surface_and_normals_point_out() {
        for (a, e) in [([0.1, 0.04, 0.15], [0.1, 0.1]), ([0.035, 0.034, 0.057], [0.3, 1.0])] {
            let sq = Superquadric::upright(a, e, glam::DVec3::ZERO, 0.0);
            let m = superquadric_mesh(a, e, 24, 48);
            for v in &m.vertices {
                let p = glam::Vec3::from(v.position).as_dvec3();
                assert!(sq.radial_distance(p).abs() < 1e-5, "off surface at {p}");
                let n = glam::Vec3::from(v.normal).as_dvec3();
                assert!((n.length() - 1.0).abs() < 1e-5);
                // Outward: stepping along the normal leaves the solid.
                assert!(sq.inside_outside(p + n * 1e-3) > 1.0, "normal points in at {p}");
            }
            assert!(m.indices.iter().all(|&i| (i as usize) < m.vertices.len()));
        }
    }

    #[test]
    fn triangles_wind_outward() {
        let m = superquadric_mesh([0.05, 0.04, 0.06], [0.5, 0.8], 16, 32);
        let mut outward = 0usize;
        for t in m.indices.chunks_exact(3) {
            let p = |k: usize| Vec3::from(m.vertices[t[k] as usize].position);
            let n = (p(1) - p(0)).cross(p(2) - p(0));
            let c = (p(0) + p(1) + p(2)) / 3.0;
            if n.length() > 1e-12 {
                outward += usize::from(n.dot(c) > 0.0);
                assert!(n.dot(c) > -1e-9, "inward triangle at {c}");
            }
        }
        assert!(outward > 100);
    }
}
