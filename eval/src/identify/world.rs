//! The simulated world behind the pipeline's inputs: a scene as the robot frame a log reader
//! would give, the wearer's glasses frames rendered on demand ([`SimFrames`]), the transforms as
//! the log carries them, and the truth read off the renders (which object the gaze is on).

use gazepick_core::base::camera::{CameraInfo, CameraModel};
use gazepick_core::base::cloud::{DepthData, DepthImage};
use gazepick_core::base::image::{BoxPx, RgbImage};
use gazepick_core::glasses::frames::{FramePart, SceneFrames};
use gazepick_core::io::log::{RobotFrame, TfBuffer};
use gazepick_core::io::ros2::{Header, Image, Time};
use gazepick_sim::egocam::{EgoFrame, EgoOptions, Egocam, Shot};
use gazepick_sim::record::{self, BASE_FRAME, OPTICAL_FRAME};
use gazepick_sim::scene::{Scene, World};
use gazepick_sim::wearer::{frame_noise_seed, Trial};

use crate::Result;

/// Scene `scene` as the robot frame stamped `stamp_ns` that reading its `generate` log gives: the
/// camera from the camera info the log writes, `base_from_camera` through the log's static
/// transforms, the registered `rgb8` colour image and the `16UC1` depth.
pub fn robot_frame(scene: &Scene, stamp_ns: i64) -> Result<RobotFrame> {
    let mut tf = TfBuffer::default();
    tf.insert_message(&record::robot_tf(scene, stamp_ns), true);
    let stamp = Time::from_ns(stamp_ns);
    let info = record::camera_info(scene, stamp);
    let camera = CameraModel::from_camera_info(&CameraInfo {
        width: info.width,
        height: info.height,
        distortion_model: info.distortion_model,
        d: info.d,
        k: info.k,
    })?;
    let (w, h) = (scene.frame.width_px, scene.frame.height_px);
    let depth = DepthImage::new(w, h, DepthData::Millimetres(scene.depth_mm.clone()))?;
    let pose = tf.lookup(BASE_FRAME, OPTICAL_FRAME, stamp_ns);
    let rgb = Image::rgb8(Header { stamp, frame_id: OPTICAL_FRAME.into() }, w, h, scene.rgb.clone());
    Ok(RobotFrame {
        stamp_ns,
        depth,
        camera,
        frame_id: OPTICAL_FRAME.into(),
        base_from_camera: pose,
        rgb: Some(rgb),
        rgb_camera: Some(camera),
        base_from_rgb: pose,
        topic: record::topics::DEPTH.into(),
    })
}

/// The glasses' poses at `stamps_ns` as a log's `/tf` carries them.
pub fn glasses_tf(trial: &Trial, stamps_ns: &[i64]) -> TfBuffer {
    let mut tf = TfBuffer::default();
    for &s in stamps_ns {
        tf.insert_message(&record::glasses_tf(trial, s), false);
    }
    tf
}

/// How the glasses frames of a trial are made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameOptions {
    /// Keep every `step`-th frame of the scene camera's 30 Hz (as `generate --frame-step`).
    pub step: usize,
    /// Pass every frame through the logs' JPEG codec at this quality (then frames are rendered
    /// whole: a region would be cut along other 8x8 blocks). `None`: the renders as they are,
    /// only the region a crop needs.
    pub jpeg_quality: Option<u8>,
}

impl Default for FrameOptions {
    fn default() -> Self {
        Self { step: 1, jpeg_quality: None }
    }
}

/// The frame stamps of `trial` that [`FrameOptions::step`] keeps.
pub fn kept_stamps(trial: &Trial, opts: &FrameOptions) -> Vec<i64> {
    trial.frame_stamps_ns.iter().enumerate().filter(|(j, _)| j % opts.step.max(1) == 0).map(|(_, &s)| s).collect()
}

/// The render of one frame, without its colours: which object is where.
#[derive(Debug, Clone)]
pub struct RenderedIds {
    /// The frame's stamp, ns.
    pub stamp_ns: i64,
    /// The rendered region with its instance ids.
    pub frame: EgoFrame,
}

