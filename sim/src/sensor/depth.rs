//! The depth model of [`super`]: per pixel, in the order the module lists.

use gazepick_core::base::rng::SplitMix64;

use super::shadow::{seen_from, EDGE_JUMP_M};
use super::spec::SensorSpec;
use crate::render::Frame;

/// Probability of no depth at a silhouette edge (times `depth_noise`).
pub const EDGE_DROPOUT: f64 = 0.6;
/// Luminance below which dark surfaces start to lose depth.
pub const DARK_LUMINANCE: f32 = 0.2;

/// The depth model: a sensor spec and the focal length its shadows are drawn with.
#[derive(Debug, Clone, Copy)]
pub struct DepthModel<'a> {
    /// The sensor.
    pub sensor: &'a SensorSpec,
    /// Focal length of the image along `x`, px.
    pub fx_px: f64,
}

/// What the surface at each pixel is made of, for the material dropouts: the rendered colour's
/// luminance in `[0, 1]` and the catalog's gloss in `[0, 1]`.
#[derive(Debug, Clone, Default)]
pub struct Surfaces {
    /// Luminance per pixel.
    pub luminance: Vec<f32>,
    /// Gloss per pixel.
    pub gloss: Vec<f32>,
}

/// Quantise depth to the disparity steps `step` px of a sensor with `fb` px m (focal length times
/// baseline); `step = 0`: unchanged.
pub fn quantize_disparity(z_m: f64, fb: f64, step: f64) -> f64 {
    if step <= 0.0 {
        return z_m;
    }
    let d = fb / z_m;
    let dq = (d / step).round() * step;
    if dq > 0.0 {
        fb / dq
    } else {
        0.0
    }
}

/// Discrete lateral offset in pixels with the distribution of `round(N(0, sigma))`, from one
/// uniform draw (no transcendental functions per pixel).
fn lateral_offset(rng: &mut SplitMix64, cdf: &[f64; 5]) -> isize {
    let u = rng.next_f64();
    cdf.iter().position(|&c| u < c).map_or(2, |i| i as isize - 2)
}

/// Cumulative probabilities of `round(N(0, sigma))` at -2..=2 (tails folded into the ends).
fn lateral_cdf(sigma: f64) -> [f64; 5] {
    // Standard normal CDF by the Abramowitz-Stegun erf approximation (|error| < 1.5e-7).
    let phi = |x: f64| {
        let z = x / std::f64::consts::SQRT_2;
        let t = 1.0 / (1.0 + 0.327_591_1 * z.abs());
        let y = 1.0
            - (((((1.061_405_429 * t - 1.453_152_027) * t) + 1.421_413_741) * t - 0.284_496_736) * t + 0.254_829_592)
                * t
                * (-z * z).exp();
        0.5 * (1.0 + y.copysign(z))
    };
    let mut cdf = [0.0; 5];
    for (k, c) in cdf.iter_mut().enumerate() {
        *c = if k == 4 { 1.0 } else { phi((k as f64 - 2.0 + 0.5) / sigma.max(1e-9)) };
    }
    cdf
}

/// Probability of no depth on a glossy surface (`gloss` in `[0, 1]`, `cos` of the incidence):
/// under a specular highlight (cos above 0.95, certain by 0.99) the pattern saturates; at an
/// oblique angle (cos below 0.5, certain by 0.25) it is reflected away from the camera.
pub fn glossy_loss(gloss: f64, cos: f64) -> f64 {
    let highlight = ((cos - 0.95) / 0.04).clamp(0.0, 1.0);
    let oblique = ((0.5 - cos) / 0.25).clamp(0.0, 1.0);
    gloss.clamp(0.0, 1.0) * highlight.max(oblique)
}

