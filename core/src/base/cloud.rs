//! Point clouds and depth images.
//!
//! A [`PointCloud`] stores points in one frame (named by the caller: the robot's `base`, or a
//! camera's optical frame) together with the sensor origin in that frame, which the table-plane
//! orientation and the free-space constraints of the superquadric fit use. Organized clouds keep
//! their image layout (`width x height`), with NaN for invalid pixels.

use glam::{DAffine3, DVec2, DVec3, Vec3};

use crate::base::camera::CameraModel;
use crate::{Error, Result};

/// Largest image side accepted from files (pixels).
pub const MAX_IMAGE_SIDE_PX: u32 = 16_384;

/// Most pixels of a depth image read from a file: 4096 x 4096, 16.8 M (an Xtion gives 0.3 M, the
/// densest industrial depth cameras about 5 M). Its cloud takes 200 MB; at the side cap alone a
/// 16384 x 16384 PNG of 560 KB would ask for 3.7 GB of points.
pub const MAX_DEPTH_PIXELS: u64 = 4096 * 4096;

/// A set of 3D points in one frame, metres.
#[derive(Debug, Clone, PartialEq)]
pub struct PointCloud {
    /// Points; NaN for invalid entries of an organized cloud.
    pub points: Vec<Vec3>,
    /// Optional colour per point (sRGB).
    pub colors: Option<Vec<[u8; 3]>>,
    /// Columns for an organized cloud, else `points.len()`.
    pub width: u32,
    /// Rows for an organized cloud, else 1.
    pub height: u32,
    /// Where the sensor was, in the cloud's frame (PCD `VIEWPOINT`, or the camera position).
    pub sensor_origin: Vec3,
}

impl PointCloud {
    /// An unorganized cloud seen from `sensor_origin`.
    pub fn unorganized(points: Vec<Vec3>, sensor_origin: Vec3) -> Self {
        let width = points.len() as u32;
        Self { points, colors: None, width, height: 1, sensor_origin }
    }

    /// Number of finite points.
    pub fn valid_count(&self) -> usize {
        self.points.iter().filter(|p| p.is_finite()).count()
    }
}

/// Depth pixel storage, as ROS encodes it.
#[derive(Debug, Clone, PartialEq)]
pub enum DepthData {
    /// `16UC1`: millimetres, 0 = invalid.
    Millimetres(Vec<u16>),
    /// `32FC1`: metres, 0 or NaN = invalid.
    Metres(Vec<f32>),
}

/// A depth image, row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct DepthImage {
    /// Width, px.
    pub width_px: u32,
    /// Height, px.
    pub height_px: u32,
    /// Pixel values.
    pub data: DepthData,
}

impl DepthImage {
    /// A depth image after checking that the buffer matches the size.
    pub fn new(width_px: u32, height_px: u32, data: DepthData) -> Result<Self> {
        let expected = width_px as usize * height_px as usize;
        let got = match &data {
            DepthData::Millimetres(v) => v.len(),
            DepthData::Metres(v) => v.len(),
        };
        if got != expected {
            return Err(Error::ImageData { what: "depth image", width: width_px, height: height_px, expected, got });
        }
        Ok(Self { width_px, height_px, data })
    }

    /// Depth of pixel `i` in metres; `None` when invalid (0, NaN, negative, infinite).
    pub fn depth_m(&self, i: usize) -> Option<f32> {
        let d = match &self.data {
            DepthData::Millimetres(v) => *v.get(i)? as f32 * 1e-3,
            DepthData::Metres(v) => *v.get(i)?,
        };
        (d.is_finite() && d > 0.0).then_some(d)
    }

