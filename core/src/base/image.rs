//! Images: the one 8-bit RGB image of core, sim and web ([`RgbImage`]) with its boxes
//! ([`BoxPx`]), colour spaces (sRGB -> CIELAB) and connected components of masks.

use serde::Serialize;

use crate::{Error, Result};

/// An 8-bit RGB image that knows its size.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RgbImage {
    /// Columns.
    pub width_px: u32,
    /// Rows.
    pub height_px: u32,
    /// `width * height * 3` bytes, row-major, RGB.
    pub data: Vec<u8>,
}

impl RgbImage {
    /// An image from its bytes; errors when the length is not `width * height * 3`.
    pub fn new(width_px: u32, height_px: u32, data: Vec<u8>) -> Result<Self> {
        let expected = width_px as usize * height_px as usize * 3;
        if data.len() != expected {
            return Err(Error::ImageData {
                what: "RGB image",
                width: width_px,
                height: height_px,
                expected,
                got: data.len(),
            });
        }
        Ok(Self { width_px, height_px, data })
    }

    /// The pixel at `(u, v)`; black outside the image.
    pub fn pixel(&self, u: u32, v: u32) -> [u8; 3] {
        if u >= self.width_px || v >= self.height_px {
            return [0; 3];
        }
        let i = (v as usize * self.width_px as usize + u as usize) * 3;
        match self.data.get(i..i + 3) {
            Some(p) => [p[0], p[1], p[2]],
            None => [0; 3],
        }
    }

    /// The pixels of `b` (clamped to the image), those where `keep(u, v)` is false black.
    pub fn cut(&self, b: BoxPx, keep: impl Fn(u32, u32) -> bool) -> RgbImage {
        let b = b.clamped(self.width_px, self.height_px);
        let mut data = Vec::with_capacity(b.area() as usize * 3);
        for v in b.v0..b.v1 {
            for u in b.u0..b.u1 {
                data.extend_from_slice(&if keep(u, v) { self.pixel(u, v) } else { [0; 3] });
            }
        }
        RgbImage { width_px: b.width(), height_px: b.height(), data }
    }
}

/// A pixel rectangle `[u0, u1) x [v0, v1)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct BoxPx {
    /// First column.
    pub u0: u32,
    /// First row.
    pub v0: u32,
    /// One past the last column.
    pub u1: u32,
    /// One past the last row.
    pub v1: u32,
}

impl BoxPx {
    /// Columns (0 when empty).
    pub fn width(&self) -> u32 {
        self.u1.saturating_sub(self.u0)
    }
    /// Rows (0 when empty).
    pub fn height(&self) -> u32 {
        self.v1.saturating_sub(self.v0)
    }
    /// Pixels.
    pub fn area(&self) -> u64 {
        u64::from(self.width()) * u64::from(self.height())
    }
    /// Whether `(u, v)` lies inside.
    pub fn contains(&self, u: u32, v: u32) -> bool {
        u >= self.u0 && u < self.u1 && v >= self.v0 && v < self.v1
    }
    /// The box grown by `m` px on each side, clamped to a `width x height` image.
    pub fn grown(&self, m: u32, width: u32, height: u32) -> BoxPx {
        BoxPx {
            u0: self.u0.saturating_sub(m),
            v0: self.v0.saturating_sub(m),
            u1: self.u1.saturating_add(m).min(width),
            v1: self.v1.saturating_add(m).min(height),
        }
    }
    /// The box clamped to a `width x height` image.
    pub fn clamped(&self, width: u32, height: u32) -> BoxPx {
        let u1 = self.u1.min(width);
        let v1 = self.v1.min(height);
        BoxPx { u0: self.u0.min(u1), v0: self.v0.min(v1), u1, v1 }
    }
    /// As `[u0, v0, u1, v1]`.
    pub fn to_array(&self) -> [u32; 4] {
        [self.u0, self.v0, self.u1, self.v1]
    }
}

/// Linear light of an 8-bit sRGB value, in [0, 1].
pub fn srgb_to_linear(c: u8) -> f32 {
    let c = f32::from(c) / 255.0;
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// [`srgb_to_linear`] of every 8-bit value, the table [`lab_from_srgb`] takes.
pub fn srgb_lut() -> [f32; 256] {
    std::array::from_fn(|c| srgb_to_linear(c as u8))
}

/// CIELAB (D65) of an sRGB pixel (`lut`: [`srgb_lut`]).
pub fn lab_from_srgb(p: [u8; 3], lut: &[f32; 256]) -> [f32; 3] {
    let [r, g, b] = p.map(|c| lut[c as usize]);
    let x = (0.412_456_4 * r + 0.357_576_1 * g + 0.180_437_5 * b) / 0.950_47;
    let y = 0.212_672_9 * r + 0.715_152_2 * g + 0.072_175 * b;
    let z = (0.019_333_9 * r + 0.119_192 * g + 0.950_304_1 * b) / 1.088_83;
    let f = |t: f32| if t > 0.008_856 { t.cbrt() } else { 7.787 * t + 16.0 / 116.0 };
    let (fx, fy, fz) = (f(x), f(y), f(z));
    [116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)]
}

/// The label of a pixel off the mask in [`components`].
pub const NONE: u32 = u32::MAX;

/// 4-connected components of `mask`: (label per pixel, [`NONE`] off the mask; area per label).
pub fn components(mask: &[bool], w: usize, h: usize) -> (Vec<u32>, Vec<usize>) {
    let mut labels = vec![NONE; mask.len()];
    let mut areas = Vec::new();
    let mut stack = Vec::new();
    for start in 0..mask.len() {
        if !mask[start] || labels[start] != NONE {
            continue;
        }
        let label = areas.len() as u32;
        let mut area = 0;
        labels[start] = label;
        stack.push(start);
        while let Some(i) = stack.pop() {
            area += 1;
            let (u, v) = (i % w, i / w);
            let mut visit = |j: usize| {
                if mask[j] && labels[j] == NONE {
                    labels[j] = label;
                    stack.push(j);
                }
            };
            if u > 0 {
                visit(i - 1);
            }
            if u + 1 < w {
                visit(i + 1);
            }
            if v > 0 {
                visit(i - w);
            }
            if v + 1 < h {
                visit(i + w);
            }
        }
        areas.push(area);
    }
    (labels, areas)
}