/// A wearer trial's glasses frames, rendered when the pipeline asks for them.
pub struct SimFrames<'a> {
    world: &'a mut World,
    egocam: &'a Egocam,
    scene: &'a Scene,
    trial: &'a Trial,
    trial_seed: u64,
    stamps: Vec<i64>,
    options: EgoOptions,
    frames: FrameOptions,
    /// The renders' instance ids, by stamp.
    pub rendered: Vec<RenderedIds>,
    /// Wall time spent making the frames, ms: rendering and, with JPEG frames, encoding (a log's
    /// reader only decodes, so the decoding counts as the pipeline's).
    pub render_ms: f64,
    /// The simulation's error behind the last failed [`SceneFrames::frame`].
    pub error: Option<gazepick_sim::Error>,
}

impl std::fmt::Debug for SimFrames<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("SimFrames").field("stamps", &self.stamps.len()).field("frames", &self.frames).finish()
    }
}

impl<'a> SimFrames<'a> {
    /// The frames of `trial` (seeded `trial_seed`) on `scene`, seen by `egocam`.
    pub fn new(
        world: &'a mut World,
        egocam: &'a Egocam,
        scene: &'a Scene,
        trial: &'a Trial,
        trial_seed: u64,
        frames: FrameOptions,
        options: EgoOptions,
    ) -> Self {
        let stamps = kept_stamps(trial, &frames);
        Self {
            world,
            egocam,
            scene,
            trial,
            trial_seed,
            stamps,
            options,
            frames,
            rendered: Vec::new(),
            render_ms: 0.0,
            error: None,
        }
    }

    fn render(&mut self, stamp_ns: i64, region: Option<BoxPx>) -> Result<Option<FramePart>> {
        let Some(index) = self.trial.frame_stamps_ns.iter().position(|&s| s == stamp_ns) else { return Ok(None) };
        let region = if self.frames.jpeg_quality.is_some() { None } else { region.map(|b| b.to_array()) };
        let shot = Shot {
            layout: &self.scene.layout,
            trial: self.trial,
            stamp_ns,
            region,
            noise_seed: frame_noise_seed(self.trial_seed, index),
        };
        let t0 = std::time::Instant::now();
        let mut f = self.egocam.render(self.world, &shot, &self.options)?;
        self.render_ms += t0.elapsed().as_secs_f64() * 1e3;
        let rgb = std::mem::take(&mut f.rgb);
        let image = match self.frames.jpeg_quality {
            Some(q) => {
                let t0 = std::time::Instant::now();
                let jpeg = record::jpeg_rgb(f.width_px, f.height_px, &rgb, q)?;
                self.render_ms += t0.elapsed().as_secs_f64() * 1e3;
                gazepick_core::io::log::rgb_from_compressed(&jpeg, "jpeg")?
            }
            None => RgbImage::new(f.width_px, f.height_px, rgb)?,
        };
        let origin_px = f.origin_px;
        self.rendered.push(RenderedIds { stamp_ns, frame: f });
        Ok(Some(FramePart { origin_px, image }))
    }
}

impl SceneFrames for SimFrames<'_> {
    fn camera(&self) -> &CameraModel {
        &self.egocam.camera
    }
    fn stamps_ns(&self) -> &[i64] {
        &self.stamps
    }
    fn frame(&mut self, stamp_ns: i64, region: Option<BoxPx>) -> gazepick_core::Result<Option<FramePart>> {
        match self.render(stamp_ns, region) {
            Ok(part) => Ok(part),
            Err(crate::Error::Core(e)) => Err(e),
            Err(crate::Error::Sim(e)) => {
                let message = format!("rendering the glasses frame at {stamp_ns} ns: {e}");
                self.error = Some(e);
                Err(gazepick_core::Error::Run { input: "simulated glasses".into(), message })
            }
            Err(e) => Err(gazepick_core::Error::Run { input: "simulated glasses".into(), message: e.to_string() }),
        }
    }
}

/// Distance from full-image point `p` to the nearest pixel of renderer id `id` in the frame's
/// region, px (`None` when the id is not in it).
pub fn nearest_pixel(f: &EgoFrame, id: u32, p: glam::DVec2) -> Option<f32> {
    let w = f.width_px as usize;
    f.ids
        .iter()
        .enumerate()
        .filter(|(_, &i)| i == id)
        .map(|(k, _)| {
            let u = (k % w) as f64 + f64::from(f.origin_px[0]);
            let v = (k / w) as f64 + f64::from(f.origin_px[1]);
            ((u - p.x).powi(2) + (v - p.y).powi(2)).sqrt() as f32
        })
        .reduce(f32::min)
}

