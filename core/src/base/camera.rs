//! Pinhole cameras with lens distortion.
//!
//! Pixel coordinates: `u` right, `v` down, origin at the centre of the top-left pixel (OpenCV / ROS).
//! Camera optical frame: x right, y down, z forward (REP-103 `_optical`), metres.
//!
//! Distortion follows OpenCV: coefficients `k1 k2 p1 p2 k3` (ROS `plumb_bob`) and
//! `k1 k2 p1 p2 k3 k4 k5 k6` (ROS `rational_polynomial`, what Pupil Labs ships in
//! `scene_camera.json`).

use glam::{DVec2, DVec3};
use serde::Deserialize;

use crate::{Error, Result};

/// Lens distortion model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Distortion {
    /// No distortion (rectified images).
    None,
    /// ROS `plumb_bob`: `[k1, k2, p1, p2, k3]`.
    PlumbBob([f64; 5]),
    /// ROS `rational_polynomial` / OpenCV rational: `[k1, k2, p1, p2, k3, k4, k5, k6]`.
    Rational([f64; 8]),
}

impl Distortion {
    /// All eight coefficients in OpenCV order, zero-padded.
    fn coefficients(&self) -> [f64; 8] {
        match *self {
            Distortion::None => [0.0; 8],
            Distortion::PlumbBob([k1, k2, p1, p2, k3]) => [k1, k2, p1, p2, k3, 0.0, 0.0, 0.0],
            Distortion::Rational(c) => c,
        }
    }

    /// Distort normalised coordinates (`x/z`, `y/z`). `None` where the rational denominator vanishes.
    pub fn distort(&self, n: DVec2) -> Option<DVec2> {
        if matches!(self, Distortion::None) {
            return Some(n);
        }
        let [k1, k2, p1, p2, k3, k4, k5, k6] = self.coefficients();
        let (x, y) = (n.x, n.y);
        let r2 = x * x + y * y;
        let r4 = r2 * r2;
        let r6 = r4 * r2;
        let num = 1.0 + k1 * r2 + k2 * r4 + k3 * r6;
        let den = 1.0 + k4 * r2 + k5 * r4 + k6 * r6;
        if den.abs() < 1e-12 {
            return None;
        }
        let radial = num / den;
        let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        Some(DVec2::new(xd, yd))
    }

    /// Invert [`Distortion::distort`] by Newton's method from OpenCV's fixed-point start.
    /// `None` when it does not converge (a point outside the model's valid field of view).
    pub fn undistort(&self, d: DVec2) -> Option<DVec2> {
        if matches!(self, Distortion::None) {
            return Some(d);
        }
        let mut n = d;
        for _ in 0..30 {
            let f = self.distort(n)? - d;
            if f.length_squared() < 1e-24 {
                return Some(n);
            }
            // Central-difference Jacobian: 2x2, cheap, and exact enough for Newton's quadratic steps.
            let h = 1e-7;
            let jx = (self.distort(n + DVec2::X * h)? - self.distort(n - DVec2::X * h)?) / (2.0 * h);
            let jy = (self.distort(n + DVec2::Y * h)? - self.distort(n - DVec2::Y * h)?) / (2.0 * h);
            let det = jx.x * jy.y - jy.x * jx.y;
            if det.abs() < 1e-12 {
                return None;
            }
            let step = DVec2::new(jy.y * f.x - jy.x * f.y, -jx.y * f.x + jx.x * f.y) / det;
            n -= step;
            if !n.is_finite() {
                return None;
            }
        }
        let f = self.distort(n)? - d;
        (f.length() < 1e-9).then_some(n)
    }
}

/// Smallest focal length accepted, px.
pub const MIN_FOCAL_PX: f64 = 1e-3;
/// Largest focal length accepted, px.
pub const MAX_FOCAL_PX: f64 = 1e5;
/// Largest distortion coefficient accepted (by magnitude).
pub const MAX_DISTORTION: f64 = 1e3;

