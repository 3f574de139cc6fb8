//! How a depth frame fails, measured so that a simulated sensor can be held against a real one
//! (issue 28): the valid fraction overall and over the table's region (also inside the
//! registration border), the invalid gaps beside depth steps by side (a structured-light
//! camera's projector shadow falls on one side only, the side away from the projector,
//! `f b (1/z_near - 1/z_far)` px wide), the table plane's noise by range (RMS, and robust: what
//! keeps a surface off one plane is not noise), and the share of flying pixels (depths between
//! a near and a far surface).
//!
//! Rows are scanned along `u`, the axis of Kinect-class and Xtion baselines. A *step* is two
//! valid pixels of a row, with only invalid pixels between them (the gap, possibly empty), whose
//! depths differ by more than [`RealismOptions::step_m`]; it is "far on the right" when the right
//! pixel is the farther one.

use glam::Vec3;
use serde::Serialize;

use crate::base::camera::CameraModel;
use crate::base::cloud::{cloud_from_depth, DepthImage};
use crate::robot::plane::{fit_plane, PlaneOptions};
use crate::Result;

/// What counts as a step, a gap, a flying pixel, and the range bands of the plane noise.
#[derive(Debug, Clone)]
pub struct RealismOptions {
    /// Smallest depth difference of a step, m.
    pub step_m: f32,
    /// Widest invalid gap still counted as a step's, px (wider: a hole, not a shadow).
    pub max_gap_px: usize,
    /// Plane inliers for the noise, m from the fitted plane.
    pub plane_inlier_m: f32,
    /// Edges of the range bands of the plane noise, m from the camera.
    pub range_edges_m: Vec<f32>,
    /// The projector-camera baseline the theory column assumes, m (Xtion / Kinect v1: 0.075).
    pub baseline_m: f32,
}

impl Default for RealismOptions {
    fn default() -> Self {
        Self {
            step_m: 0.04,
            max_gap_px: 40,
            plane_inlier_m: 0.015,
            range_edges_m: vec![0.4, 0.8, 1.0, 1.2, 1.6, 3.0],
            baseline_m: 0.075,
        }
    }
}

/// The steps whose farther side lies one way.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Steps {
    /// Steps seen.
    pub count: usize,
    /// Of them, with an invalid gap of at least one pixel.
    pub with_gap: usize,
    /// Median gap, px (0 when none).
    pub median_gap_px: f64,
    /// Mean gap, px.
    pub mean_gap_px: f64,
    /// Median of the gap the baseline predicts, `fx b (1/z_near - 1/z_far)`, px.
    pub median_theory_px: f64,
    /// The steps whose predicted gap is 8-16 px (an object's edge 0.3-0.6 m before what is
    /// behind it, at a metre): how many, their median gap and prediction; the figure to hold
    /// real and simulated frames against each other on like content.
    pub object_edges: EdgeBand,
    /// Gap against prediction: the slope and intercept (px) of a line through the median gaps
    /// of the steps binned by prediction (bins of at least 20 steps and a median gap of at
    /// least 2 px, predictions 3-40 px);
    /// `slope x baseline` is the baseline that explains the bands. `None` with under 2 bins.
    pub gap_line: Option<[f64; 2]>,
}

/// Steps of one band of predicted gaps.
#[derive(Debug, Clone, Default, Serialize)]
pub struct EdgeBand {
    /// Steps in the band.
    pub count: usize,
    /// Their median gap, px.
    pub median_gap_px: f64,
    /// Their median prediction, px.
    pub median_theory_px: f64,
}

/// The plane noise in one range band.
#[derive(Debug, Clone, Serialize)]
pub struct RangeNoise {
    /// From, m.
    pub from_m: f32,
    /// To, m.
    pub to_m: f32,
    /// Plane inliers in the band.
    pub points: usize,
    /// RMS distance to the plane, mm: noise and whatever keeps the surface off one plane.
    pub rms_mm: f64,
    /// Mean signed distance to the plane, mm: the band's systematic part (a sensor's depth
    /// distortion, a floor that is not flat).
    pub mean_mm: f64,
    /// The noise alone: `1.4826 x` the median absolute deviation about the band's median, mm.
    pub robust_mm: f64,
    /// Median cosine between the rays and the plane's normal: how obliquely the band is seen
    /// (an axial noise shows `cos` times itself off the plane).
    pub median_cos_incidence: f64,
}