/// The instance id of `objects` with a pixel nearest to `p` in `f`.
pub fn nearest_object(f: &EgoFrame, p: glam::DVec2, objects: &[u32]) -> Option<u32> {
    objects
        .iter()
        .filter_map(|&id| nearest_pixel(f, id, p).map(|d| (d, id)))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, id)| id)
}

/// The image-space error of an estimated camera pose `est` against the true one (both
/// `base_from_camera`): each point of `points_base` projected through both, the median distance
/// between the two pixels over the points the true pose puts inside the image, px. `None` when no
/// point is in view under both poses. It is what a pose has to get right for the gaze geometry: a
/// position error along the viewing ray costs little, a small turn costs a lot.
pub fn reprojection_px(
    est: &glam::DAffine3,
    truth: &glam::DAffine3,
    points_base: &[glam::DVec3],
    camera: &CameraModel,
) -> Option<f64> {
    let (est_inv, truth_inv) = (est.inverse(), truth.inverse());
    let d: Vec<f64> = points_base
        .iter()
        .filter_map(|&p| {
            let t = camera.project(truth_inv.transform_point3(p)).filter(|t| camera.contains(*t))?;
            let e = camera.project(est_inv.transform_point3(p))?;
            Some(t.distance(e))
        })
        .collect();
    super::report::median(d)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_nearest_object_to_the_gaze_skips_table_and_room() {
        // A 6 x 2 region at (10, 20): object 3 at its left end, the table (0xffff) next to the
        // gaze, object 5 at the right end.
        let ids = vec![3, 0xffff, 0xffff, 0xffff, 0, 5, 3, 0xffff, 0xffff, 0xffff, 0, 5];
        let f = EgoFrame { origin_px: [10, 20], width_px: 6, height_px: 2, ids, ..Default::default() };
        let objects = [3, 5];
        assert_eq!(nearest_object(&f, glam::DVec2::new(12.0, 20.0), &objects), Some(3));
        assert_eq!(nearest_object(&f, glam::DVec2::new(14.0, 21.0), &objects), Some(5));
        assert_eq!(nearest_object(&f, glam::DVec2::new(14.0, 21.0), &[7]), None);
        assert_eq!(nearest_pixel(&f, 5, glam::DVec2::new(13.0, 21.0)), Some(2.0));
    }

    #[test]
    fn the_image_space_error_is_zero_at_the_truth_and_grows_with_a_turn_more_than_a_slide() {
        use glam::{DAffine3, DVec3};
        let camera = CameraModel::pinhole(640, 480, 500.0, 500.0, 319.5, 239.5).expect("camera");
        // Looking along +x of `base` (optical z = base x, optical x = -base y, optical y = -base z).
        let truth = DAffine3::from_mat3_translation(
            glam::DMat3::from_cols(DVec3::NEG_Y, DVec3::NEG_Z, DVec3::X),
            DVec3::new(0.0, 0.0, 1.5),
        );
        let points = [DVec3::new(1.0, 0.0, 1.5), DVec3::new(1.2, 0.1, 1.4), DVec3::new(0.9, -0.2, 1.5)];
        assert_eq!(reprojection_px(&truth, &truth, &points, &camera), Some(0.0));
        // 5 cm along the viewing ray moves the points a few pixels; a 2 degree turn moves them
        // about 500 * tan(2 deg) = 17.5 px.
        let slide = DAffine3::from_translation(DVec3::new(0.05, 0.0, 0.0)) * truth;
        let turn = DAffine3::from_translation(truth.translation)
            * DAffine3::from_rotation_z(2f64.to_radians())
            * DAffine3::from_translation(-truth.translation)
            * truth;
        let (s, t) = (
            reprojection_px(&slide, &truth, &points, &camera).expect("slide"),
            reprojection_px(&turn, &truth, &points, &camera).expect("turn"),
        );
        assert!(s > 0.0 && s < 6.0, "slide {s}");
        assert!((t - 17.5).abs() < 1.5, "turn {t}");
        // Points the true pose does not see, or behind the camera, are not counted.
        assert_eq!(reprojection_px(&turn, &truth, &[DVec3::new(-1.0, 0.0, 1.5)], &camera), None);
    }
}
