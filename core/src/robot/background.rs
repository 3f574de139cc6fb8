//! The table's colours, learnt from the robot's own segmentation: which pixels of a glasses
//! crop are table, so they can be masked like the robot crops' background (and the gaze
//! snapped onto the object beside it).

use crate::base::image::{lab_from_srgb, srgb_lut, RgbImage};
use crate::robot::estimate::SceneEstimate;
use crate::robot::project::{DepthInCamera, ObjectMask};

// CIELAB bins of the table model: L* coarse, a* b* fine, over +-TM_RANGE.
const TM_L: usize = 6;
const TM_AB: usize = 16;
const TM_RANGE: f32 = 64.0;

/// Glasses crops with less than this share of object-coloured pixels are embedded whole.
pub const MIN_FOREGROUND: f32 = 0.05;

fn tm_bin(lab: [f32; 3]) -> usize {
    let q =
        |x: f32, lo: f32, hi: f32, n: usize| (((x - lo) / (hi - lo) * n as f32).floor().max(0.0) as usize).min(n - 1);
    (q(lab[0], 0.0, 100.0, TM_L) * TM_AB + q(lab[1], -TM_RANGE, TM_RANGE, TM_AB)) * TM_AB
        + q(lab[2], -TM_RANGE, TM_RANGE, TM_AB)
}

/// A per-scene colour classifier, table against objects, learnt from the robot's own
/// segmentation (plane inliers vs. object masks) and applied to glasses crops, so their table
/// background can be masked out like the robot crops' is. Bins over CIELAB (`L*` coarse, `a*`
/// `b*` fine), Laplace-smoothed.
#[derive(Debug, Clone)]
pub struct TableColourModel {
    table: Vec<f32>,
    objects: Vec<f32>,
    lut: Box<[f32; 256]>,
}

impl TableColourModel {
    /// Learn from `rgb` (the robot image) and a per-pixel label: `Some(true)` table, `Some(false)`
    /// object, `None` neither. `None` when either class has fewer than 50 pixels.
    pub fn learn(rgb: &RgbImage, label: impl Fn(usize) -> Option<bool>) -> Option<Self> {
        let lut = Box::new(srgb_lut());
        let n = TM_L * TM_AB * TM_AB;
        let (mut table, mut objects) = (vec![0f32; n], vec![0f32; n]);
        let (mut nt, mut no) = (0usize, 0usize);
        let w = rgb.width_px as usize;
        for i in 0..w * rgb.height_px as usize {
            let Some(is_table) = label(i) else { continue };
            // The table is most of the image and uniform in colour statistics: one pixel in four
            // gives the same histogram at a quarter of the CIELAB conversions.
            if is_table && i % 4 != 0 {
                continue;
            }
            let b = tm_bin(lab_from_srgb(rgb.pixel((i % w) as u32, (i / w) as u32), &lut));
            if is_table {
                table[b] += 1.0;
                nt += 1;
            } else {
                objects[b] += 1.0;
                no += 1;
            }
        }
        if nt < 50 || no < 50 {
            return None;
        }
        // Densities with add-half smoothing, so an unseen colour is a tie (kept as foreground).
        let norm = |h: &mut Vec<f32>, total: usize| {
            h.iter_mut().for_each(|x| *x = (*x + 0.5) / (total as f32 + 0.5 * n as f32))
        };
        norm(&mut table, nt);
        norm(&mut objects, no);
        Some(Self { table, objects, lut })
    }

    /// Per pixel of `image`, whether it looks like an object rather than the table (ties count as
    /// object). When fewer than `min_fraction` of the pixels would stay, every pixel is kept.
    pub fn foreground(&self, image: &RgbImage, min_fraction: f32) -> Vec<bool> {
        let w = image.width_px as usize;
        let n = w * image.height_px as usize;
        let mask: Vec<bool> = (0..n)
            .map(|i| {
                let b = tm_bin(lab_from_srgb(image.pixel((i % w) as u32, (i / w) as u32), &self.lut));
                self.objects[b] >= self.table[b]
            })
            .collect();
        let kept = mask.iter().filter(|&&m| m).count();
        if (kept as f32) < min_fraction * n as f32 {
            vec![true; n]
        } else {
            mask
        }
    }
}

/// The robot's own table-vs-object colours ([`crate::robot::background::TableColourModel`]): table = points
/// within 1 cm of the plane, objects = the visible masks. `None` when either is too small or
/// `depth` is not the image's size.
pub fn table_colour_model(
    rgb: &RgbImage,
    depth: &DepthInCamera,
    estimate: &SceneEstimate,
    masks: &[ObjectMask],
) -> Option<crate::robot::background::TableColourModel> {
    let cloud = &depth.cloud;
    let w = rgb.width_px as usize;
    if cloud.points.len() != w * rgb.height_px as usize {
        return None;
    }
    let mut object = vec![false; cloud.points.len()];
    for m in masks {
        let b = m.crop_box_px;
        for v in b.v0..b.v1 {
            for u in b.u0..b.u1 {
                if m.at(u, v) {
                    object[v as usize * w + u as usize] = true;
                }
            }
        }
    }
    crate::robot::background::TableColourModel::learn(rgb, |i| {
        if object.get(i).copied().unwrap_or(false) {
            return Some(false);
        }
        let p = cloud.points.get(i)?;
        (p.is_finite() && estimate.plane_from_input.transform_point3(p.as_dvec3()).z.abs() < 0.01).then_some(true)
    })
}
