//! A sensor model fitted from one real frame of a table (`gazepick realism --fit`): the shadow
//! and occlusion baselines and the edge fattening from the gaps beside depth steps, and the
//! registration border; the axial noise by simulation on the frame's own table ([`fit_noise`]).
//! Everything else (quantisation, lateral noise, material dropouts, range) stays the base
//! preset's. (An analytic noise fit from the plane's RMS by range was tried first and dropped:
//! fitted on generated frames it did not return the noise they were made with.)

use gazepick_core::base::camera::CameraModel;
use gazepick_core::base::cloud::{cloud_from_depth, DepthData, DepthImage};
use gazepick_core::base::rng::SplitMix64;
use gazepick_core::robot::plane::{fit_plane, PlaneOptions};
use gazepick_core::robot::realism::{measure, RangeNoise, Realism, RealismOptions};
use glam::Vec3;

use super::spec::SensorSpec;
use super::{depth_image_mm, DepthModel};
use crate::render::Frame;

/// Bands whose real plane noise (robust) is above this are left out of the noise fit: the
/// plane's inlier distance (15 mm) cuts their tails.
pub const MAX_FIT_NOISE_MM: f64 = 6.0;

/// The axial noise that makes the frame's own table, seen through the sensor model, as noisy by
/// range as the real one, with how well it does.
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseFit {
    /// `[a, c]` of `a + c (z - 0.4)^2`, m.
    pub axial_noise_m: [f64; 2],
    /// Bands fitted.
    pub bands: usize,
    /// RMS of the relative error of the simulated band noise (robust) against the real, over them.
    pub residual: f64,
    /// Per fitted band: `[from m, to m, real mm, regenerated mm]` (robust noise), the frame's own
    /// table regenerated through the fitted noise.
    pub bands_mm: Vec<[f64; 4]>,
}

/// Fit the axial noise of `base` to the real frame `depth` by simulation: the table's inliers are
/// replaced by the fitted plane (noise-free, with its incidence), the sensor model (noise only:
/// the frame has its own shadows and border) makes depth of it for each candidate `[a, c]` (the
/// same random draws for all), and the candidate whose plane noise by range is nearest the
/// real one's (`real`, bands up to [`MAX_FIT_NOISE_MM`]) wins, on a grid refined twice. Both
/// sides use the robust figure ([`RangeNoise::robust_mm`]): a real surface's systematic offsets
/// (a sensor's distortion, a floor that is not flat) are not the sensor's noise, and a noise
/// fitted to them made generated tables noisier than the real floor (docs/DECISIONS.md).
/// `None` without a plane or a band to fit.
pub fn fit_noise(depth: &DepthImage, camera: &CameraModel, real: &Realism, base: &SensorSpec) -> Option<NoiseFit> {
    let opts = RealismOptions::default();
    let bands: Vec<&RangeNoise> = real.plane_noise.iter().filter(|b| b.robust_mm <= MAX_FIT_NOISE_MM).collect();
    if bands.is_empty() {
        return None;
    }
    let frame = clean_table(depth, camera, opts.plane_inlier_m)?;
    let noise_only = SensorSpec {
        shadow_baseline_m: 0.0,
        occlusion_baseline_m: 0.0,
        border_px: [0; 4],
        dark_dropout: 0.0,
        glossy_dropout: 0.0,
        flying_pixels: 0.0,
        ..base.clone()
    };
    // The regenerated table's robust noise in each fitted band (`NAN`: the band is missing).
    let regenerate = |axial: [f64; 2]| -> Vec<f64> {
        let sensor = SensorSpec { axial_noise_m: axial, ..noise_only.clone() };
        let mm =
            depth_image_mm(&frame, DepthModel { sensor: &sensor, fx_px: camera.fx }, None, &mut SplitMix64::new(17));
        let sim = DepthImage::new(depth.width_px, depth.height_px, DepthData::Millimetres(mm))
            .ok()
            .and_then(|image| measure(&image, camera, &opts).ok());
        bands
            .iter()
            .map(|b| {
                let band = sim.as_ref().and_then(|s| s.plane_noise.iter().find(|s| s.from_m == b.from_m));
                band.map_or(f64::NAN, |s| s.robust_mm)
            })
            .collect()
    };
    let cost = |axial: [f64; 2]| -> f64 {
        regenerate(axial).iter().zip(&bands).map(|(&sim, b)| band_cost(sim, b.robust_mm)).sum::<f64>()
    };
    let (mut centre, mut span) = ([0.0016, 0.0032], [0.0028, 0.0056]);
    let mut best = (centre, cost(centre));
    for _ in 0..3 {
        for i in 0..5 {
            for j in 0..5 {
                let a = (centre[0] + span[0] * (f64::from(i) / 4.0 - 0.5)).max(0.0);
                let c = (centre[1] + span[1] * (f64::from(j) / 4.0 - 0.5)).max(0.0);
                let k = cost([a, c]);
                if k < best.1 {
                    best = ([a, c], k);
                }
            }
        }
        centre = best.0;
        span = [span[0] / 3.0, span[1] / 3.0];
    }
    // The reported figures are those of the rounded noise the block is written with.
    let axial_noise_m = best.0.map(|x| (x * 1e6).round() / 1e6);
    let bands_mm: Vec<[f64; 4]> = bands
        .iter()
        .zip(regenerate(axial_noise_m))
        .map(|(b, sim)| [f64::from(b.from_m), f64::from(b.to_m), b.robust_mm, sim])
        .collect();
    let residual = (bands_mm.iter().map(|b| band_cost(b[3], b[2])).sum::<f64>() / bands.len() as f64).sqrt();
    Some(NoiseFit { axial_noise_m, bands: bands.len(), residual, bands_mm })
}

