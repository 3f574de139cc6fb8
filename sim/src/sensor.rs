//! Sensor models applied after rendering: the Xtion's structured-light depth and its RGB camera.
//!
//! Depth (Nguyen et al. 2012, DESIGN.md): lateral jitter of about 0.8 px, axial noise
//! `sigma_z = 0.0012 + 0.0019 (z - 0.4)^2` m, disparity quantisation to 1/8 px of the projector-
//! camera baseline, missing depth at depth discontinuities and at grazing angles, out-of-range
//! depth, all written as `16UC1` millimetres with 0 = invalid. With `[sensor] projector_shadows`
//! also the projector's shadows ([`projector_lit`]).

use gazepick_core::{base::rng::SplitMix64, robot::synthetic::xtion_axial_sigma_m};

use crate::render::Frame;

/// Projector-camera baseline of the Xtion / Kinect v1, m.
pub const BASELINE_M: f64 = 0.075;
/// IR camera focal length used for disparity, px.
pub const IR_FOCAL_PX: f64 = 580.0;
/// Disparity resolution, px (the sensor's sub-pixel steps).
pub const DISPARITY_STEP_PX: f64 = 1.0 / 8.0;
/// Closest and farthest valid depth, m.
pub const RANGE_M: [f64; 2] = [0.45, 4.5];
/// Depth jump between neighbours that counts as a silhouette edge, m.
pub const EDGE_JUMP_M: f32 = 0.03;

/// Options of the depth model; `scale = 0` gives perfect depth (only mm rounding and range).
#[derive(Debug, Clone, Copy)]
pub struct DepthModel {
    /// Scale of lateral and axial noise and of dropout probabilities.
    pub scale: f64,
    /// The projector's shadows, when set: `(fx px, baseline m)` of a projector beside the camera
    /// along `+x` ([`projector_lit`]); pixels it cannot light return nothing. `None`: the clean
    /// sensor of the figures so far.
    pub projector: Option<(f64, f64)>,
}

/// Which pixels of a depth image (`depth_m`, `w` x `h`, 0 = nothing) a projector `baseline_m`
/// along `+x` of the camera lights (`true`), rows taken as rectified (Kinect v1, Xtion). A
/// camera pixel `u` at depth `z` lies on projector column `u - fx b / z`; it is in shadow when a
/// nearer surface covers that column. Each row's surfaces are splatted into projector columns
/// (between neighbouring pixels of one surface, so slanted ones leave no holes), then every pixel
/// is tested against the nearest depth of its column. The band beside an object's edge on the
/// side away from the projector is then `fx b (1/z_near - 1/z_far)` px wide.
pub fn projector_lit(depth_m: &[f32], w: usize, h: usize, fx: f64, baseline_m: f64) -> Vec<bool> {
    let mut lit = vec![true; depth_m.len()];
    if depth_m.len() != w * h || w == 0 {
        return lit;
    }
    let disparity = |z: f32| fx * baseline_m / f64::from(z);
    // Projector columns run from -max disparity to w; offset so that they index from 0.
    let zmin = depth_m.iter().copied().filter(|&z| z > 0.0).fold(f32::INFINITY, f32::min);
    if !zmin.is_finite() {
        return lit;
    }
    let offset = disparity(zmin).ceil() as isize + 2;
    let columns = w + offset as usize + 2;
    let mut nearest = vec![f32::INFINITY; columns];
    let column = |u: usize, z: f32| -> usize { ((u as f64 - disparity(z)).floor() as isize + offset).max(0) as usize };
    for y in 0..h {
        let row = &depth_m[y * w..(y + 1) * w];
        nearest.iter_mut().for_each(|z| *z = f32::INFINITY);
        for u in 0..w {
            let z = row[u];
            if z <= 0.0 {
                continue;
            }
            let c = column(u, z);
            let mut span = (c, c);
            // One surface with the next pixel: cover the columns between them too.
            if let Some(&zn) = row.get(u + 1) {
                if zn > 0.0 && (zn - z).abs() < EDGE_JUMP_M {
                    let cn = column(u + 1, zn);
                    span = (c.min(cn), c.max(cn));
                }
            }
            for k in span.0..=span.1.min(columns - 1) {
                nearest[k] = nearest[k].min(z);
            }
        }
        for u in 0..w {
            let z = row[u];
            if z > 0.0 && z > nearest[column(u, z).min(columns - 1)] * 1.01 + 0.005 {
                lit[y * w + u] = false;
            }
        }
    }
    lit
}