/// The depth image (`16UC1` mm, 0 invalid) of a rendered frame's geometry through `model`;
/// `surfaces` (when given) drives the material dropouts.
pub fn depth_image_mm(
    frame: &Frame,
    model: DepthModel<'_>,
    surfaces: Option<&Surfaces>,
    rng: &mut SplitMix64,
) -> Vec<u16> {
    let (w, h) = (frame.width_px as usize, frame.height_px as usize);
    let n = w * h;
    if frame.depth_m.len() != n || frame.cos_incidence.len() != n {
        return vec![0; n];
    }
    let shadowed = shadows(frame, w, h, model);
    let (depth, cos, visible) = match &shadowed {
        Some(s) => (&s.depth_m, &s.cos, Some(&s.visible)),
        None => (&frame.depth_m, &frame.cos_incidence, None),
    };
    let sensor = model.sensor;
    let at = |x: usize, y: usize| depth.get(y * w + x).copied().unwrap_or(0.0);
    let s = sensor.depth_noise.max(0.0);
    let cdf = lateral_cdf(sensor.lateral_noise_px * s);
    let surfaces = surfaces.filter(|m| m.luminance.len() == n && m.gloss.len() == n);
    // Material losses come in blobs (a block matcher fails over its window): one draw per block.
    let material_seed = if surfaces.is_some() && (sensor.dark_dropout > 0.0 || sensor.glossy_dropout > 0.0) {
        rng.next_u64()
    } else {
        0
    };
    let [left, top, right, bottom] = sensor.border_px.map(|b| b as usize);
    let [axial_a, axial_c] = sensor.axial_noise_m;
    let mut out = vec![0u16; n];
    for y in 0..h {
        for x in 0..w {
            // Lateral jitter: the depth of a neighbouring pixel.
            let (sx, sy) = if s > 0.0 {
                let jx = lateral_offset(rng, &cdf);
                let jy = lateral_offset(rng, &cdf);
                (
                    (x as isize + jx).clamp(0, w as isize - 1) as usize,
                    (y as isize + jy).clamp(0, h as isize - 1) as usize,
                )
            } else {
                (x, y)
            };
            let z = at(sx, sy);
            if z <= 0.0 {
                continue;
            }
            let mut z = f64::from(z);
            if !(sensor.range_m[0]..=sensor.range_m[1]).contains(&z) {
                continue;
            }
            if x < left || y < top || x + right >= w || y + bottom >= h {
                continue;
            }
            if visible.is_some_and(|l| !l.get(sy * w + sx).copied().unwrap_or(true)) {
                continue;
            }
            if s > 0.0 {
                // Silhouette edges: the pattern is lost where depth jumps, or mixes both surfaces.
                let (lo, hi) = neighbourhood(&at, sx, sy, w, h);
                if hi - lo > EDGE_JUMP_M {
                    if rng.next_f64() < (EDGE_DROPOUT * s).min(1.0) {
                        continue;
                    }
                    if sensor.flying_pixels > 0.0 && hi < 50.0 && rng.next_f64() < (sensor.flying_pixels * s).min(1.0) {
                        z = f64::from(lo) + f64::from(hi - lo) * rng.next_f64();
                    }
                }
                // Grazing angles: certain loss below cos 0.2 (78°), fading out by cos 0.35.
                let c = f64::from(cos.get(sy * w + sx).copied().unwrap_or(1.0));
                let p_drop = ((0.35 - c) / 0.15).clamp(0.0, 1.0);
                if rng.next_f64() < (p_drop * s).min(1.0) {
                    continue;
                }
                if let Some(m) = surfaces {
                    if material_loss(sensor, m, (sx, sy, w), c, s, material_seed) {
                        continue;
                    }
                }
            }
            let noisy = if s > 0.0 {
                let axial = z + rng.normal() * (axial_a + axial_c * (z - 0.4) * (z - 0.4)) * s;
                quantize_disparity(axial, sensor.disparity_fb_px_m, sensor.disparity_step_px)
            } else {
                z
            };
            let mm = (noisy * 1000.0).round();
            if mm >= 1.0 && mm <= f64::from(u16::MAX) {
                out[y * w + x] = mm as u16;
            }
        }
    }
    out
}

/// The nearest and farthest depth around `(x, y)` (3 x 3; nothing counts as 100 m).
fn neighbourhood(at: &impl Fn(usize, usize) -> f32, x: usize, y: usize, w: usize, h: usize) -> (f32, f32) {
    let (x0, x1, y0, y1) = (x.saturating_sub(1), (x + 1).min(w - 1), y.saturating_sub(1), (y + 1).min(h - 1));
    let mut lo = f32::INFINITY;
    let mut hi = 0.0f32;
    for yy in y0..=y1 {
        for xx in x0..=x1 {
            let d = at(xx, yy);
            let d = if d <= 0.0 { 100.0 } else { d };
            lo = lo.min(d);
            hi = hi.max(d);
        }
    }
    (lo, hi)
}

/// Side of the blocks the material dropouts share a draw over, px.
pub const MATERIAL_BLOCK_PX: usize = 6;

