//! A sensor model fitted from one real frame of a table (`gazepick realism --fit`): the shadow
//! and occlusion baselines and the edge fattening from the gaps beside depth steps, and the
//! registration border. Everything else (noise, quantisation, material dropouts, range) stays
//! the base preset's: a noise fit from the plane's noise by range was tried and dropped (fitted
//! on generated frames it did not return the noise they were made with; docs/DECISIONS.md).

use gazepick_core::robot::realism::Realism;

use super::spec::SensorSpec;

/// What a fit found.
#[derive(Debug, Clone)]
pub struct Fitted {
    /// `base` with the fitted fields.
    pub sensor: SensorSpec,
}

/// Fit `base`'s shadows and border to `real` (a frame measured with
/// `realism::measure` and the default options, baseline 7.5 cm).
pub fn fit_sensor(real: &Realism, base: &SensorSpec, reference_baseline_m: f64) -> Fitted {
    let mut sensor = base.clone();
    let baseline = |line: Option<[f64; 2]>, old: f64| line.map_or(old, |[slope, _]| (slope * reference_baseline_m).max(0.0));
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
    sensor.preset = base.preset.clone();
    Fitted { sensor }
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
        let fitted = fit_sensor(&real, &base, 0.075).sensor;
        let close = |got: f64, want: f64| (got - want).abs() <= 0.1 * want;
        assert!(close(fitted.shadow_baseline_m, 0.05), "shadow {} ({:?})", fitted.shadow_baseline_m, real.far_left);
        assert!(close(fitted.occlusion_baseline_m, 0.025), "occlusion {} ({:?})", fitted.occlusion_baseline_m, real.far_right);
        assert_eq!(fitted.edge_fattening_px, [3, 1], "{:?} {:?}", real.far_left.gap_line, real.far_right.gap_line);
        assert_eq!(fitted.border_px, [20, 10, 30, 15]);
        // What the fit does not touch stays the base preset's.
        assert_eq!(fitted.axial_noise_m, base.axial_noise_m);
        assert_eq!(fitted.preset, "clean");
        assert!(sensor_block(&fitted).starts_with("[sensor]\npreset = \"clean\""));
    }
}
