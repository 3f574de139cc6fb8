//! PNG previews of a scene: RGB, colour-mapped depth and ids, side by side.

use crate::error::{Error, Result};
use crate::render::{Frame, ID_NONE, ID_ROOM, ID_TABLE};

/// Encode RGB8 as PNG.
pub fn png_rgb(width: u32, height: u32, rgb: &[u8]) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, width, height);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        // Previews are written per scene in bulk: fast deflate, a little larger files.
        enc.set_compression(png::Compression::Fast);
        let mut w = enc.write_header().map_err(|e| Error::Encode { what: "png", message: e.to_string() })?;
        w.write_image_data(rgb).map_err(|e| Error::Encode { what: "png", message: e.to_string() })?;
    }
    Ok(out)
}

/// Depth (mm, 0 invalid) as a colour ramp: near warm, far cool, invalid black.
pub fn depth_colors(depth_mm: &[u16], near_mm: u16, far_mm: u16) -> Vec<u8> {
    let span = f32::from(far_mm.saturating_sub(near_mm).max(1));
    depth_mm
        .iter()
        .flat_map(|&d| {
            if d == 0 {
                [0, 0, 0]
            } else {
                let t = (f32::from(d.saturating_sub(near_mm)) / span).clamp(0.0, 1.0);
                [(255.0 * (1.0 - t)) as u8, (255.0 * (1.0 - (2.0 * t - 1.0).abs())) as u8, (255.0 * t) as u8]
            }
        })
        .collect()
}

/// Instance ids as distinct colours (table brown, room grey, nothing black).
pub fn id_colors(ids: &[u32]) -> Vec<u8> {
    use gazepick_core::robot::project::PALETTE;
    ids.iter()
        .flat_map(|&id| match id {
            ID_NONE => [0, 0, 0],
            ID_TABLE => [120, 90, 60],
            ID_ROOM => [70, 70, 70],
            k => PALETTE[(k as usize - 1) % PALETTE.len()],
        })
        .collect()
}

/// RGB | depth | ids side by side, each downscaled by `factor` (nearest).
pub fn contact_sheet(
    width: u32,
    height: u32,
    rgb: &[u8],
    depth_mm: &[u16],
    ids: &[u32],
    factor: u32,
) -> Result<Vec<u8>> {
    let f = factor.max(1);
    let (w, h) = (width / f, height / f);
    let depth = depth_colors(depth_mm, 500, 2500);
    let idc = id_colors(ids);
    let mut out = Vec::with_capacity((3 * w * h * 3) as usize);
    for y in 0..h {
        for img in [rgb, &depth[..], &idc[..]] {
            for x in 0..w {
                let i = ((y * f) * width + x * f) as usize * 3;
                out.extend_from_slice(img.get(i..i + 3).unwrap_or(&[0, 0, 0]));
            }
        }
    }
    png_rgb(3 * w, h, &out)
}

/// An RGB image that knows its size, for composing previews.
#[derive(Debug, Clone)]
pub struct Image {
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// RGB8, row-major.
    pub rgb: Vec<u8>,
}

impl Image {
    /// Wrap `rgb` (must hold `width * height * 3` bytes; shorter data reads as black).
    pub fn new(width: u32, height: u32, rgb: Vec<u8>) -> Self {
        Self { width, height, rgb }
    }

    /// Scaled (nearest) to height `h`, keeping the aspect.
    pub fn scaled_to_height(&self, h: u32) -> Image {
        let w = ((u64::from(self.width) * u64::from(h)) / u64::from(self.height.max(1))).max(1) as u32;
        let mut rgb = Vec::with_capacity((w * h * 3) as usize);
        for y in 0..h {
            let sy = (u64::from(y) * u64::from(self.height) / u64::from(h)) as u32;
            for x in 0..w {
                let sx = (u64::from(x) * u64::from(self.width) / u64::from(w)) as u32;
                let i = ((sy * self.width + sx) * 3) as usize;
                rgb.extend_from_slice(self.rgb.get(i..i + 3).unwrap_or(&[0, 0, 0]));
            }
        }
        Image { width: w, height: h, rgb }
    }