/// The squared relative error of a regenerated band's noise against the real one's (a band the
/// regenerated frame lacks, `NAN`, costs 1).
fn band_cost(regenerated_mm: f64, real_mm: f64) -> f64 {
    if regenerated_mm.is_finite() {
        (regenerated_mm / real_mm - 1.0).powi(2)
    } else {
        1.0
    }
}

/// The frame with its table plane's inliers moved onto the plane (incidence from its normal),
/// other valid pixels as they are (incidence 1), nothing where there was no depth.
fn clean_table(depth: &DepthImage, camera: &CameraModel, inlier_m: f32) -> Option<Frame> {
    let cloud = cloud_from_depth(depth, camera, &glam::DAffine3::IDENTITY).ok()?;
    let plane = fit_plane(&cloud.points, Vec3::ZERO, &PlaneOptions::default()).ok()?.plane;
    let (w, h) = (depth.width_px as usize, depth.height_px as usize);
    let mut depth_m = vec![0.0f32; w * h];
    let mut cos = vec![0.0f32; w * h];
    for (i, p) in cloud.points.iter().enumerate() {
        if !p.is_finite() {
            continue;
        }
        let (u, v) = ((i % w) as f64, (i / w) as f64);
        let ray = glam::DVec3::new((u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, 1.0);
        let along = plane.normal.as_dvec3().dot(ray);
        let z_plane = -f64::from(plane.offset_m) / along;
        if plane.height_m(*p).abs() <= inlier_m && z_plane.is_finite() && z_plane > 0.0 {
            depth_m[i] = z_plane as f32;
            cos[i] = (along.abs() / ray.length()) as f32;
        } else {
            depth_m[i] = p.z;
            cos[i] = 1.0;
        }
    }
    Some(Frame { width_px: w as u32, height_px: h as u32, depth_m, cos_incidence: cos, ..Default::default() })
}

/// What a fit found.
#[derive(Debug, Clone)]
pub struct Fitted {
    /// `base` with the fitted fields.
    pub sensor: SensorSpec,
    /// The noise fit (`None`: no plane band to fit; the base's noise is kept).
    pub noise: Option<NoiseFit>,
}

/// Fit `base`'s shadows, fattening, border and axial noise to the real frame `depth` seen by
/// `camera`, measured as `real` (`realism::measure` with the default options, baseline 7.5 cm).
pub fn fit_sensor(depth: &DepthImage, camera: &CameraModel, real: &Realism, base: &SensorSpec) -> Fitted {
    let reference_baseline_m = f64::from(RealismOptions::default().baseline_m);
    let mut sensor = base.clone();
    let baseline =
        |line: Option<[f64; 2]>, old: f64| line.map_or(old, |[slope, _]| (slope * reference_baseline_m).max(0.0));
    // The projector is on +x: its shadows are on the far-left side of steps.
    sensor.shadow_baseline_m = baseline(real.far_left.gap_line, base.shadow_baseline_m);
    sensor.occlusion_baseline_m = baseline(real.far_right.gap_line, base.occlusion_baseline_m);
    let fattening = |line: Option<[f64; 2]>, old: u32| {
        // A band `k` px narrower than the geometry's: the line's intercept is `-k`. (On generated
        // occlusion200 scenes the edge dropout adds up to 1 px back: the xtion preset's [3, 2]
        // was set so that their object-edge gaps match the real frame's.)
        line.map_or(old, |[_, intercept]| (-intercept).round().clamp(0.0, 50.0) as u32)
    };
    sensor.edge_fattening_px = [
        fattening(real.far_left.gap_line, base.edge_fattening_px[0]),
        fattening(real.far_right.gap_line, base.edge_fattening_px[1]),
    ];
    sensor.border_px = real.border_px;
    let noise = fit_noise(depth, camera, real, base);
    if let Some(n) = &noise {
        sensor.axial_noise_m = n.axial_noise_m;
    }
    Fitted { sensor, noise }
}

/// The `[sensor]` block of `sensor`, every field written (a spec can include it as it is).
pub fn sensor_block(sensor: &SensorSpec) -> String {
    format!("[sensor]\n{}", toml::to_string(sensor).unwrap_or_default())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::render::Frame;
    use crate::sensor::{depth_image_mm, DepthModel};
    use gazepick_core::base::camera::CameraModel;
    use gazepick_core::base::cloud::{DepthData, DepthImage};
    use gazepick_core::base::rng::SplitMix64;
    use gazepick_core::robot::realism::{measure, RealismOptions};

    /// Boxes 0.8-1.25 m before a wall at 1.5 m, seen through a sensor with known shadows,
    /// fattening and border: the fit gives them back.
    #[test]
    fn the_fit_recovers_the_shadows_fattening_and_border_it_was_made_with() {
        let (w, h, fx) = (640usize, 480usize, 570.0);
        let mut depth = vec![1.5f32; w * h];
        // One box per band of rows and columns, at depths that put their bands in every bin.
        let boxes = [(40, 110, 0.8f32), (170, 240, 0.9), (300, 370, 1.0), (430, 500, 1.1), (560, 610, 1.25)];
        for y in 40..440 {
            for &(x0, x1, z) in &boxes {
                let z = z + 0.1 * ((y / 100) as f32);
                for x in x0..x1 {
                    depth[y * w + x] = z.min(1.4);
                }
            }
        }
        let frame = Frame {
            width_px: w as u32,
            height_px: h as u32,
            depth_m: depth,
            cos_incidence: vec![1.0; w * h],
            ..Default::default()
        };
        let truth = SensorSpec {
            shadow_baseline_m: 0.05,
            occlusion_baseline_m: 0.025,
            edge_fattening_px: [3, 1],
            border_px: [20, 10, 30, 15],
            ..SensorSpec::xtion()
        };
        let mm = depth_image_mm(&frame, DepthModel { sensor: &truth, fx_px: fx }, None, &mut SplitMix64::new(5));
        let image = DepthImage::new(w as u32, h as u32, DepthData::Millimetres(mm)).expect("depth");
        let camera = CameraModel::pinhole(w as u32, h as u32, fx, fx, 319.5, 239.5).expect("camera");
        let real = measure(&image, &camera, &RealismOptions::default()).expect("measure");
        let base = SensorSpec::clean();
        let fitted = fit_sensor(&image, &camera, &real, &base).sensor;
        let close = |got: f64, want: f64| (got - want).abs() <= 0.1 * want;
        assert!(close(fitted.shadow_baseline_m, 0.05), "shadow {} ({:?})", fitted.shadow_baseline_m, real.far_left);
        assert!(
            close(fitted.occlusion_baseline_m, 0.025),
            "occlusion {} ({:?})",
            fitted.occlusion_baseline_m,
            real.far_right
        );
        assert_eq!(fitted.edge_fattening_px, [3, 1], "{:?} {:?}", real.far_left.gap_line, real.far_right.gap_line);
        assert_eq!(fitted.border_px, [20, 10, 30, 15]);
        // What the fit does not touch stays the base preset's.
        assert_eq!((fitted.lateral_noise_px, fitted.dark_dropout), (base.lateral_noise_px, base.dark_dropout));
        assert_eq!(fitted.preset, "clean");
        assert!(sensor_block(&fitted).starts_with("[sensor]\npreset = \"clean\""));
    }

    /// A floor from 0.6 to 2.5 m seen from 0.8 m up, made with a noise twice Nguyen's slope:
    /// the fit by simulation gives `a` and `c` back within 10 %.
    #[test]
    fn the_noise_fit_recovers_the_noise_it_was_made_with() {
        let (w, h, fx) = (640usize, 480usize, 570.0);
        let camera = CameraModel::pinhole(w as u32, h as u32, fx, fx, 319.5, 239.5).expect("camera");
        // Camera 0.8 m above a floor, pitched down 40 degrees: the floor's plane in camera frame.
        let pitch = 40f64.to_radians();
        let normal = glam::DVec3::new(0.0, -pitch.cos(), -pitch.sin());
        let offset = 0.8;
        let mut depth_m = vec![0.0f32; w * h];
        let mut cos = vec![0.0f32; w * h];
        for v in 0..h {
            for u in 0..w {
                let ray = glam::DVec3::new((u as f64 - 319.5) / fx, (v as f64 - 239.5) / fx, 1.0);
                let along = normal.dot(ray);
                if along < -1e-6 {
                    let z = offset / -along;
                    if z < 4.0 {
                        depth_m[v * w + u] = z as f32;
                        cos[v * w + u] = (along.abs() / ray.length()) as f32;
                    }
                }
            }
        }
        let frame =
            Frame { width_px: w as u32, height_px: h as u32, depth_m, cos_incidence: cos, ..Default::default() };
        let truth = SensorSpec { axial_noise_m: [0.0015, 0.004], ..SensorSpec::clean() };
        let mm = depth_image_mm(&frame, DepthModel { sensor: &truth, fx_px: fx }, None, &mut SplitMix64::new(3));
        let image = DepthImage::new(w as u32, h as u32, DepthData::Millimetres(mm)).expect("depth");
        let real = measure(&image, &camera, &RealismOptions::default()).expect("measure");
        let fit = fit_noise(&image, &camera, &real, &SensorSpec::clean()).expect("a fit");
        assert!(fit.bands >= 3, "{fit:?} {:?}", real.plane_noise);
        let [a, c] = fit.axial_noise_m;
        assert!((a - 0.0015).abs() <= 0.00015 && (c - 0.004).abs() <= 0.0004, "{fit:?} {:?}", real.plane_noise);
    }
}