    /// A 16-bit greyscale PNG in millimetres (how ROS tools save `16UC1`), from bytes.
    pub fn from_png_mm(bytes: &[u8]) -> Result<Self> {
        let mut decoder = png::Decoder::new(std::io::Cursor::new(bytes));
        decoder.set_transformations(png::Transformations::IDENTITY);
        let mut reader = decoder.read_info().map_err(|e| Error::Png(e.to_string()))?;
        let info = reader.info();
        let (w, h) = (info.width, info.height);
        if w > MAX_IMAGE_SIDE_PX || h > MAX_IMAGE_SIDE_PX {
            return Err(Error::TooLarge {
                what: "PNG side (px)",
                value: w.max(h) as u64,
                limit: MAX_IMAGE_SIDE_PX as u64,
            });
        }
        if u64::from(w) * u64::from(h) > MAX_DEPTH_PIXELS {
            return Err(Error::TooLarge {
                what: "depth PNG pixels (width x height)",
                value: u64::from(w) * u64::from(h),
                limit: MAX_DEPTH_PIXELS,
            });
        }
        if info.color_type != png::ColorType::Grayscale || info.bit_depth != png::BitDepth::Sixteen {
            return Err(Error::Png(format!(
                "depth PNG must be 16-bit greyscale (millimetres), got {:?} at {:?} bits",
                info.color_type, info.bit_depth
            )));
        }
        let size = reader.output_buffer_size().ok_or_else(|| Error::Png("image too large".into()))?;
        let mut buf = vec![0u8; size];
        let frame = reader.next_frame(&mut buf).map_err(|e| Error::Png(e.to_string()))?;
        let bytes = buf.get(..frame.buffer_size()).unwrap_or(&[]);
        let mm: Vec<u16> = bytes.chunks_exact(2).map(|c| u16::from_be_bytes([c[0], c[1]])).collect();
        Self::new(w, h, DepthData::Millimetres(mm))
    }

    /// Encode as a 16-bit greyscale PNG in millimetres (metres are rounded; invalid -> 0).
    pub fn to_png_mm(&self) -> Result<Vec<u8>> {
        let mut out = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut out, self.width_px, self.height_px);
            enc.set_color(png::ColorType::Grayscale);
            enc.set_depth(png::BitDepth::Sixteen);
            let mut w = enc.write_header().map_err(|e| Error::Png(e.to_string()))?;
            let n = self.width_px as usize * self.height_px as usize;
            let mut data = Vec::with_capacity(n * 2);
            for i in 0..n {
                let mm = self.depth_m(i).map_or(0, |d| (d * 1000.0).round().clamp(0.0, 65535.0) as u16);
                data.extend_from_slice(&mm.to_be_bytes());
            }
            w.write_image_data(&data).map_err(|e| Error::Png(e.to_string()))?;
        }
        Ok(out)
    }
}

