//! More views of a scene from a robot that turns round the table: each view's camera looks at the
//! point the first view's optical axis meets (the objects' middle height), from the first view's
//! eye turned about the vertical through that point. A Tiago does this by stepping sideways
//! and panning its head back onto the table (a pan of the head alone, about the head's own
//! axis, moves the Xtion by a few centimetres and shows nothing new); the views' `base_link` is
//! the robot's base at the first view (odometry's frame), so each view's camera pose is on `/tf`.
//!
//! The sweep: view 0 is the scene's own; the others turn by `±sweep_deg · j / m`, `j = 1..=m`,
//! nearest first, alternating sides (3 views over ±20°: 0, -20, +20).

use gazepick_core::base::rng::SplitMix64;
use glam::{DAffine3, DQuat, DVec3};

use crate::layout::Layout;

/// The turn of each view about the vertical through the look-at point, degrees (view 0: 0).
pub fn sweep_angles_deg(sweep_deg: f64, views: usize) -> Vec<f64> {
    let others = views.saturating_sub(1);
    let m = others.div_ceil(2).max(1) as f64;
    let mut out = vec![0.0];
    for k in 0..others {
        let j = (k / 2 + 1) as f64;
        let sign = if k % 2 == 0 { -1.0 } else { 1.0 };
        out.push(sign * sweep_deg * j / m);
    }
    out.truncate(views.max(1));
    out
}

/// The point the first view's optical axis meets `height_m` above the table, `base`: `None`
/// when the camera does not look down at it.
pub fn look_at_point(layout: &Layout, height_m: f64) -> Option<DVec3> {
    let eye = layout.base_from_camera.translation;
    let axis = layout.base_from_camera.matrix3.z_axis;
    let z = layout.table.height_m + height_m;
    (axis.z < -1e-6).then(|| eye + axis * ((z - eye.z) / axis.z))
}

/// The camera pose of every view of the sweep (`base_from_camera`, optical frame): the first
/// view's turned about the vertical through [`look_at_point`] (6 cm above the table, where the
/// generator aims the camera). `None` when the first view does not look down at the table.
pub fn sweep_poses(layout: &Layout, sweep_deg: f64, views: usize) -> Option<Vec<DAffine3>> {
    let pivot = look_at_point(layout, 0.06)?;
    let first = layout.base_from_camera;
    Some(
        sweep_angles_deg(sweep_deg, views)
            .into_iter()
            .map(|deg| {
                let turn = DQuat::from_rotation_z(deg.to_radians());
                DAffine3 {
                    matrix3: glam::DMat3::from_quat(turn) * first.matrix3,
                    translation: pivot + turn * (first.translation - pivot),
                }
            })
            .collect(),
    )
}

/// The noise stream of view `k` of the scene seeded `seed` (view 0 keeps the scene's own).
pub fn view_rng(seed: u64, k: usize) -> SplitMix64 {
    SplitMix64::new(seed ^ (k as u64).wrapping_mul(0xA24B_AED4_963E_E407))
}

#[cfg(feature = "render")]
mod render {
    use gazepick_core::base::cloud::PointCloud;
    use glam::DAffine3;

    use crate::error::Result;
    use crate::render::{Frame, Outputs};
    use crate::scene::{Scene, World};
    use crate::spec::SceneSpec;

    /// One more view of a scene: the clean render, the sensor images, the camera pose.
    #[derive(Debug, Clone)]
    pub struct SceneView {
        /// `base_from_camera` (optical frame).
        pub base_from_camera: DAffine3,
        /// Noise-free render (RGB, depth, incidence, ids).
        pub frame: Frame,
        /// Sensor RGB8.
        pub rgb: Vec<u8>,
        /// Sensor depth, `16UC1` mm, 0 invalid.
        pub depth_mm: Vec<u16>,
    }

    impl SceneView {
        /// The view's depth as a point cloud in `base` (its true camera pose).
        pub fn cloud(&self, scene: &Scene) -> Result<PointCloud> {
            crate::scene::depth_cloud(&self.frame, &self.depth_mm, &scene.layout.camera, &self.base_from_camera)
        }
    }

    impl World {
        /// `scene` seen from `base_from_camera`: rendered and through the spec's sensor models,
        /// noise from `rng` ([`super::view_rng`]).
        pub fn render_view(
            &mut self,
            spec: &SceneSpec,
            scene: &Scene,
            base_from_camera: DAffine3,
            rng: &mut gazepick_core::base::rng::SplitMix64,
        ) -> Result<SceneView> {
            let mut layout = scene.layout.clone();
            layout.base_from_camera = base_from_camera;
            let view = Self::view(&layout);
            let frame = self.renderer.render(&view, &self.draw_items(&layout, None), Outputs::ALL)?;
            let (depth_mm, rgb) = self.sensor_images(spec, &layout, &frame, rng);
            Ok(SceneView { base_from_camera, frame, rgb, depth_mm })
        }
    }
}

#[cfg(feature = "render")]
pub use render::SceneView;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sweeps_start_at_the_first_view_and_alternate_sides() {
        assert_eq!(sweep_angles_deg(20.0, 1), vec![0.0]);
        assert_eq!(sweep_angles_deg(20.0, 2), vec![0.0, -20.0]);
        assert_eq!(sweep_angles_deg(20.0, 3), vec![0.0, -20.0, 20.0]);
        assert_eq!(sweep_angles_deg(20.0, 5), vec![0.0, -10.0, 10.0, -20.0, 20.0]);
    }
}
