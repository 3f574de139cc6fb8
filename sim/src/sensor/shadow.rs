//! Shadows of a light source or a second camera beside the one the depth is registered to:
//! pixels it cannot see return no depth.

/// Depth jump between neighbours that counts as a silhouette edge, m.
pub const EDGE_JUMP_M: f32 = 0.03;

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

/// Which pixels a viewpoint `offset_m` along the camera's `x` (either sign) sees: the projector,
/// a stereo camera's second imager (`+x`, shadows on objects' left) or the IR camera of a depth
/// image registered to colour (`-x`, on their right). Rows of a `-x` viewpoint are mirrored so
/// that [`projector_lit`] sees a `+x` one.
pub fn seen_from(depth_m: &[f32], w: usize, h: usize, fx: f64, offset_m: f64) -> Vec<bool> {
    if offset_m >= 0.0 || depth_m.len() != w * h {
        return projector_lit(depth_m, w, h, fx, offset_m.max(0.0));
    }
    let mirror = |img: &[f32]| -> Vec<f32> { img.chunks(w).flat_map(|row| row.iter().rev().copied()).collect() };
    let lit = projector_lit(&mirror(depth_m), w, h, fx, -offset_m);
    lit.chunks(w).flat_map(|row| row.iter().rev().copied()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A box at 1.0 m before a wall at 1.5 m: the projector (7.5 cm to the right) leaves a band on
    /// the box's left, `fx b (1/1.0 - 1/1.5)` px wide, and nothing on its right.
    #[test]
    fn the_shadow_band_is_on_the_far_side_and_as_wide_as_the_baseline_says() {
        let (w, h, fx, b) = (200usize, 40usize, 580.0, 0.075);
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