/// A calibrated pinhole camera: intrinsics, distortion and image size.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CameraModel {
    /// Image width in pixels.
    pub width_px: u32,
    /// Image height in pixels.
    pub height_px: u32,
    /// Focal length along u, pixels.
    pub fx: f64,
    /// Focal length along v, pixels.
    pub fy: f64,
    /// Principal point u, pixels.
    pub cx: f64,
    /// Principal point v, pixels.
    pub cy: f64,
    /// Lens distortion.
    pub distortion: Distortion,
}

impl CameraModel {
    /// A distortion-free camera; validates the parameters.
    pub fn pinhole(width_px: u32, height_px: u32, fx: f64, fy: f64, cx: f64, cy: f64) -> Result<Self> {
        let cam = Self { width_px, height_px, fx, fy, cx, cy, distortion: Distortion::None };
        cam.validate()?;
        Ok(cam)
    }

    /// The Asus Xtion / PrimeSense RGB calibration at 640x480 (DESIGN.md).
    pub fn xtion() -> Self {
        Self { width_px: 640, height_px: 480, fx: 543.0, fy: 543.5, cx: 317.1, cy: 255.9, distortion: Distortion::None }
    }

    /// The Pupil Invisible scene camera at 1088x1080 with its rational distortion (DESIGN.md).
    pub fn pupil_invisible() -> Self {
        Self {
            width_px: 1088,
            height_px: 1080,
            fx: 761.3,
            fy: 760.1,
            cx: 529.4,
            cy: 520.9,
            distortion: Distortion::Rational([-0.1252, 0.1007, 0.00068, -0.00017, 0.0172, 0.2028, 0.0103, 0.0633]),
        }
    }

    /// The distortion coefficients in ROS order and length (empty, 5 or 8).
    pub fn distortion_coefficients(&self) -> Vec<f64> {
        match self.distortion {
            Distortion::None => Vec::new(),
            Distortion::PlumbBob(c) => c.to_vec(),
            Distortion::Rational(c) => c.to_vec(),
        }
    }

