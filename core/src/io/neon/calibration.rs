//! Neon's scene camera calibration (`calibration.bin`).

use crate::base::camera::{CameraModel, Distortion};
use crate::io::neon::dtype::{read_scalar, Scalar};
use crate::{Error, Result};

/// Neon's `calibration.bin`: version, serial, then the scene camera's 3x3 matrix, 8 distortion
/// coefficients and 4x4 extrinsics, the same for the right and left eye cameras (f64), and a
/// CRC-32 of everything before it. Returns the scene camera at 1600x1200.
pub fn neon_scene_camera(bytes: &[u8]) -> Result<CameraModel> {
    const SIZE: usize = 1 + 6 + 3 * (9 + 8 + 16) * 8 + 4;
    let bad = |message: String| Error::Table { file: "calibration.bin".into(), line: 0, column: "-".into(), message };
    if bytes.len() != SIZE {
        return Err(bad(format!("{} bytes, a Neon calibration has {SIZE}", bytes.len())));
    }
    let (body, tail) = bytes.split_at(SIZE - 4);
    let saved = u32::from_le_bytes([tail[0], tail[1], tail[2], tail[3]]);
    let calculated = crc32fast::hash(body);
    if saved != calculated {
        return Err(Error::BadFileCrc { file: "calibration.bin".into(), saved, calculated });
    }
    let f = |i: usize| read_scalar(body, 7 + 8 * i, Scalar::F64).0;
    let mut d = [0.0; 8];
    for (k, v) in d.iter_mut().enumerate() {
        *v = f(9 + k);
    }
    let cam = CameraModel {
        width_px: 1600,
        height_px: 1200,
        fx: f(0),
        fy: f(4),
        cx: f(2),
        cy: f(5),
        distortion: Distortion::Rational(d),
    };
    // Re-validate through the public constructor's checks.
    CameraModel::pinhole(cam.width_px, cam.height_px, cam.fx, cam.fy, cam.cx, cam.cy)?;
    if d.iter().any(|v| !v.is_finite()) {
        return Err(bad(format!("non-finite distortion {d:?}")));
    }
    Ok(cam)
}
