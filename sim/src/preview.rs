//! PNG previews of a scene: RGB, colour-mapped depth and ids, side by side.

use crate::error::{Error, Result};
use crate::render::{ID_NONE, ID_ROOM, ID_TABLE};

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
    const PALETTE: [[u8; 3]; 8] = [
        [230, 25, 75],
        [60, 180, 75],
        [255, 225, 25],
        [0, 130, 200],
        [245, 130, 48],
        [145, 30, 180],
        [70, 240, 240],
        [240, 50, 230],
    ];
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