    /// The checks every camera passes: a size, focal lengths and principal point of a real
    /// camera, finite and bounded distortion.
    fn validate(&self) -> Result<()> {
        let bad = |field: &'static str, value: f64, message: &'static str| {
            Err(Error::Camera { field, value: value.to_string(), message })
        };
        if self.width_px == 0 || self.height_px == 0 || self.width_px > 65_536 || self.height_px > 65_536 {
            return Err(Error::Camera {
                field: "width/height",
                value: format!("{}x{}", self.width_px, self.height_px),
                message: "image size must be 1..=65536 px on each side",
            });
        }
        for (field, v) in [("fx", self.fx), ("fy", self.fy)] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, v, "focal length must be finite and positive");
            }
            // A real camera's focal length in pixels: from a fisheye's ~100 to a telephoto's
            // tens of thousands. Outside, the values were written in other units or are garbage.
            if !(MIN_FOCAL_PX..=MAX_FOCAL_PX).contains(&v) {
                return bad(field, v, "focal length must be within 1e-3..=1e5 px");
            }
        }
        // The principal point may lie far outside the image: a crop's, or a window of a wider
        // virtual camera (the renderer's), so only finiteness is asked.
        for (field, v) in [("cx", self.cx), ("cy", self.cy)] {
            if !v.is_finite() {
                return bad(field, v, "principal point must be finite");
            }
        }
        if let Some(c) = self.distortion.coefficients().iter().find(|c| c.abs() > MAX_DISTORTION) {
            return Err(Error::Camera {
                field: "D",
                value: c.to_string(),
                message: "distortion coefficients must be within -1e3..=1e3",
            });
        }
        if self.distortion.coefficients().iter().any(|c| !c.is_finite()) {
            return Err(Error::Camera {
                field: "D",
                value: format!("{:?}", self.distortion),
                message: "distortion coefficients must be finite",
            });
        }
        Ok(())
    }

    /// Project a point in the camera optical frame (m) to pixels. `None` behind the camera
    /// (`z <= 0`), for non-finite input, or where the distortion model is undefined. The pixel may lie
    /// outside the image; see [`CameraModel::contains`].
    pub fn project(&self, p_in_camera: DVec3) -> Option<DVec2> {
        if !(p_in_camera.is_finite() && p_in_camera.z > 0.0) {
            return None;
        }
        let n = DVec2::new(p_in_camera.x / p_in_camera.z, p_in_camera.y / p_in_camera.z);
        let d = self.distortion.distort(n)?;
        Some(DVec2::new(self.fx * d.x + self.cx, self.fy * d.y + self.cy))
    }

    /// The ray through a pixel, as the point at depth `z = 1` in the optical frame. `None` where the
    /// distortion cannot be inverted or the input is not finite.
    pub fn unproject(&self, pixel: DVec2) -> Option<DVec3> {
        if !pixel.is_finite() {
            return None;
        }
        let d = DVec2::new((pixel.x - self.cx) / self.fx, (pixel.y - self.cy) / self.fy);
        let n = self.distortion.undistort(d)?;
        Some(DVec3::new(n.x, n.y, 1.0))
    }

    /// Whether a pixel lies inside the image (pixel centres at integers, edges at -0.5 and size-0.5).
    pub fn contains(&self, pixel: DVec2) -> bool {
        pixel.x >= -0.5
            && pixel.y >= -0.5
            && pixel.x < self.width_px as f64 - 0.5
            && pixel.y < self.height_px as f64 - 0.5
    }

    /// Rays (`z = 1` points) of every pixel, row-major. Computed once per camera for
    /// `cloud_from_depth`; pixels whose distortion cannot be inverted get NaN.
    pub fn ray_table(&self) -> Vec<DVec3> {
        let mut rays = Vec::with_capacity(self.width_px as usize * self.height_px as usize);
        for v in 0..self.height_px {
            for u in 0..self.width_px {
                rays.push(self.unproject(DVec2::new(u as f64, v as f64)).unwrap_or(DVec3::NAN));
            }
        }
        rays
    }

    /// From a ROS `sensor_msgs/CameraInfo` (either ROS 1 `K`/`D` or ROS 2 `k`/`d` names).
    pub fn from_camera_info(info: &CameraInfo) -> Result<Self> {
        let k = info.k;
        let model = info.distortion_model.trim();
        let d = &info.d;
        let all_zero = d.iter().all(|c| *c == 0.0);
        let distortion = match model {
            _ if all_zero => Distortion::None,
            "plumb_bob" | "" if d.len() == 5 => Distortion::PlumbBob([d[0], d[1], d[2], d[3], d[4]]),
            "rational_polynomial" if d.len() == 8 => {
                Distortion::Rational([d[0], d[1], d[2], d[3], d[4], d[5], d[6], d[7]])
            }
            // OpenCV accepts 4 plumb_bob coefficients (k3 = 0); rational with 5 means k4..k6 = 0.
            "plumb_bob" | "rational_polynomial" if d.len() == 4 => Distortion::PlumbBob([d[0], d[1], d[2], d[3], 0.0]),
            "rational_polynomial" if d.len() == 5 => {
                Distortion::Rational([d[0], d[1], d[2], d[3], d[4], 0.0, 0.0, 0.0])
            }
            "plumb_bob" | "rational_polynomial" | "" => {
                return Err(Error::Camera {
                    field: "D",
                    value: format!("{} coefficients", d.len()),
                    message: "plumb_bob takes 4 or 5 coefficients, rational_polynomial 5 or 8",
                })
            }
            other => {
                return Err(Error::Camera {
                    field: "distortion_model",
                    value: other.to_string(),
                    message: "supported: plumb_bob, rational_polynomial",
                })
            }
        };
        let cam =
            Self { width_px: info.width, height_px: info.height, fx: k[0], fy: k[4], cx: k[2], cy: k[5], distortion };
        cam.validate()?;
        Ok(cam)
    }

    /// From a ROS CameraInfo written as JSON (message field names, ROS 1 or ROS 2 case).
    pub fn from_camera_info_json(bytes: &[u8]) -> Result<Self> {
        let info: CameraInfo =
            serde_json::from_slice(bytes).map_err(|error| Error::Json { what: "camera info", error })?;
        Self::from_camera_info(&info)
    }

    /// From a Pupil Labs `scene_camera.json` (Pupil Cloud export or Neon/Invisible native). The file
    /// carries no image size, so the caller passes it (1088x1080 Invisible, 1600x1200 Neon).
    pub fn from_pupil_scene_camera_json(bytes: &[u8], width_px: u32, height_px: u32) -> Result<Self> {
        let sc: PupilSceneCamera =
            serde_json::from_slice(bytes).map_err(|error| Error::Json { what: "scene_camera.json", error })?;
        let m = sc.camera_matrix;
        let coeffs: Vec<f64> = match (sc.distortion_coefficients, sc.dist_coefs) {
            (Some(d), _) | (None, Some(d)) => d.flatten(),
            (None, None) => {
                return Err(Error::Camera {
                    field: "distortion_coefficients",
                    value: "missing".into(),
                    message: "scene_camera.json needs distortion_coefficients or dist_coefs",
                })
            }
        };
        let info = CameraInfo {
            width: width_px,
            height: height_px,
            distortion_model: if coeffs.len() > 5 { "rational_polynomial" } else { "plumb_bob" }.into(),
            d: coeffs,
            k: [m[0][0], m[0][1], m[0][2], m[1][0], m[1][1], m[1][2], m[2][0], m[2][1], m[2][2]],
        };
        Self::from_camera_info(&info)
    }
}