/// A uniform draw in `[0, 1)` shared by the pixels of one block (and one kind of loss).
fn block_draw(seed: u64, x: usize, y: usize, kind: u64) -> f64 {
    let (bx, by) = ((x / MATERIAL_BLOCK_PX) as u64, (y / MATERIAL_BLOCK_PX) as u64);
    SplitMix64::new(seed ^ bx.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ by.wrapping_mul(0xc2b2_ae3d_27d4_eb4f) ^ kind)
        .next_f64()
}

/// Whether the dark- and glossy-surface dropouts take pixel `(x, y)` of a `w`-wide image
/// (incidence `cos`): the probability is the pixel's, the draw its block's, so losses come in
/// patches that follow the material's outline.
fn material_loss(
    sensor: &SensorSpec,
    m: &Surfaces,
    (x, y, w): (usize, usize, usize),
    cos: f64,
    s: f64,
    seed: u64,
) -> bool {
    let i = y * w + x;
    if sensor.dark_dropout > 0.0 {
        let dark = f64::from(((DARK_LUMINANCE - m.luminance[i]) / DARK_LUMINANCE).clamp(0.0, 1.0));
        if dark > 0.0 && block_draw(seed, x, y, 1) < (sensor.dark_dropout * dark * s).min(1.0) {
            return true;
        }
    }
    if sensor.glossy_dropout > 0.0 {
        let p = sensor.glossy_dropout * glossy_loss(f64::from(m.gloss[i]), cos);
        if p > 0.0 && block_draw(seed, x, y, 2) < (p * s).min(1.0) {
            return true;
        }
    }
    false
}

/// Depth and incidence after the shadows: the pixels neither the shadow's nor the occlusion's
/// viewpoint sees are marked, and the nearer surface beside each band extends into it by
/// `edge_fattening_px` (a block matcher's window reaching over the edge).
#[derive(Debug, Clone)]
struct Shadowed {
    visible: Vec<bool>,
    depth_m: Vec<f32>,
    cos: Vec<f32>,
}

/// The shadows of `model` on `frame` (`None` when it has none).
fn shadows(frame: &Frame, w: usize, h: usize, model: DepthModel<'_>) -> Option<Shadowed> {
    let sensor = model.sensor;
    let sides = [
        (sensor.shadow_baseline_m, sensor.edge_fattening_px[0]),
        (-sensor.occlusion_baseline_m, sensor.edge_fattening_px[1]),
    ];
    if sides.iter().all(|(b, _)| *b == 0.0) {
        return None;
    }
    let mut out =
        Shadowed { visible: vec![true; w * h], depth_m: frame.depth_m.clone(), cos: frame.cos_incidence.clone() };
    for (offset, fatten_px) in sides {
        if offset == 0.0 {
            continue;
        }
        let mut seen = seen_from(&frame.depth_m, w, h, model.fx_px, offset);
        if fatten_px > 0 {
            fatten(&mut seen, &mut out.depth_m, &mut out.cos, w, fatten_px as usize, offset > 0.0);
        }
        out.visible.iter_mut().zip(&seen).for_each(|(v, s)| *v &= *s);
    }
    Some(out)
}

/// Extend the nearer surface beside each unseen run of a row by up to `k` px into it: from the
/// run's right end when the viewpoint is on `+x` (its bands lie left of objects), else from the
/// left end.
fn fatten(seen: &mut [bool], depth: &mut [f32], cos: &mut [f32], w: usize, k: usize, band_left_of_objects: bool) {
    for (sr, (dr, cr)) in seen.chunks_mut(w).zip(depth.chunks_mut(w).zip(cos.chunks_mut(w))) {
        let mut x = 0;
        while x < w {
            if sr[x] {
                x += 1;
                continue;
            }
            let start = x;
            while x < w && !sr[x] {
                x += 1;
            }
            let (near, fill) = if band_left_of_objects {
                (x, x.saturating_sub(k).max(start)..x)
            } else {
                (start.wrapping_sub(1), start..(start + k).min(x))
            };
            let Some(&z_near) = dr.get(near) else { continue };
            let band_z = dr[if band_left_of_objects { x - 1 } else { start }];
            if z_near <= 0.0 || z_near + EDGE_JUMP_M > band_z {
                continue;
            }
            let c_near = cr[near];
            for i in fill {
                (sr[i], dr[i], cr[i]) = (true, z_near, c_near);
            }
        }
    }
}