/// How a frame fails.
#[derive(Debug, Clone, Serialize)]
pub struct Realism {
    /// Image size, px.
    pub size_px: [u32; 2],
    /// Valid depth pixels / all.
    pub valid_fraction: f64,
    /// Valid fraction over the table's region (the box of the plane inliers' pixels: table and
    /// objects on it), where real and simulated frames hold the same kind of content.
    pub table_region_valid_fraction: f64,
    /// The same inside the registered area (the table's region less [`Realism::border_px`]): a
    /// real table that fills the frame reaches into the registration border, a simulated one
    /// need not, so this is the figure to hold like content against.
    pub registered_region_valid_fraction: f64,
    /// Steps with the farther side on the right (`+u`).
    pub far_right: Steps,
    /// Steps with the farther side on the left.
    pub far_left: Steps,
    /// The table plane's noise by range.
    pub plane_noise: Vec<RangeNoise>,
    /// Valid pixels between a near and a far horizontal neighbour (neither surface) / valid.
    pub flying_fraction: f64,
    /// Columns or rows without depth at the image's borders, `[left, top, right, bottom]`: the
    /// median over the middle half of the rows (columns) of the leading invalid run.
    pub border_px: [u32; 4],
}

/// Measure `depth` (seen by `camera`).
pub fn measure(depth: &DepthImage, camera: &CameraModel, opts: &RealismOptions) -> Result<Realism> {
    let (w, h) = (depth.width_px as usize, depth.height_px as usize);
    let z = |u: usize, v: usize| depth.depth_m(v * w + u);
    let valid = (0..w * h).filter(|&i| depth.depth_m(i).is_some()).count();
    let (mut right, mut left) = (Vec::new(), Vec::new());
    let mut flying = 0usize;
    for v in 0..h {
        let mut last: Option<(usize, f32)> = None;
        for u in 0..w {
            let Some(zu) = z(u, v) else { continue };
            if let Some((u0, z0)) = last {
                let gap = u - u0 - 1;
                if (zu - z0).abs() > opts.step_m && gap <= opts.max_gap_px {
                    let (near, far) = (z0.min(zu), z0.max(zu));
                    let theory =
                        camera.fx * f64::from(opts.baseline_m) * (1.0 / f64::from(near) - 1.0 / f64::from(far));
                    if zu > z0 { &mut right } else { &mut left }.push((gap, theory));
                }
            }
            last = Some((u, zu));
        }
        // A flying pixel sits between its neighbours' depths, away from both.
        for u in 1..w.saturating_sub(1) {
            let (Some(a), Some(b), Some(c)) = (z(u - 1, v), z(u, v), z(u + 1, v)) else { continue };
            let (near, far) = (a.min(c), a.max(c));
            if far - near > opts.step_m && b - near > opts.step_m / 4.0 && far - b > opts.step_m / 4.0 {
                flying += 1;
            }
        }
    }
    let cloud = cloud_from_depth(depth, camera, &glam::DAffine3::IDENTITY)?;
    let (plane_noise, region) = plane_noise(&cloud.points, w, opts);
    let border_px = border(&|u, v| z(u, v).is_some(), w, h);
    let valid_in = |[u0, v0, u1, v1]: [usize; 4]| {
        if u1 < u0 || v1 < v0 {
            return 0.0;
        }
        let n = (u1 - u0 + 1) * (v1 - v0 + 1);
        let ok = (v0..=v1).flat_map(|v| (u0..=u1).map(move |u| (u, v))).filter(|&(u, v)| z(u, v).is_some()).count();
        ok as f64 / n as f64
    };
    let [l, t, r, b] = border_px.map(|p| p as usize);
    let registered = region.map(|[u0, v0, u1, v1]| {
        [u0.max(l), v0.max(t), u1.min(w.saturating_sub(1 + r)), v1.min(h.saturating_sub(1 + b))]
    });
    Ok(Realism {
        size_px: [depth.width_px, depth.height_px],
        valid_fraction: valid as f64 / (w * h).max(1) as f64,
        table_region_valid_fraction: region.map_or(0.0, valid_in),
        registered_region_valid_fraction: registered.map_or(0.0, valid_in),
        far_right: steps(&right),
        far_left: steps(&left),
        plane_noise,
        flying_fraction: flying as f64 / valid.max(1) as f64,
        border_px,
    })
}