/// Quantise depth to the disparity steps of a structured-light sensor.
pub fn quantize_disparity(z_m: f64) -> f64 {
    let d = BASELINE_M * IR_FOCAL_PX / z_m;
    let dq = (d / DISPARITY_STEP_PX).round() * DISPARITY_STEP_PX;
    if dq > 0.0 {
        BASELINE_M * IR_FOCAL_PX / dq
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

/// The Xtion depth image (`16UC1` mm, 0 invalid) from a rendered frame's geometry.
pub fn xtion_depth_mm(frame: &Frame, model: DepthModel, rng: &mut SplitMix64) -> Vec<u16> {
    let (w, h) = (frame.width_px as usize, frame.height_px as usize);
    let n = w * h;
    let depth = &frame.depth_m;
    let cos = &frame.cos_incidence;
    if depth.len() != n || cos.len() != n {
        return vec![0; n];
    }
    let at = |x: usize, y: usize| depth.get(y * w + x).copied().unwrap_or(0.0);
    let s = model.scale.max(0.0);
    let cdf = lateral_cdf(0.8 * s);
    let lit = model.projector.map(|(fx, b)| projector_lit(depth, w, h, fx, b));
    let mut out = vec![0u16; n];
    for y in 0..h {
        for x in 0..w {
            // Lateral jitter: the depth of a neighbouring pixel, 0.8 px standard deviation.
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
            let z = f64::from(z);
            if !(RANGE_M[0]..=RANGE_M[1]).contains(&z) {
                continue;
            }
            if lit.as_ref().is_some_and(|l| !l.get(sy * w + sx).copied().unwrap_or(true)) {
                continue;
            }
            if s > 0.0 {
                // Silhouette edges: the pattern is lost where depth jumps.
                let (x0, x1, y0, y1) =
                    (sx.saturating_sub(1), (sx + 1).min(w - 1), sy.saturating_sub(1), (sy + 1).min(h - 1));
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
                if hi - lo > EDGE_JUMP_M && rng.next_f64() < (0.6 * s).min(1.0) {
                    continue;
                }
                // Grazing angles: certain loss below cos 0.2 (78°), fading out by cos 0.35.
                let c = f64::from(cos.get(sy * w + sx).copied().unwrap_or(1.0));
                let p_drop = ((0.35 - c) / 0.15).clamp(0.0, 1.0);
                if rng.next_f64() < (p_drop * s).min(1.0) {
                    continue;
                }
            }
            let noisy = if s > 0.0 { quantize_disparity(z + rng.normal() * xtion_axial_sigma_m(z) * s) } else { z };
            let mm = (noisy * 1000.0).round();
            if mm >= 1.0 && mm <= f64::from(u16::MAX) {
                out[y * w + x] = mm as u16;
            }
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

    fn flat(z: f32, w: u32, h: u32) -> Frame {
        let n = (w * h) as usize;
        Frame { width_px: w, height_px: h, depth_m: vec![z; n], cos_incidence: vec![1.0; n], ..Default::default() }
    }

    #[test]
    fn axial_noise_matches_the_model_at_one_metre() {
        let f = flat(1.0, 100, 100);
        let mut rng = SplitMix64::new(3);
        let d = xtion_depth_mm(&f, DepthModel { scale: 1.0, projector: None }, &mut rng);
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
        assert!(xtion_depth_mm(&f, DepthModel { scale: 0.0, projector: None }, &mut rng).iter().all(|&v| v == 1235));
        f.cos_incidence.iter_mut().for_each(|c| *c = 0.1);
        assert!(xtion_depth_mm(&f, DepthModel { scale: 1.0, projector: None }, &mut rng).iter().all(|&v| v == 0));
        let mut e = flat(1.0, 40, 40);
        for y in 0..40 {
            for x in 20..40 {
                e.depth_m[y * 40 + x] = 2.0;
            }
        }
        let d = xtion_depth_mm(&e, DepthModel { scale: 1.0, projector: None }, &mut rng);
        let edge_missing = (0..40).filter(|&y| d[y * 40 + 19] == 0 || d[y * 40 + 20] == 0).count();
        let inner_missing = (0..40).filter(|&y| d[y * 40 + 5] == 0).count();
        assert!(edge_missing > 15, "{edge_missing}");
        assert_eq!(inner_missing, 0);
        // NaN-free and out of range: too close is invalid.
        let near = flat(0.3, 4, 4);
        assert!(xtion_depth_mm(&near, DepthModel { scale: 1.0, projector: None }, &mut rng).iter().all(|&v| v == 0));
    }
}

#[cfg(test)]
mod shadow_tests {
    use super::*;

    /// A box at 1.0 m before a wall at 1.5 m: the projector (7.5 cm to the right) leaves a band on
    /// the box's left, `fx b (1/1.0 - 1/1.5)` px wide, and nothing on its right.
    #[test]
    fn the_shadow_band_is_on_the_far_side_and_as_wide_as_the_baseline_says() {
        let (w, h, fx, b) = (200usize, 40usize, 580.0, BASELINE_M);
        let mut depth = vec![1.5f32; w * h];
        for y in 0..h {
            for x in 80..120 {
                depth[y * w + x] = 1.0;
            }
        }
        let lit = projector_lit(&depth, w, h, fx, b);
        let theory = fx * b * (1.0 / 1.0 - 1.0 / 1.5); // 14.5 px
        for y in 0..h {
            let dark: Vec<usize> = (0..w).filter(|&x| !lit[y * w + x]).collect();
            assert!(dark.iter().all(|&x| x < 80), "row {y}: shadow right of the box: {dark:?}");
            assert!((dark.len() as f64 - theory).abs() <= 1.0, "row {y}: {} px dark, theory {theory:.1}", dark.len());
            assert_eq!(dark.last().copied(), Some(79), "the band touches the box");
        }
        // A plain slanted floor shadows nothing.
        let floor: Vec<f32> = (0..w * h).map(|i| 1.0 + 0.002 * (i % w) as f32).collect();
        assert!(projector_lit(&floor, w, h, fx, b).iter().all(|&l| l));
    }
}