/// An RGB8 image shifted by `[dx, dy]` px (content moves right / down), edges repeated.
pub fn shift_rgb(rgb: &[u8], w: usize, h: usize, shift_px: [i32; 2]) -> Vec<u8> {
    if shift_px == [0, 0] || rgb.len() != w * h * 3 {
        return rgb.to_vec();
    }
    let mut out = vec![0u8; rgb.len()];
    for y in 0..h {
        let sy = (y as i64 - i64::from(shift_px[1])).clamp(0, h as i64 - 1) as usize;
        for x in 0..w {
            let sx = (x as i64 - i64::from(shift_px[0])).clamp(0, w as i64 - 1) as usize;
            out[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&rgb[(sy * w + sx) * 3..(sy * w + sx) * 3 + 3]);
        }
    }
    out
}

/// RGB with exposure gain and Gaussian noise (`sigma` in 8-bit levels), clamped to `[0, 255]`.
pub fn rgb_sensor(rgb: &[u8], gain: f64, sigma: f64, rng: &mut SplitMix64) -> Vec<u8> {
    rgb.iter()
        .map(|&c| {
            let v = f64::from(c) * gain + if sigma > 0.0 { rng.normal() * sigma } else { 0.0 };
            v.round().clamp(0.0, 255.0) as u8
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn clean(scale: f64) -> SensorSpec {
        SensorSpec { depth_noise: scale, ..SensorSpec::clean() }
    }

    fn depth(f: &Frame, sensor: &SensorSpec, rng: &mut SplitMix64) -> Vec<u16> {
        depth_image_mm(f, DepthModel { sensor, fx_px: 580.0 }, None, rng)
    }

    fn flat(z: f32, w: u32, h: u32) -> Frame {
        let n = (w * h) as usize;
        Frame { width_px: w, height_px: h, depth_m: vec![z; n], cos_incidence: vec![1.0; n], ..Default::default() }
    }

    #[test]
    fn axial_noise_matches_the_model_at_one_metre() {
        let f = flat(1.0, 100, 100);
        let mut rng = SplitMix64::new(3);
        let d = depth(&f, &clean(1.0), &mut rng);
        let vals: Vec<f64> = d.iter().filter(|&&v| v > 0).map(|&v| f64::from(v) / 1000.0).collect();
        assert!(vals.len() > 9000);
        let mean = vals.iter().sum::<f64>() / vals.len() as f64;
        let sd = (vals.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / vals.len() as f64).sqrt();
        // 1.9 mm axial plus quantisation (2.9 mm steps at 1 m, ~0.8 mm sd) and mm rounding.
        assert!((mean - 1.0).abs() < 0.001, "mean {mean}");
        assert!(sd > 0.0018 && sd < 0.0026, "sd {sd}");
    }

    #[test]
    fn perfect_depth_without_noise_and_dropouts_at_grazing_and_edges() {
        let mut f = flat(1.2345, 20, 20);
        let mut rng = SplitMix64::new(1);
        assert!(depth(&f, &clean(0.0), &mut rng).iter().all(|&v| v == 1235));
        f.cos_incidence.iter_mut().for_each(|c| *c = 0.1);
        assert!(depth(&f, &clean(1.0), &mut rng).iter().all(|&v| v == 0));
        let mut e = flat(1.0, 40, 40);
        for y in 0..40 {
            for x in 20..40 {
                e.depth_m[y * 40 + x] = 2.0;
            }
        }
        let d = depth(&e, &clean(1.0), &mut rng);
        let edge_missing = (0..40).filter(|&y| d[y * 40 + 19] == 0 || d[y * 40 + 20] == 0).count();
        let inner_missing = (0..40).filter(|&y| d[y * 40 + 5] == 0).count();
        assert!(edge_missing > 15, "{edge_missing}");
        assert_eq!(inner_missing, 0);
        // NaN-free and out of range: too close is invalid.
        let near = flat(0.3, 4, 4);
        assert!(depth(&near, &clean(1.0), &mut rng).iter().all(|&v| v == 0));
    }

    /// A dark surface and a glossy one lose depth at the rates the model gives (asserted ranges
    /// over 10,000 pixels each); the clean sensor loses none there.
    #[test]
    fn dark_and_glossy_surfaces_lose_depth() {
        const N: usize = 300;
        let f = flat(1.0, N as u32, N as u32);
        let xtion = SensorSpec::xtion();
        let image = |sensor: &SensorSpec, luminance: f32, gloss: f32, cos: f32| {
            let mut g = f.clone();
            g.cos_incidence = vec![cos; N * N];
            let surfaces = Surfaces { luminance: vec![luminance; N * N], gloss: vec![gloss; N * N] };
            depth_image_mm(&g, DepthModel { sensor, fx_px: 580.0 }, Some(&surfaces), &mut SplitMix64::new(9))
        };
        let rate = |sensor: &SensorSpec, luminance: f32, gloss: f32, cos: f32| {
            let d = image(sensor, luminance, gloss, cos);
            d.iter().filter(|&&v| v == 0).count() as f64 / d.len() as f64
        };
        let small = SensorSpec { border_px: [0; 4], ..xtion.clone() };
        // Black matte: dark_dropout (0.5); mid-grey: none.
        let black = rate(&small, 0.0, 0.0, 1.0);
        assert!((black - 0.5).abs() < 0.04, "black {black}");
        assert!(rate(&small, 0.5, 0.0, 1.0) < 0.005);
        // Gloss 0.7 under a highlight (cos 1): 0.5 x 0.7 = 0.35; at cos 0.8 none; oblique (cos
        // 0.375: half way to certain) 0.5 x 0.7 x 0.5 = 0.175 (nothing from grazing above 0.35).
        let highlight = rate(&small, 0.5, 0.7, 1.0);
        assert!((highlight - 0.35).abs() < 0.04, "highlight {highlight}");
        assert!(rate(&small, 0.5, 0.7, 0.8) < 0.005);
        let oblique = rate(&small, 0.5, 0.7, 0.375);
        assert!((oblique - 0.175).abs() < 0.04, "oblique {oblique}");
        assert!(rate(&SensorSpec::clean(), 0.0, 1.0, 1.0) < 0.005, "the clean sensor has no material dropouts");
        // In patches: most lost pixels' right neighbours are lost too (independent draws: half).
        let d = image(&small, 0.0, 0.0, 1.0);
        let lost: Vec<usize> = (0..N * N).filter(|&i| d[i] == 0 && i % N + 1 < N).collect();
        let both = lost.iter().filter(|&&i| d[i + 1] == 0).count() as f64 / lost.len() as f64;
        assert!(both > 0.75, "lost pixels with a lost right neighbour: {both}");
        // The border of the xtion preset: nothing there.
        let d = depth_image_mm(&f, DepthModel { sensor: &xtion, fx_px: 580.0 }, None, &mut SplitMix64::new(2));
        assert!((0..N).all(|y| d[y * N] == 0 && d[y * N + N - 1] == 0));
    }

    /// A box at 1.0 m before a wall at 1.5 m, projector shadows with 3 px of fattening: the band
    /// is 3 px narrower than the geometry's and the box 3 px wider, at the box's depth.
    #[test]
    fn edge_fattening_narrows_the_band_and_widens_the_object() {
        let (w, h) = (200usize, 20usize);
        let mut f = flat(1.5, w as u32, h as u32);
        for y in 0..h {
            for x in 80..120 {
                f.depth_m[y * w + x] = 1.0;
            }
        }
        let perfect = |fatten: u32| {
            let sensor = SensorSpec {
                depth_noise: 0.0,
                shadow_baseline_m: 0.075,
                edge_fattening_px: [fatten, 0],
                ..SensorSpec::clean()
            };
            depth_image_mm(&f, DepthModel { sensor: &sensor, fx_px: 580.0 }, None, &mut SplitMix64::new(1))
        };
        let (plain, fat) = (perfect(0), perfect(3));
        for y in 0..h {
            let row = |d: &[u16]| d[y * w..(y + 1) * w].to_vec();
            let gap = |r: &[u16]| r.iter().filter(|&&v| v == 0).count();
            let box_px = |r: &[u16]| r.iter().filter(|&&v| v == 1000).count();
            assert_eq!(gap(&row(&plain)), gap(&row(&fat)) + 3, "row {y}");
            assert_eq!(box_px(&row(&fat)), box_px(&row(&plain)) + 3, "row {y}");
            assert_eq!(row(&fat)[77..80], [1000, 1000, 1000], "the box reaches left into the band");
        }
    }
}