/// The fields of `sensor_msgs/CameraInfo` the core uses. Deserialises from either naming.
#[derive(Debug, Clone, Deserialize, PartialEq)]
pub struct CameraInfo {
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// `plumb_bob` or `rational_polynomial`.
    #[serde(default)]
    pub distortion_model: String,
    /// Distortion coefficients.
    #[serde(alias = "D", default)]
    pub d: Vec<f64>,
    /// Row-major 3x3 intrinsic matrix.
    #[serde(alias = "K")]
    pub k: [f64; 9],
}

#[derive(Deserialize)]
struct PupilSceneCamera {
    camera_matrix: [[f64; 3]; 3],
    #[serde(default)]
    distortion_coefficients: Option<Coeffs>,
    #[serde(default)]
    dist_coefs: Option<Coeffs>,
}

/// Pupil Labs writes the coefficients either flat or as a 1xN nested list.
#[derive(Deserialize)]
#[serde(untagged)]
enum Coeffs {
    Flat(Vec<f64>),
    Nested(Vec<Vec<f64>>),
}

impl Coeffs {
    fn flatten(self) -> Vec<f64> {
        match self {
            Coeffs::Flat(v) => v,
            Coeffs::Nested(v) => v.into_iter().flatten().collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn project_unproject_round_trip_with_rational_distortion() {
        let cam = CameraModel::pupil_invisible();
        for (u, v) in [(0.0, 0.0), (529.4, 520.9), (1087.0, 1079.0), (100.0, 900.0), (800.0, 300.0)] {
            let ray = cam.unproject(DVec2::new(u, v)).expect("corner rays invert");
            let px = cam.project(ray * 0.7).expect("projects");
            assert!((px - DVec2::new(u, v)).length() < 1e-6, "{u},{v} -> {px}");
        }
    }

    #[test]
    fn plumb_bob_round_trip_and_known_projection() {
        let info = CameraInfo {
            width: 640,
            height: 480,
            distortion_model: "plumb_bob".into(),
            d: vec![0.05, -0.1, 0.001, -0.0005, 0.02],
            k: [543.0, 0.0, 317.1, 0.0, 543.5, 255.9, 0.0, 0.0, 1.0],
        };
        let cam = CameraModel::from_camera_info(&info).expect("valid");
        // Principal ray is undistorted.
        let c = cam.project(DVec3::new(0.0, 0.0, 2.0)).expect("projects");
        assert!((c - DVec2::new(317.1, 255.9)).length() < 1e-12);
        for (u, v) in [(0.0, 0.0), (639.0, 479.0), (320.0, 10.0)] {
            let ray = cam.unproject(DVec2::new(u, v)).expect("inverts");
            let px = cam.project(ray).expect("projects");
            assert!((px - DVec2::new(u, v)).length() < 1e-6);
        }
        assert!(cam.project(DVec3::new(0.0, 0.0, -1.0)).is_none());
        assert!(cam.project(DVec3::new(f64::NAN, 0.0, 1.0)).is_none());
    }

    #[test]
    fn camera_info_json_both_namings_and_errors() {
        let ros1 = br#"{"width":640,"height":480,"distortion_model":"plumb_bob","D":[0,0,0,0,0],
            "K":[570.34,0,319.5,0,570.34,239.5,0,0,1]}"#;
        let cam = CameraModel::from_camera_info_json(ros1).expect("ros1");
        assert_eq!(cam.distortion, Distortion::None);
        assert_eq!(cam.fx, 570.34);
        let ros2 = br#"{"width":640,"height":480,"distortion_model":"equidistant","d":[0.1,0,0,0],
            "k":[570.34,0,319.5,0,570.34,239.5,0,0,1]}"#;
        let err = CameraModel::from_camera_info_json(ros2).expect_err("unknown model");
        assert!(err.to_string().contains("equidistant"), "{err}");
        let zero_f = br#"{"width":640,"height":480,"d":[],"k":[0,0,319.5,0,570,239.5,0,0,1]}"#;
        let err = CameraModel::from_camera_info_json(zero_f).expect_err("fx = 0");
        assert!(err.to_string().contains("fx"), "{err}");
        let err = CameraModel::from_camera_info_json(b"{\"width\": 3").expect_err("truncated");
        assert!(err.to_string().contains("camera info"), "{err}");
        // Values no camera has: named by field.
        for (k, d, field) in [
            ("[1e-300,0,319.5,0,570,239.5,0,0,1]", "[]", "fx"),
            ("[570,0,319.5,0,2e5,239.5,0,0,1]", "[]", "fy"),
            ("[570,0,319.5,0,570,239.5,0,0,1]", "[5000,0,0,0,0]", "D"),
        ] {
            let json = format!(r#"{{"width":640,"height":480,"distortion_model":"plumb_bob","d":{d},"k":{k}}}"#);
            let err = CameraModel::from_camera_info_json(json.as_bytes()).expect_err(field).to_string();
            assert!(err.contains(field), "{field}: {err}");
        }
    }

    #[test]
    fn pupil_scene_camera_json_both_layouts() {
        let cloud = br#"{"camera_matrix":[[761.3,0,529.4],[0,760.1,520.9],[0,0,1]],
          "distortion_coefficients":[-0.1252,0.1007,0.00068,-0.00017,0.0172,0.2028,0.0103,0.0633],
          "serial_number":"x"}"#;
        let a = CameraModel::from_pupil_scene_camera_json(cloud, 1088, 1080).expect("cloud layout");
        assert_eq!(a, CameraModel::pupil_invisible());
        let native = br#"{"camera_matrix":[[761.3,0,529.4],[0,760.1,520.9],[0,0,1]],
          "dist_coefs":[[-0.1252,0.1007,0.00068,-0.00017,0.0172,0.2028,0.0103,0.0633]]}"#;
        let b = CameraModel::from_pupil_scene_camera_json(native, 1088, 1080).expect("native layout");
        assert_eq!(a, b);
        let none = br#"{"camera_matrix":[[761.3,0,529.4],[0,760.1,520.9],[0,0,1]]}"#;
        assert!(CameraModel::from_pupil_scene_camera_json(none, 1088, 1080).is_err());
    }
}