/// Back-project a depth image through `camera` and move it into the output frame with
/// `out_from_camera` (e.g. `base_from_camera`). Invalid pixels become NaN points; the cloud stays
/// organized. Errors when sizes disagree or no pixel is valid.
pub fn cloud_from_depth(depth: &DepthImage, camera: &CameraModel, out_from_camera: &DAffine3) -> Result<PointCloud> {
    if depth.width_px != camera.width_px || depth.height_px != camera.height_px {
        return Err(Error::SizeMismatch {
            image_width: depth.width_px,
            image_height: depth.height_px,
            camera_width: camera.width_px,
            camera_height: camera.height_px,
        });
    }
    let n = depth.width_px as usize * depth.height_px as usize;
    let distorted = !matches!(camera.distortion, crate::base::camera::Distortion::None);
    let rays = if distorted { camera.ray_table() } else { Vec::new() };
    let mut points = Vec::with_capacity(n);
    let mut valid = 0usize;
    for i in 0..n {
        let Some(z) = depth.depth_m(i) else {
            points.push(Vec3::NAN);
            continue;
        };
        let ray = if distorted {
            rays.get(i).copied().unwrap_or(DVec3::NAN)
        } else {
            let u = (i % depth.width_px as usize) as f64;
            let v = (i / depth.width_px as usize) as f64;
            let n = DVec2::new((u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy);
            n.extend(1.0)
        };
        let p = out_from_camera.transform_point3(ray * z as f64).as_vec3();
        if p.is_finite() {
            valid += 1;
        }
        points.push(p);
    }
    if valid == 0 {
        return Err(Error::NoValidPoints { what: "depth image", total: n });
    }
    Ok(PointCloud {
        points,
        colors: None,
        width: depth.width_px,
        height: depth.height_px,
        sensor_origin: out_from_camera.translation.as_vec3(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn depth_to_cloud_16uc1_and_32fc1_agree() {
        let cam = CameraModel::pinhole(4, 3, 2.0, 2.0, 1.5, 1.0).expect("cam");
        let mm = DepthImage::new(
            4,
            3,
            DepthData::Millimetres(vec![1000, 0, 2000, 1500, 1000, 1000, 1000, 1000, 1000, 1000, 1000, 500]),
        )
        .expect("img");
        let m = DepthImage::new(
            4,
            3,
            DepthData::Metres(vec![1.0, f32::NAN, 2.0, 1.5, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 0.5]),
        )
        .expect("img");
        let pose = DAffine3::from_translation(DVec3::new(0.0, 0.0, 1.2));
        let a = cloud_from_depth(&mm, &cam, &pose).expect("cloud");
        let b = cloud_from_depth(&m, &cam, &pose).expect("cloud");
        assert_eq!(a.valid_count(), 11);
        for (p, q) in a.points.iter().zip(&b.points) {
            assert!((p.is_nan() && q.is_nan()) || (*p - *q).length() < 1e-6);
        }
        // Pixel (0,0) at 1 m: x = (0-1.5)/2, y = (0-1)/2, then +1.2 m in z.
        assert!((a.points[0] - Vec3::new(-0.75, -0.5, 2.2)).length() < 1e-6);
        assert_eq!(a.sensor_origin, Vec3::new(0.0, 0.0, 1.2));
    }

    #[test]
    fn bad_depth_inputs_are_typed_errors() {
        let cam = CameraModel::xtion();
        assert!(matches!(
            DepthImage::new(640, 480, DepthData::Millimetres(vec![0; 10])),
            Err(Error::ImageData { got: 10, .. })
        ));
        let empty = DepthImage::new(640, 480, DepthData::Millimetres(vec![0; 640 * 480])).expect("img");
        assert!(matches!(cloud_from_depth(&empty, &cam, &DAffine3::IDENTITY), Err(Error::NoValidPoints { .. })));
        let nan = DepthImage::new(640, 480, DepthData::Metres(vec![f32::NAN; 640 * 480])).expect("img");
        assert!(matches!(cloud_from_depth(&nan, &cam, &DAffine3::IDENTITY), Err(Error::NoValidPoints { .. })));
        let small = DepthImage::new(320, 240, DepthData::Millimetres(vec![900; 320 * 240])).expect("img");
        let err = cloud_from_depth(&small, &cam, &DAffine3::IDENTITY).expect_err("size");
        assert!(err.to_string().contains("320x240"), "{err}");
    }

    #[test]
    fn png_round_trip_and_rejections() {
        let img = DepthImage::new(3, 2, DepthData::Millimetres(vec![0, 1, 2, 65535, 1000, 42])).expect("img");
        let png = img.to_png_mm().expect("encode");
        assert_eq!(DepthImage::from_png_mm(&png).expect("decode"), img);
        assert!(matches!(DepthImage::from_png_mm(&png[..png.len() / 2]), Err(Error::Png(_))));
        assert!(matches!(DepthImage::from_png_mm(b"not a png"), Err(Error::Png(_))));
        // An 8192 x 8192 depth PNG (under the side cap, over the pixel cap): refused from its
        // header, before a pixel is decoded.
        let chunk = |kind: &[u8], data: &[u8]| {
            let mut c = (data.len() as u32).to_be_bytes().to_vec();
            c.extend_from_slice(kind);
            c.extend_from_slice(data);
            c.extend_from_slice(&crc32fast::hash(&c[4..]).to_be_bytes());
            c
        };
        let mut big = b"\x89PNG\r\n\x1a\n".to_vec();
        let ihdr = [&8192u32.to_be_bytes()[..], &8192u32.to_be_bytes()[..], &[16, 0, 0, 0, 0]].concat();
        big.extend(chunk(b"IHDR", &ihdr));
        big.extend(chunk(b"IDAT", &[]));
        big.extend(chunk(b"IEND", &[]));
        let err = DepthImage::from_png_mm(&big).expect_err("too many pixels").to_string();
        assert!(err.contains("depth PNG pixels") && err.contains("67108864"), "{err}");
    }
}
