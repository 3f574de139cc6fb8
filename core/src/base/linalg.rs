//! Small dense linear algebra: a symmetric 3x3 eigen-solver and a damped normal-equation solve.

use glam::{DMat3, DVec3};

/// Eigen-decomposition of a symmetric 3x3 matrix by cyclic Jacobi rotations.
/// Returns eigenvalues ascending with their unit eigenvectors.
pub(crate) fn sym_eigen3(m: DMat3) -> ([f64; 3], [DVec3; 3]) {
    let mut a = [
        [m.x_axis.x, m.y_axis.x, m.z_axis.x],
        [m.x_axis.y, m.y_axis.y, m.z_axis.y],
        [m.x_axis.z, m.y_axis.z, m.z_axis.z],
    ];
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _sweep in 0..32 {
        let off = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
        if off < 1e-30 {
            break;
        }
        for (p, q) in [(0usize, 1usize), (0, 2), (1, 2)] {
            if a[p][q].abs() < 1e-300 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            for k in 0..3 {
                let akp = a[k][p];
                let akq = a[k][q];
                a[k][p] = c * akp - s * akq;
                a[k][q] = s * akp + c * akq;
            }
            for k in 0..3 {
                let apk = a[p][k];
                let aqk = a[q][k];
                a[p][k] = c * apk - s * aqk;
                a[q][k] = s * apk + c * aqk;
            }
            for row in &mut v {
                let vkp = row[p];
                let vkq = row[q];
                row[p] = c * vkp - s * vkq;
                row[q] = s * vkp + c * vkq;
            }
        }
    }
    let mut idx = [0usize, 1, 2];
    idx.sort_by(|&i, &j| a[i][i].total_cmp(&a[j][j]));
    let vals = [a[idx[0]][idx[0]], a[idx[1]][idx[1]], a[idx[2]][idx[2]]];
    let vecs = idx.map(|k| DVec3::new(v[0][k], v[1][k], v[2][k]));
    (vals, vecs)
}

/// Solve `A x = b` for a symmetric positive-definite `n x n` matrix (row-major) by Cholesky.
/// `None` when `A` is not positive definite.
pub fn cholesky_solve<const N: usize>(a: &[[f64; N]; N], b: &[f64; N]) -> Option<[f64; N]> {
    let mut l = [[0.0; N]; N];
    for i in 0..N {
        for j in 0..=i {
            let mut sum = a[i][j];
            for k in 0..j {
                sum -= l[i][k] * l[j][k];
            }
            if i == j {
                if sum <= 0.0 || !sum.is_finite() {
                    return None;
                }
                l[i][i] = sum.sqrt();
            } else {
                l[i][j] = sum / l[j][j];
            }
        }
    }
    let mut y = [0.0; N];
    for i in 0..N {
        let mut sum = b[i];
        for k in 0..i {
            sum -= l[i][k] * y[k];
        }
        y[i] = sum / l[i][i];
    }
    let mut x = [0.0; N];
    for i in (0..N).rev() {
        let mut sum = y[i];
        for k in i + 1..N {
            sum -= l[k][i] * x[k];
        }
        x[i] = sum / l[i][i];
    }
    Some(x)
}

/// Largest translation of a transform accepted, m: 100 km holds any robot's world; beyond it a
/// value was written in other units or is garbage.
pub const MAX_TRANSLATION_M: f64 = 1e5;

/// A rigid transform from a translation (m) and a quaternion `[x, y, z, w]`, by the one rule
/// TF messages and `--pose` files share: the quaternion must be finite and of length 1 within
/// 0.005 (as tf2 asks; it is then normalised), the translation finite and within
/// [`MAX_TRANSLATION_M`]. `Err` says what is wrong, with the values.
pub fn rigid_from_parts(
    translation_m: [f64; 3],
    rotation_xyzw: [f64; 4],
) -> std::result::Result<glam::DAffine3, String> {
    let [x, y, z, w] = rotation_xyzw;
    let q = glam::DQuat::from_xyzw(x, y, z, w);
    let len = q.length();
    if !(len.is_finite() && (len - 1.0).abs() <= 5e-3) {
        return Err(format!("rotation {rotation_xyzw:?} is not a unit quaternion (length {len})"));
    }
    if !translation_m.iter().all(|v| v.is_finite() && v.abs() <= MAX_TRANSLATION_M) {
        return Err(format!("translation {translation_m:?} m is not finite or beyond {MAX_TRANSLATION_M} m"));
    }
    Ok(glam::DAffine3::from_rotation_translation(q / len, glam::DVec3::from(translation_m)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rigid_transforms_follow_one_rule() {
        let a = rigid_from_parts([1.0, 2.0, 3.0], [0.0, 0.0, 0.0, 1.002]).expect("near unit: normalised");
        assert!((a.matrix3.determinant() - 1.0).abs() < 1e-12);
        for (t, q, why) in [
            ([0.0; 3], [0.0; 4], "not a unit quaternion"),
            ([0.0; 3], [0.0, 0.0, 0.0, 0.9], "length 0.9"),
            ([0.0, f64::NAN, 0.0], [0.0, 0.0, 0.0, 1.0], "not finite"),
            ([1e300, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], "beyond"),
        ] {
            let e = rigid_from_parts(t, q).expect_err(why);
            assert!(e.contains(why), "{e}");
        }
    }

    #[test]
    fn eigen_of_a_rotated_diagonal() {
        let r = DMat3::from_euler(glam::EulerRot::ZYX, 0.3, -0.7, 1.1);
        let d = DMat3::from_diagonal(DVec3::new(3.0, 0.5, 1.5));
        let (vals, vecs) = sym_eigen3(r * d * r.transpose());
        assert!((vals[0] - 0.5).abs() < 1e-10 && (vals[1] - 1.5).abs() < 1e-10 && (vals[2] - 3.0).abs() < 1e-10);
        assert!((vecs[0].dot(r.y_axis)).abs() > 1.0 - 1e-10);
    }

    #[test]
    fn cholesky_solves_and_rejects_indefinite() {
        let a = [[4.0, 1.0, 0.0], [1.0, 3.0, 0.5], [0.0, 0.5, 2.0]];
        let x = cholesky_solve(&a, &[1.0, 2.0, 3.0]).expect("spd");
        for i in 0..3 {
            let r: f64 = (0..3).map(|j| a[i][j] * x[j]).sum();
            assert!((r - [1.0, 2.0, 3.0][i]).abs() < 1e-12);
        }
        assert!(cholesky_solve(&[[1.0, 2.0], [2.0, 1.0]], &[1.0, 1.0]).is_none());
    }
}
