//! Label textures painted from the catalog's appearance data (CPU, deterministic).
//!
//! Layout of a texture (`TEX_W x TEX_H` RGBA8): the left half is the front (`+y`) half of the side,
//! the right half the back; row 0 is the top of the side (`v = 1`). The renderer maps an
//! object-frame point to it by `omega = atan2(y / a2, x / a1)` and `v = (z / a3 + 1) / 2`.

use gazepick_core::base::rng::SplitMix64;

use crate::catalog::{Appearance, PanelShape, Rgb, Side};

/// Texture width, texels (both halves).
pub const TEX_W: u32 = 512;
/// Texture height, texels.
pub const TEX_H: u32 = 256;

fn on_side(side: Side, front: bool) -> bool {
    match side {
        Side::Both => true,
        Side::Front => front,
        Side::Back => !front,
    }
}

fn inside(r: [f64; 2], x: f64) -> bool {
    x >= r[0] && x < r[1]
}

/// Glyph blocks of one row of print: `(u0, u1)` spans in window units, from the seed.
fn glyph_row(seed: u64, row: u32) -> Vec<(f64, f64, u64)> {
    let mut rng = SplitMix64::new(seed.wrapping_mul(0x9e37_79b9).wrapping_add(u64::from(row)));
    let mut out = Vec::new();
    let mut u = rng.uniform(0.0, 0.08);
    let mut in_word = 0;
    while u < 1.0 {
        let w = rng.uniform(0.025, 0.06);
        out.push((u, (u + w).min(1.0), rng.next_u64()));
        in_word += 1;
        u += w + 0.015;
        if in_word >= 2 + rng.below(5) {
            u += rng.uniform(0.04, 0.09);
            in_word = 0;
        }
    }
    // Ragged right end: the last words of a row are often missing.
    let keep = out.len().saturating_sub(rng.below(4));
    out.truncate(keep.max(1));
    out
}

/// Whether a point inside one glyph block (local coordinates in `[0, 1]^2`) is ink: a few
/// strokes chosen by the glyph's bits, so blocks differ like letters do.
fn glyph_ink(bits: u64, gx: f64, gy: f64) -> bool {
    let stroke = 0.28;
    let left = bits & 1 != 0 && gx < stroke;
    let right = bits & 2 != 0 && gx > 1.0 - stroke;
    let top = bits & 4 != 0 && gy > 1.0 - stroke;
    let bottom = bits & 8 != 0 && gy < stroke;
    let middle = bits & 16 != 0 && (gy - 0.5).abs() < stroke * 0.5;
    let stem = bits & 32 != 0 && (gx - 0.5).abs() < stroke * 0.5;
    let diag = bits & 64 != 0 && (gx - gy).abs() < stroke * 0.6;
    let any = left || right || top || bottom || middle || stem || diag;
    // Never an empty glyph.
    any || (bits & 0x7f == 0 && gx < stroke)
}

/// The colour of one label point: `front` half or back, `u`, `v` in `[0, 1]`.
pub fn label_color(a: &Appearance, front: bool, u: f64, v: f64) -> Rgb {
    let mut c = if front { a.base } else { a.back.unwrap_or(a.base) };
    for b in &a.bands {
        if on_side(b.side, front) && inside(b.v, v) {
            c = b.color;
        }
    }
    for s in &a.stripes {
        if on_side(s.side, front) && inside(s.u, u) && inside(s.v, v) {
            let t = if s.vertical { (u - s.u[0]) / (s.u[1] - s.u[0]) } else { (v - s.v[0]) / (s.v[1] - s.v[0]) };
            if (t * f64::from(s.count)).fract() < s.width {
                c = s.color;
            }
        }
    }
    for p in &a.panels {
        if on_side(p.side, front) && inside(p.u, u) && inside(p.v, v) {
            let hit = match p.shape {
                PanelShape::Rect => true,
                PanelShape::Ellipse => {
                    let x = (u - 0.5 * (p.u[0] + p.u[1])) / (0.5 * (p.u[1] - p.u[0]));
                    let y = (v - 0.5 * (p.v[0] + p.v[1])) / (0.5 * (p.v[1] - p.v[0]));
                    x * x + y * y <= 1.0
                }
            };
            if hit {
                c = p.color;
            }
        }
    }
    for g in &a.glyphs {
        if on_side(g.side, front) && inside(g.u, u) && inside(g.v, v) {
            let rows = f64::from(g.rows);
            // Rows from the top down, each with its text line in the middle 60 %.
            let t = (g.v[1] - v) / (g.v[1] - g.v[0]) * rows;
            let row = t.floor().clamp(0.0, rows - 1.0) as u32;
            let in_row = t - f64::from(row);
            if !(0.2..0.8).contains(&in_row) {
                continue;
            }
            let gy = 1.0 - (in_row - 0.2) / 0.6;
            let x = (u - g.u[0]) / (g.u[1] - g.u[0]);
            for (u0, u1, bits) in glyph_row(g.seed, row) {
                if x >= u0 && x < u1 {
                    if glyph_ink(bits, (x - u0) / (u1 - u0), gy) {
                        c = g.color;
                    }
                    break;
                }
            }
        }
    }
    c
}

/// Paint an object's label texture (`TEX_W x TEX_H` RGBA8, row-major, alpha 255).
pub fn paint_texture(a: &Appearance) -> Vec<u8> {
    let mut out = Vec::with_capacity((TEX_W * TEX_H * 4) as usize);
    let half = TEX_W / 2;
    for y in 0..TEX_H {
        let v = 1.0 - (f64::from(y) + 0.5) / f64::from(TEX_H);
        for x in 0..TEX_W {
            let front = x < half;
            let u = (f64::from(x % half) + 0.5) / f64::from(half);
            let c = label_color(a, front, u, v);
            out.extend_from_slice(&[c.0[0], c.0[1], c.0[2], 255]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::catalog::Catalog;

    #[test]
    fn look_alikes_share_a_palette_but_differ_in_detail() -> anyhow::Result<()> {
        let cat = Catalog::builtin()?;
        let tex = |n: &str| -> anyhow::Result<Vec<u8>> {
            Ok(paint_texture(&cat.get(n).ok_or_else(|| anyhow::anyhow!("{n}"))?.appearance))
        };
        let diff = |a: &[u8], b: &[u8]| {
            a.chunks(4).zip(b.chunks(4)).filter(|(p, q)| p != q).count() as f64 / (a.len() / 4) as f64
        };
        for (a, b) in [("cereal1", "cereal2"), ("milk1", "milk2"), ("jam1", "jam2"), ("jam1", "jam3"), ("jam2", "jam3")]
        {
            let d = diff(&tex(a)?, &tex(b)?);
            // Different in detail (a few per cent of texels) but far from unrelated.
            assert!(d > 0.01 && d < 0.35, "{a} vs {b}: {d:.3} of texels differ");
        }
        let d = diff(&tex("cereal1")?, &tex("milk1")?);
        assert!(d > 0.5, "cereal1 vs milk1 differ in only {d:.3}");
        Ok(())
    }
}
