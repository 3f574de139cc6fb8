//! The demo's images for the page's canvases: the robot view (masks tinted), its depth, the
//! wearer's frame and the crops, as RGBA.

use super::*;

impl Demo {
    /// The robot colour image as RGBA, with the visible masks tinted when `masks`.
    pub fn robot_rgba(&self, masks: bool) -> Result<Vec<u8>> {
        let l = self.loaded.as_ref().ok_or_else(no_log)?;
        let mut out = rgba(&l.image);
        if masks {
            let w = l.image.width_px;
            for (k, m) in l.estimate.masks.iter().enumerate() {
                let c = palette(k);
                let b = m.crop_box_px;
                for v in b.v0..b.v1 {
                    for u in b.u0..b.u1 {
                        if m.at(u, v) {
                            let i = 4 * (v * w + u) as usize;
                            for (ch, &cc) in c.iter().enumerate() {
                                out[i + ch] = ((u16::from(out[i + ch]) + u16::from(cc)) / 2) as u8;
                            }
                        }
                    }
                }
            }
        }
        Ok(out)
    }

    /// The robot depth as RGBA (near warm, far cool, no return black), and its size.
    pub fn depth_rgba(&self) -> Result<(u32, u32, Vec<u8>)> {
        let d = &self.loaded.as_ref().ok_or_else(no_log)?.depth;
        let n = d.width_px as usize * d.height_px as usize;
        let z: Vec<Option<f32>> = (0..n).map(|i| d.depth_m(i)).collect();
        let lo = z.iter().flatten().copied().fold(f32::INFINITY, f32::min);
        let hi = z.iter().flatten().copied().fold(0.0f32, f32::max);
        let span = (hi - lo).max(1e-3);
        let mut out = Vec::with_capacity(n * 4);
        for z in z {
            match z {
                Some(z) => {
                    let t = (z - lo) / span;
                    let mid = 1.0 - (2.0 * t - 1.0).abs();
                    out.extend([(255.0 * (1.0 - t)) as u8, (255.0 * mid) as u8, (255.0 * t) as u8, 255]);
                }
                None => out.extend([0, 0, 0, 255]),
            }
        }
        Ok((d.width_px, d.height_px, out))
    }

    /// The shown glasses frame as RGBA.
    pub fn glasses_rgba(&self) -> Result<Vec<u8>> {
        let l = self.loaded.as_ref().ok_or_else(no_log)?;
        Ok(rgba(&l.wearer.as_ref().ok_or_else(|| no_wearer(&l.name))?.image))
    }

    /// Robot crop `i` (in mask order) as (width, height, RGBA), masked or plain.
    pub fn crop_rgba(&self, i: usize, masked: bool) -> Result<(u32, u32, Vec<u8>)> {
        let l = self.loaded.as_ref().ok_or_else(no_log)?;
        let c = l.crops.get(i).ok_or_else(|| Error::BadOption {
            name: "crop",
            value: i.to_string(),
            message: "no such robot crop",
        })?;
        let img = if masked { &c.masked } else { &c.plain };
        Ok((img.width_px, img.height_px, rgba(img)))
    }

    /// Ids of the robot crops, in order.
    pub fn crop_ids(&self) -> Result<Vec<usize>> {
        Ok(self.loaded.as_ref().ok_or_else(no_log)?.crops.iter().map(|c| c.id).collect())
    }
}