    /// Draw a filled disc of radius `r` px at `(u, v)`.
    pub fn dot(&mut self, u: f64, v: f64, r: f64, color: [u8; 3]) {
        if !(u.is_finite() && v.is_finite()) {
            return;
        }
        let (x0, x1) = ((u - r).floor().max(0.0) as i64, (u + r).ceil() as i64);
        let (y0, y1) = ((v - r).floor().max(0.0) as i64, (v + r).ceil() as i64);
        for y in y0..=y1.min(i64::from(self.height) - 1) {
            for x in x0..=x1.min(i64::from(self.width) - 1) {
                let (dx, dy) = (x as f64 - u, y as f64 - v);
                if dx * dx + dy * dy <= r * r {
                    let i = ((y as u32 * self.width + x as u32) * 3) as usize;
                    if let Some(p) = self.rgb.get_mut(i..i + 3) {
                        p.copy_from_slice(&color);
                    }
                }
            }
        }
    }

    /// Draw a one-pixel rectangle outline `[u0, v0, u1, v1)`.
    pub fn rect(&mut self, b: [u32; 4], color: [u8; 3]) {
        for u in b[0]..b[2] {
            self.dot(f64::from(u), f64::from(b[1]), 0.6, color);
            self.dot(f64::from(u), f64::from(b[3].saturating_sub(1)), 0.6, color);
        }
        for v in b[1]..b[3] {
            self.dot(f64::from(b[0]), f64::from(v), 0.6, color);
            self.dot(f64::from(b[2].saturating_sub(1)), f64::from(v), 0.6, color);
        }
    }
}

/// Images side by side on a dark background, top-aligned, 8 px apart, as PNG.
pub fn strip(images: &[Image]) -> Result<Vec<u8>> {
    let gap = 8;
    let h = images.iter().map(|i| i.height).max().unwrap_or(1);
    let w: u32 = images.iter().map(|i| i.width + gap).sum::<u32>().saturating_sub(gap).max(1);
    let mut out = vec![24u8; (w * h * 3) as usize];
    let mut x0 = 0;
    for img in images {
        for y in 0..img.height {
            let src = ((y * img.width) * 3) as usize;
            let dst = ((y * w + x0) * 3) as usize;
            let n = (img.width * 3) as usize;
            if let (Some(d), Some(s)) = (out.get_mut(dst..dst + n), img.rgb.get(src..src + n)) {
                d.copy_from_slice(s);
            }
        }
        x0 += img.width + gap;
    }
    png_rgb(w, h, &out)
}

/// Draw the last second of gaze before `stamp_ns` on a full scene-camera frame: measured samples
/// yellow, the un-offset truth cyan.
pub fn draw_gaze_trace(image: &mut Image, trial: &crate::wearer::Trial, stamp_ns: i64) {
    for (s, t) in trial.samples.iter().zip(&trial.truth) {
        if s.stamp_ns <= stamp_ns && s.stamp_ns > stamp_ns - 1_000_000_000 {
            image.dot(f64::from(s.x_px), f64::from(s.y_px), 4.0, [255, 230, 0]);
            if let Some(p) = t.pixel {
                image.dot(p[0], p[1], 2.5, [0, 230, 255]);
            }
        }
    }
}

/// The clean renders of `frame` as raw little-endian files: `(suffix, bytes)` for the instance
/// ids (`ids.u32`), the depth in metres (`depth.f32`) and the RGB8 (`rgb.u8`), row-major.
pub fn clean_renders(frame: &Frame) -> [(&'static str, Vec<u8>); 3] {
    [
        ("ids.u32", frame.ids.iter().flat_map(|v| v.to_le_bytes()).collect()),
        ("depth.f32", frame.depth_m.iter().flat_map(|v| v.to_le_bytes()).collect()),
        ("rgb.u8", frame.rgb.clone()),
    ]
}