/// The invalid border of a `w` x `h` image whose pixel `(u, v)` is valid when `ok(u, v)`.
fn border(ok: &dyn Fn(usize, usize) -> bool, w: usize, h: usize) -> [u32; 4] {
    let run = |len: usize, valid_at: &dyn Fn(usize) -> bool| (0..len).take_while(|&i| !valid_at(i)).count() as f64;
    let med = |v: Vec<f64>| median(v) as u32;
    let rows = h / 4..h - h / 4;
    let cols = w / 4..w - w / 4;
    [
        med(rows.clone().map(|v| run(w, &|i| ok(i, v))).collect()),
        med(cols.clone().map(|u| run(h, &|i| ok(u, i))).collect()),
        med(rows.map(|v| run(w, &|i| ok(w - 1 - i, v))).collect()),
        med(cols.map(|u| run(h, &|i| ok(u, h - 1 - i))).collect()),
    ]
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn steps(found: &[(usize, f64)]) -> Steps {
    let gaps: Vec<f64> = found.iter().map(|s| s.0 as f64).collect();
    let band: Vec<&(usize, f64)> = found.iter().filter(|s| (8.0..16.0).contains(&s.1)).collect();
    Steps {
        count: found.len(),
        with_gap: found.iter().filter(|s| s.0 > 0).count(),
        mean_gap_px: gaps.iter().sum::<f64>() / gaps.len().max(1) as f64,
        median_gap_px: median(gaps),
        median_theory_px: median(found.iter().map(|s| s.1).collect()),
        object_edges: EdgeBand {
            count: band.len(),
            median_gap_px: median(band.iter().map(|s| s.0 as f64).collect()),
            median_theory_px: median(band.iter().map(|s| s.1).collect()),
        },
        gap_line: gap_line(found),
    }
}

/// The line through the median gaps of steps binned by prediction ([`Steps::gap_line`]).
fn gap_line(found: &[(usize, f64)]) -> Option<[f64; 2]> {
    const EDGES: [f64; 8] = [3.0, 5.0, 7.0, 9.0, 12.0, 16.0, 24.0, 40.0];
    let points: Vec<(f64, f64)> = EDGES
        .windows(2)
        .filter_map(|e| {
            let inside: Vec<&(usize, f64)> = found.iter().filter(|s| (e[0]..e[1]).contains(&s.1)).collect();
            let gap = median(inside.iter().map(|s| s.0 as f64).collect());
            // Bins whose bands are mostly filled (edge fattening clips them to 0) would flatten it.
            (inside.len() >= 20 && gap >= 2.0).then(|| (median(inside.iter().map(|s| s.1).collect()), gap))
        })
        .collect();
    if points.len() < 2 {
        return None;
    }
    let n = points.len() as f64;
    let (mx, my) = (points.iter().map(|p| p.0).sum::<f64>() / n, points.iter().map(|p| p.1).sum::<f64>() / n);
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let slope = if sxx > 0.0 { sxy / sxx } else { 0.0 };
    Some([slope, my - slope * mx])
}

/// The table plane's RMS noise by range band, and the pixel box of its inliers.
fn plane_noise(points: &[Vec3], width: usize, opts: &RealismOptions) -> (Vec<RangeNoise>, Option<[usize; 4]>) {
    let Ok(fit) = fit_plane(points, Vec3::ZERO, &PlaneOptions::default()) else { return (Vec::new(), None) };
    let bands = opts.range_edges_m.windows(2).map(|e| (e[0], e[1])).collect::<Vec<_>>();
    let mut residuals_m: Vec<Vec<f32>> = vec![Vec::new(); bands.len()];
    let mut cos: Vec<Vec<f64>> = vec![Vec::new(); bands.len()];
    let mut region: Option<[usize; 4]> = None;
    for (i, p) in points.iter().enumerate() {
        let d = fit.plane.height_m(*p);
        if !(p.is_finite() && d.abs() <= opts.plane_inlier_m) {
            continue;
        }
        let (u, v) = (i % width, i / width);
        region = Some(match region {
            Some([u0, v0, u1, v1]) => [u0.min(u), v0.min(v), u1.max(u), v1.max(v)],
            None => [u, v, u, v],
        });
        let range = p.length();
        if let Some(k) = bands.iter().position(|&(a, b)| range >= a && range < b) {
            residuals_m[k].push(d);
            cos[k].push(f64::from((p.dot(fit.plane.normal) / range).abs()));
        }
    }
    let noise = bands
        .iter()
        .zip(residuals_m.into_iter().zip(cos))
        .filter(|(_, (d, _))| d.len() >= 100)
        .map(|(&(from_m, to_m), (d, cos))| {
            let n = d.len() as f64;
            let sq: f64 = d.iter().map(|&x| f64::from(x) * f64::from(x)).sum();
            let mean: f64 = d.iter().map(|&x| f64::from(x)).sum::<f64>() / n;
            let mid = median(d.iter().map(|&x| f64::from(x)).collect());
            let mad = median(d.iter().map(|&x| (f64::from(x) - mid).abs()).collect());
            RangeNoise {
                from_m,
                to_m,
                points: d.len(),
                rms_mm: (sq / n).sqrt() * 1e3,
                mean_mm: mean * 1e3,
                robust_mm: 1.4826 * mad * 1e3,
                median_cos_incidence: median(cos),
            }
        })
        .collect();
    (noise, region)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::cloud::DepthData;

    /// A wall at 1.5 m, a box at 1.0 m in front of it, and beside the box's right edge the band a
    /// projector on the left would leave unlit: the gaps come out on the far-right side, as wide
    /// as drawn, against the baseline's prediction; the left edge has none.
    #[test]
    fn a_shadow_band_shows_on_its_side_only() {
        let (w, h) = (160u32, 120u32);
        let camera = CameraModel::pinhole(w, h, 120.0, 120.0, 79.5, 59.5).expect("camera");
        let theory = 120.0 * 0.075 * (1.0 / 1.0 - 1.0 / 1.5); // 3 px
        let band = 3usize;
        let mut mm = vec![1500u16; (w * h) as usize];
        for v in 30..90 {
            for u in 50..100 {
                mm[v * w as usize + u] = 1000;
            }
            for u in 100..100 + band {
                mm[v * w as usize + u] = 0;
            }
        }
        let depth = DepthImage::new(w, h, DepthData::Millimetres(mm)).expect("depth");
        let r = measure(&depth, &camera, &RealismOptions::default()).expect("measure");
        assert_eq!(r.far_right.count, 60, "{r:?}");
        assert_eq!(r.far_right.with_gap, 60);
        assert!((r.far_right.median_gap_px - band as f64).abs() < 1e-9);
        assert!((r.far_right.median_theory_px - theory).abs() < 1e-6);
        assert_eq!(r.far_left.count, 60);
        assert_eq!(r.far_left.with_gap, 0);
        let invalid = (60 * band) as f64 / f64::from(w * h);
        assert!((r.valid_fraction - (1.0 - invalid)).abs() < 1e-9);
        assert_eq!(r.flying_fraction, 0.0);
    }

    /// A tilted plane with known noise: the RMS by range comes back, and a pixel between two
    /// surfaces counts as flying.
    #[test]
    fn plane_noise_and_flying_pixels() {
        let (w, h) = (200u32, 150u32);
        let camera = CameraModel::pinhole(w, h, 150.0, 150.0, 99.5, 74.5).expect("camera");
        let mut rng = crate::base::rng::SplitMix64::new(3);
        let sigma_m = 0.003;
        let mut z = Vec::with_capacity((w * h) as usize);
        for v in 0..h {
            for _ in 0..w {
                // A plane at a slant (1/z linear in v), farther up the image: 0.8 to 1.3 m.
                let base = 1.0 / (0.95 + 0.003 * (v as f32 - 75.0));
                let noise = (rng.next_f64() - 0.5) * 2.0 * 3f64.sqrt() * sigma_m;
                z.push(base + noise as f32);
            }
        }
        z[75 * w as usize + 100] = 0.5 * (z[75 * w as usize + 99] + 2.0);
        z[75 * w as usize + 101] = 2.0;
        let depth = DepthImage::new(w, h, DepthData::Metres(z)).expect("depth");
        let r = measure(&depth, &camera, &RealismOptions::default()).expect("measure");
        assert!(!r.plane_noise.is_empty(), "{r:?}");
        for band in &r.plane_noise {
            // Depth noise seen along the plane's normal: a little under sigma.
            assert!(band.rms_mm > 1.5 && band.rms_mm < 3.3, "{band:?}");
        }
        assert!(r.flying_fraction > 0.0 && r.flying_fraction < 1e-3, "{}", r.flying_fraction);
        assert!(r.table_region_valid_fraction > 0.99);
    }

    /// A plane filling the frame behind a ragged registration border (20 px, 12 px on every
    /// fourth row), with 4 % of its pixels
    /// 10 mm off (a table's front face, an object's base): the RMS counts them, the robust
    /// figure gives the noise of the same plane without them; the
    /// table's region reaches into the border, the registered one does not.
    #[test]
    fn robust_noise_and_the_registered_region() {
        let (w, h) = (200u32, 150u32);
        let camera = CameraModel::pinhole(w, h, 150.0, 150.0, 99.5, 74.5).expect("camera");
        let frame = |outliers: bool| {
            let mut rng = crate::base::rng::SplitMix64::new(9);
            let mut z = Vec::with_capacity((w * h) as usize);
            for v in 0..h {
                for u in 0..w {
                    let base = 1.0 / (0.95 + 0.003 * (v as f32 - 75.0));
                    let mut d = base + (rng.normal() * 0.002) as f32;
                    if outliers && (u * 7 + v * 13) % 25 == 0 {
                        d += 0.010;
                    }
                    let border = if v % 4 == 0 { 12 } else { 20 };
                    z.push(if u < border { 0.0 } else { d });
                }
            }
            let depth = DepthImage::new(w, h, DepthData::Metres(z)).expect("depth");
            measure(&depth, &camera, &RealismOptions::default()).expect("measure")
        };
        let (clean, dirty) = (frame(false), frame(true));
        assert_eq!(dirty.border_px[0], 20);
        for (c, d) in clean.plane_noise.iter().zip(&dirty.plane_noise) {
            assert!(d.rms_mm > 1.1 * c.rms_mm, "{c:?} {d:?}");
            assert!((d.robust_mm / c.robust_mm - 1.0).abs() < 0.12, "{c:?} {d:?}");
            assert!((c.robust_mm / c.rms_mm - 1.0).abs() < 0.1, "{c:?}");
            assert!(c.mean_mm.abs() < 0.3, "{c:?}");
            assert!(c.median_cos_incidence > 0.0 && c.median_cos_incidence <= 1.0, "{c:?}");
        }
        assert!(dirty.table_region_valid_fraction < 0.98, "{}", dirty.table_region_valid_fraction);
        assert!(dirty.registered_region_valid_fraction > 0.999, "{}", dirty.registered_region_valid_fraction);
    }
}
