//! The robot side's last step (paper §4.3): each fitted superquadric seen by the robot camera —
//! its 2D box, its silhouette, its distance to the camera and its visible mask — and the masked
//! crops cut from the robot RGB image with it.
//!
//! **Silhouettes are rasterised, not concave hulls.** Each superquadric's parametric surface
//! (Eq. 3, an `eta x omega` grid) is cut into triangles, projected through the camera model and
//! filled with a small z-buffer. That gives the exact silhouette of the (convex-ish) surface, holes
//! and all, with no concavity parameter to tune, plus a depth per pixel, so occlusion between two
//! objects is decided pixel by pixel instead of by one "closest point" distance per object (which
//! orders an object wrongly when it is closer at one end and farther at the other). The paper's
//! closest-point order is kept as [`DepthOrder::ClosestPoint`].
//!
//! **Masks.** [`MaskMode::Projection`] is the paper's: an object's pixels are its silhouette minus
//! the silhouettes of objects in front of it. [`MaskMode::DepthConsistent`] (the default, ours)
//! also asks the measured depth: a pixel whose point was clustered into an object belongs to that
//! object; an unclustered pixel with valid depth belongs to the object whose superquadric surface
//! its 3D point lies on (within a tolerance, above the table). So the mask follows the object's
//! real outline where the superquadric is a little too large or too small, drops the table
//! showing around a box's rounded corners and drops unmodelled occluders (a hand, an object that
//! was not clustered). Pixels with no depth fall back to the projection rule.
//!
//! Frames: superquadrics in the *input* frame of the estimate (usually `base`); the camera pose is
//! `camera_from_input` (optical frame, x right, y down, z forward). Boxes are pixel rectangles
//! `[u0, u1) x [v0, v1)`.

use glam::{DAffine3, DVec2, DVec3};
use serde::Serialize;

use crate::base::camera::CameraModel;
use crate::base::cloud::PointCloud;
use crate::base::image::{BoxPx, RgbImage};
use crate::robot::estimate::SceneEstimate;
use crate::robot::superquadric::Superquadric;
use crate::{Error, Result};

/// How masks decide which pixels belong to an object.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MaskMode {
    /// The paper's: the silhouette minus the silhouettes in front of it.
    Projection,
    /// Ours: where depth is valid, the pixels whose 3D point lies on the object's superquadric;
    /// elsewhere the projection rule.
    DepthConsistent,
}

/// How occlusion between two silhouettes is ordered.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum DepthOrder {
    /// Per pixel, by the rasterised surface depth (ours).
    PerPixel,
    /// Per object, by the distance of its closest surface point to the camera (the paper's).
    ClosestPoint,
}

/// Options of [`object_masks`].
#[derive(Debug, Clone, Copy)]
pub struct MaskOptions {
    /// Which pixels belong to an object.
    pub mode: MaskMode,
    /// Occlusion order between silhouettes.
    pub order: DepthOrder,
    /// Rows of the surface grid (latitude `eta`), >= 4.
    pub eta_steps: usize,
    /// Columns of the surface grid (longitude `omega`), >= 8.
    pub omega_steps: usize,
    /// [`MaskMode::DepthConsistent`]: a measured point belongs to a superquadric when its radial
    /// distance to the surface is at most this, m (depth noise plus fit error).
    pub surface_tolerance_m: f64,
    /// [`MaskMode::DepthConsistent`]: a measured point lower than this above the table is table, m.
    pub table_clearance_m: f64,
    /// Margin added around the superquadric's box for the crop, px (clamped to the image).
    pub margin_px: u32,
}

impl Default for MaskOptions {
    fn default() -> Self {
        Self {
            mode: MaskMode::DepthConsistent,
            order: DepthOrder::PerPixel,
            eta_steps: 24,
            omega_steps: 48,
            surface_tolerance_m: 0.012,
            table_clearance_m: 0.008,
            margin_px: 4,
        }
    }
}

impl MaskOptions {
    /// The paper's masks: projection with the closest-point order.
    pub fn paper() -> Self {
        Self { mode: MaskMode::Projection, order: DepthOrder::ClosestPoint, ..Self::default() }
    }
}

/// One object as the robot camera sees it.
#[derive(Debug, Clone, Serialize)]
pub struct ObjectMask {
    /// The object's id in the estimate.
    pub id: usize,
    /// Box of the projected superquadric (the paper's `(u_min, v_min, u_max, v_max)`), clamped to
    /// the image; empty when the superquadric projects outside it.
    pub box_px: BoxPx,
    /// The crop box: `box_px` plus the margin, clamped to the image.
    pub crop_box_px: BoxPx,
    /// Distance from the camera centre to the closest surface point, m.
    pub closest_m: f64,
    /// Pixels of the silhouette (occluded ones included).
    pub silhouette_px: u32,
    /// Pixels of the visible mask.
    pub visible_px: u32,
    /// The visible mask over `crop_box_px`, row-major (`crop_box_px.width()` per row).
    #[serde(skip)]
    pub mask: Vec<bool>,
}

impl ObjectMask {
    /// Whether image pixel `(u, v)` is in the visible mask.
    pub fn at(&self, u: u32, v: u32) -> bool {
        let b = self.crop_box_px;
        if !b.contains(u, v) {
            return false;
        }
        let i = (v - b.v0) as usize * b.width() as usize + (u - b.u0) as usize;
        self.mask.get(i).copied().unwrap_or(false)
    }
}

/// A rasterised superquadric: per pixel of its box, the nearest surface depth (camera z, m;
/// infinite where the silhouette does not cover the pixel).
struct Layer {
    box_px: BoxPx,
    near: Vec<f32>,
    closest_m: f64,
}

impl Layer {
    fn near_at(&self, u: u32, v: u32) -> f32 {
        if !self.box_px.contains(u, v) {
            return f32::INFINITY;
        }
        let i = (v - self.box_px.v0) as usize * self.box_px.width() as usize + (u - self.box_px.u0) as usize;
        self.near.get(i).copied().unwrap_or(f32::INFINITY)
    }
}

fn rasterise(sq: &Superquadric, camera: &CameraModel, camera_from_input: &DAffine3, opts: &MaskOptions) -> Layer {
    let (ne, no) = (opts.eta_steps.max(4), opts.omega_steps.max(8));
    let grid = sq.sample_parametric(ne + 1, no);
    let cam: Vec<DVec3> = grid.iter().map(|p| camera_from_input.transform_point3(*p)).collect();
    let px: Vec<Option<DVec2>> = cam.iter().map(|p| camera.project(*p)).collect();
    let closest_m = cam.iter().map(|p| p.length()).fold(f64::INFINITY, f64::min);
    let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
    for p in px.iter().flatten() {
        lo = lo.min(*p);
        hi = hi.max(*p);
    }
    let empty = Layer { box_px: BoxPx { u0: 0, v0: 0, u1: 0, v1: 0 }, near: Vec::new(), closest_m };
    if !(lo.is_finite() && hi.is_finite()) {
        return empty;
    }
    // Pixel centres at integers: the box holds the pixels whose centre the projection can reach.
    let (w, h) = (f64::from(camera.width_px), f64::from(camera.height_px));
    let clampu = |x: f64, max: f64| x.clamp(0.0, max) as u32;
    let box_px = BoxPx {
        u0: clampu(lo.x.ceil(), w),
        v0: clampu(lo.y.ceil(), h),
        u1: clampu(hi.x.floor() + 1.0, w),
        v1: clampu(hi.y.floor() + 1.0, h),
    };
    if box_px.area() == 0 {
        return Layer { box_px, ..empty };
    }
    let mut near = vec![f32::INFINITY; box_px.area() as usize];
    let idx = |i: usize, j: usize| i * no + (j % no);
    for i in 0..ne {
        for j in 0..no {
            let quad = [idx(i, j), idx(i, j + 1), idx(i + 1, j + 1), idx(i + 1, j)];
            for tri in [[quad[0], quad[1], quad[2]], [quad[0], quad[2], quad[3]]] {
                let (Some(a), Some(b), Some(c)) = (px[tri[0]], px[tri[1]], px[tri[2]]) else { continue };
                let iz = [1.0 / cam[tri[0]].z, 1.0 / cam[tri[1]].z, 1.0 / cam[tri[2]].z];
                fill_triangle([a, b, c], iz, &box_px, |k, z| {
                    if let Some(n) = near.get_mut(k) {
                        *n = n.min(z);
                    }
                });
            }
        }
    }
    Layer { box_px, near, closest_m }
}

/// Fill the pixel centres inside triangle `p` (pixels) that lie in `b`, calling `put(index in b,
/// depth)` with the depth interpolated as `1/z` (perspective-correct). Degenerate triangles fill
/// nothing.
fn fill_triangle(p: [DVec2; 3], inv_z: [f64; 3], b: &BoxPx, mut put: impl FnMut(usize, f32)) {
    let area = (p[1] - p[0]).perp_dot(p[2] - p[0]);
    if area.abs() < 1e-12 || !area.is_finite() {
        return;
    }
    let lo = p[0].min(p[1]).min(p[2]);
    let hi = p[0].max(p[1]).max(p[2]);
    let u0 = lo.x.ceil().max(f64::from(b.u0)) as i64;
    let v0 = lo.y.ceil().max(f64::from(b.v0)) as i64;
    let u1 = (hi.x.floor() as i64).min(i64::from(b.u1) - 1);
    let v1 = (hi.y.floor() as i64).min(i64::from(b.v1) - 1);
    // Edge functions with a small tolerance, so pixel centres on a shared edge are filled by both
    // triangles (a crack-free silhouette; depth takes the minimum anyway).
    let eps = 1e-9 * area.abs().max(1.0);
    let bw = i64::from(b.width());
    for v in v0..=v1 {
        for u in u0..=u1 {
            let q = DVec2::new(u as f64, v as f64);
            let w0 = (p[2] - p[1]).perp_dot(q - p[1]) / area;
            let w1 = (p[0] - p[2]).perp_dot(q - p[2]) / area;
            let w2 = 1.0 - w0 - w1;
            if w0 < -eps || w1 < -eps || w2 < -eps {
                continue;
            }
            let iz = w0 * inv_z[0] + w1 * inv_z[1] + w2 * inv_z[2];
            if iz > 0.0 {
                let k = (v - i64::from(b.v0)) * bw + (u - i64::from(b.u0));
                put(k as usize, (1.0 / iz) as f32);
            }
        }
    }
}

/// The measured depth behind the masks of [`MaskMode::DepthConsistent`].
#[derive(Debug, Clone, Copy)]
pub struct DepthEvidence<'a> {
    /// The organized cloud the estimate came from (camera size, input frame).
    pub cloud: &'a PointCloud,
    /// The estimate's `plane_from_input` (heights above the table).
    pub plane_from_input: &'a DAffine3,
    /// Per pixel, `k + 1` when the point was clustered into `objects[k]`, else 0; `None` when
    /// unknown.
    pub labels: Option<&'a [u32]>,
}

/// Distinct colours for drawing objects (Sasha Trubetskoy's list), one per object in turn; the
/// previews, the browser demo and its page (`www/app.js`) use the same.
pub const PALETTE: [[u8; 3]; 8] = [
    [230, 25, 75],
    [60, 180, 75],
    [255, 225, 25],
    [0, 130, 200],
    [245, 130, 48],
    [145, 30, 180],
    [70, 240, 240],
    [240, 50, 230],
];

/// Project every superquadric of `objects` (input frame) into `camera` and build its visible mask.
///
/// `depth`, for [`MaskMode::DepthConsistent`], is the measured evidence; without it the projection
/// rule is used everywhere. An object projecting outside the image gets an empty box and mask.
/// Errors when the cloud or labels do not match the camera size or an option is out of range.
pub fn object_masks(
    objects: &[(usize, Superquadric)],
    camera: &CameraModel,
    camera_from_input: &DAffine3,
    depth: Option<DepthEvidence<'_>>,
    opts: &MaskOptions,
) -> Result<Vec<ObjectMask>> {
    if !(opts.surface_tolerance_m.is_finite() && opts.surface_tolerance_m > 0.0) {
        return Err(Error::BadOption {
            name: "surface_tolerance_m",
            value: opts.surface_tolerance_m.to_string(),
            message: "must be > 0",
        });
    }
    if let Some(d) = depth {
        let n = camera.width_px as usize * camera.height_px as usize;
        if d.cloud.width != camera.width_px || d.cloud.height != camera.height_px || d.cloud.points.len() != n {
            return Err(Error::SizeMismatch {
                image_width: d.cloud.width,
                image_height: d.cloud.height,
                camera_width: camera.width_px,
                camera_height: camera.height_px,
            });
        }
        if let Some(l) = d.labels.filter(|l| l.len() != n) {
            return Err(Error::ImageData {
                what: "cluster labels",
                width: camera.width_px,
                height: camera.height_px,
                expected: n,
                got: l.len(),
            });
        }
    }
    let layers: Vec<Layer> = objects.iter().map(|(_, sq)| rasterise(sq, camera, camera_from_input, opts)).collect();
    let depth = depth.filter(|_| opts.mode == MaskMode::DepthConsistent);
    let (w, h) = (camera.width_px, camera.height_px);
    let mut out = Vec::with_capacity(objects.len());
    for (k, ((id, sq), layer)) in objects.iter().zip(&layers).enumerate() {
        let crop_box_px = layer.box_px.grown(opts.margin_px, w, h);
        if layer.box_px.area() == 0 {
            out.push(ObjectMask {
                id: *id,
                box_px: layer.box_px,
                crop_box_px: BoxPx { u0: 0, v0: 0, u1: 0, v1: 0 },
                closest_m: layer.closest_m,
                silhouette_px: 0,
                visible_px: 0,
                mask: Vec::new(),
            });
            continue;
        }
        let mut mask = Vec::with_capacity(crop_box_px.area() as usize);
        let (mut silhouette_px, mut visible_px) = (0u32, 0u32);
        for v in crop_box_px.v0..crop_box_px.v1 {
            for u in crop_box_px.u0..crop_box_px.u1 {
                let z = layer.near_at(u, v);
                let covered = z.is_finite();
                silhouette_px += u32::from(covered);
                let in_front = |j: usize, other: &Layer| {
                    j != k
                        && match opts.order {
                            DepthOrder::PerPixel => other.near_at(u, v) < z,
                            DepthOrder::ClosestPoint => {
                                other.near_at(u, v).is_finite() && other.closest_m < layer.closest_m
                            }
                        }
                };
                let projected = covered && !layers.iter().enumerate().any(|(j, o)| in_front(j, o));
                let i = v as usize * w as usize + u as usize;
                let point = depth.and_then(|d| {
                    let p = d.cloud.points.get(i)?;
                    p.is_finite().then(|| (p.as_dvec3(), d))
                });
                let keep = match point {
                    None => projected,
                    Some((p, d)) => match d.labels.and_then(|l| l.get(i)).copied().unwrap_or(0) {
                        // Clustered: the cluster decides.
                        l if l > 0 => l as usize == k + 1,
                        // Table points (most of a box's unclustered pixels) first: they are cheap.
                        _ if d.plane_from_input.transform_point3(p).z <= opts.table_clearance_m => false,
                        _ => {
                            let r = sq.radial_distance(p).abs();
                            r <= opts.surface_tolerance_m
                                // Touching objects: the point goes to the surface it is closest to.
                                && !objects
                                    .iter()
                                    .enumerate()
                                    .any(|(j, (_, o))| j != k && o.radial_distance(p).abs() < r)
                        }
                    },
                };
                visible_px += u32::from(keep);
                mask.push(keep);
            }
        }
        out.push(ObjectMask {
            id: *id,
            box_px: layer.box_px,
            crop_box_px,
            closest_m: layer.closest_m,
            silhouette_px,
            visible_px,
            mask,
        });
    }
    Ok(out)
}

/// The measured depth seen from the colour camera: every valid point of the estimate's cloud
/// projected into `camera` (nearest wins where several land on one pixel), with its cluster label.
/// For depth registered to colour this is the cloud itself, pixel for pixel; for unregistered
/// depth (another camera, another resolution) it is how the colour camera sees the points, with
/// holes where no point lands.
#[derive(Debug, Clone)]
pub struct DepthInCamera {
    /// Organized like the camera's image, input frame; NaN where no point landed.
    pub cloud: PointCloud,
    /// Per pixel, `k + 1` for points of `estimate.objects[k]`, else 0.
    pub labels: Vec<u32>,
}

fn input_labels(estimate: &SceneEstimate, n: usize) -> Vec<u32> {
    let mut labels = vec![0u32; n];
    for (k, o) in estimate.objects.iter().enumerate() {
        for &i in &o.indices {
            if let Some(x) = labels.get_mut(i as usize) {
                *x = k as u32 + 1;
            }
        }
    }
    labels
}

/// [`DepthInCamera`] for depth registered to colour (the organized cloud came from this very
/// camera, pixel for pixel): the cloud as is, with its labels. Errors when the cloud is not
/// organized at the camera's size.
pub fn depth_in_same_camera(
    estimate: &SceneEstimate,
    cloud: &PointCloud,
    camera: &CameraModel,
) -> Result<DepthInCamera> {
    let n = camera.width_px as usize * camera.height_px as usize;
    if cloud.width != camera.width_px || cloud.height != camera.height_px || cloud.points.len() != n {
        return Err(Error::SizeMismatch {
            image_width: cloud.width,
            image_height: cloud.height,
            camera_width: camera.width_px,
            camera_height: camera.height_px,
        });
    }
    Ok(DepthInCamera { cloud: cloud.clone(), labels: input_labels(estimate, n) })
}

/// Project the estimate's cloud (input frame) into `camera` ([`DepthInCamera`]).
pub fn depth_in_camera(
    estimate: &SceneEstimate,
    cloud: &PointCloud,
    camera: &CameraModel,
    camera_from_input: &DAffine3,
) -> DepthInCamera {
    let input_label = input_labels(estimate, cloud.points.len());
    let (w, h) = (camera.width_px as usize, camera.height_px as usize);
    let mut points = vec![glam::Vec3::NAN; w * h];
    let mut labels = vec![0u32; w * h];
    let mut depth = vec![f64::INFINITY; w * h];
    for (i, p) in cloud.points.iter().enumerate() {
        if !p.is_finite() {
            continue;
        }
        let q = camera_from_input.transform_point3(p.as_dvec3());
        let Some(px) = camera.project(q) else { continue };
        let (u, v) = (px.x.round(), px.y.round());
        if !(u >= 0.0 && v >= 0.0 && u < w as f64 && v < h as f64) {
            continue;
        }
        let j = v as usize * w + u as usize;
        if q.z < depth[j] {
            depth[j] = q.z;
            points[j] = *p;
            labels[j] = input_label.get(i).copied().unwrap_or(0);
        }
    }
    let sensor_origin = camera_from_input.inverse().translation.as_vec3();
    DepthInCamera {
        cloud: PointCloud { points, colors: None, width: camera.width_px, height: camera.height_px, sensor_origin },
        labels,
    }
}

/// [`object_masks`] for every object of an estimate; `depth` from [`depth_in_camera`] for the
/// same camera (or `None` for projection-only masks).
pub fn estimate_masks(
    estimate: &SceneEstimate,
    camera: &CameraModel,
    camera_from_input: &DAffine3,
    depth: Option<&DepthInCamera>,
    opts: &MaskOptions,
) -> Result<Vec<ObjectMask>> {
    let objects: Vec<(usize, Superquadric)> = estimate.objects.iter().map(|o| (o.id, o.superquadric)).collect();
    let depth = depth.map(|d| DepthEvidence {
        cloud: &d.cloud,
        plane_from_input: &estimate.plane_from_input,
        labels: Some(&d.labels),
    });
    object_masks(&objects, camera, camera_from_input, depth, opts)
}

/// An object's crops from the robot RGB image.
#[derive(Debug, Clone)]
pub struct RobotCrop {
    /// The object's id.
    pub id: usize,
    /// Where the crop was cut, px.
    pub crop_box_px: BoxPx,
    /// The crop as is (the paper's "direct crop").
    pub plain: RgbImage,
    /// The crop with every pixel outside the visible mask black.
    pub masked: RgbImage,
    /// The visible mask over the crop, row-major.
    pub mask: Vec<bool>,
}

/// Cut each object's crops from `rgb` (the robot image the masks were built for). Objects with an
/// empty crop box or no visible pixel are left out. Errors when `rgb` is not the camera's size.
pub fn robot_crops(rgb: &RgbImage, camera: &CameraModel, masks: &[ObjectMask]) -> Result<Vec<RobotCrop>> {
    if rgb.width_px != camera.width_px || rgb.height_px != camera.height_px {
        return Err(Error::SizeMismatch {
            image_width: rgb.width_px,
            image_height: rgb.height_px,
            camera_width: camera.width_px,
            camera_height: camera.height_px,
        });
    }
    Ok(masks
        .iter()
        .filter(|m| m.crop_box_px.area() > 0 && m.visible_px > 0)
        .map(|m| RobotCrop {
            id: m.id,
            crop_box_px: m.crop_box_px,
            plain: rgb.cut(m.crop_box_px, |_, _| true),
            masked: rgb.cut(m.crop_box_px, |u, v| m.at(u, v)),
            mask: m.mask.clone(),
        })
        .collect())
}

/// The outline of a superquadric in an image: the convex hull of its projected surface samples
/// (`camera_from_frame` maps the superquadric's frame into `camera`), px, counter-clockwise.
/// Exact for convex shapes (exponents <= 2, every object the fits produce) up to the sampling
/// (`n` x `2n` parametric samples); empty when no sample lies in front of the camera.
pub fn silhouette_outline(
    sq: &Superquadric,
    camera: &CameraModel,
    camera_from_frame: &DAffine3,
    n: usize,
) -> Vec<DVec2> {
    let pts: Vec<DVec2> = sq
        .sample_parametric(n.max(3), 2 * n.max(3))
        .into_iter()
        .filter_map(|p| camera.project(camera_from_frame.transform_point3(p)))
        .collect();
    crate::robot::hull::convex_hull(&pts)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DQuat;

    fn camera() -> CameraModel {
        CameraModel::pinhole(640, 480, 540.0, 540.0, 319.5, 239.5).expect("camera")
    }

    /// A 5 cm sphere 1 m in front of the camera.
    fn sphere_at_1m() -> Superquadric {
        Superquadric {
            size_m: [0.05; 3],
            shape: [1.0, 1.0],
            center_m: DVec3::new(0.0, 0.0, 1.0),
            rotation: DQuat::IDENTITY,
        }
    }

    #[test]
    fn a_sphere_outlines_as_a_circle_of_the_silhouette_radius() {
        let outline = silhouette_outline(&sphere_at_1m(), &camera(), &DAffine3::IDENTITY, 24);
        let r_px = 540.0 * 0.05 / (1.0f64 - 0.0025).sqrt();
        assert!(outline.len() > 12, "{} vertices", outline.len());
        let c = DVec2::new(319.5, 239.5);
        for p in &outline {
            let r = p.distance(c);
            assert!(r <= r_px + 0.5 && r >= r_px * 0.97, "vertex at radius {r}, silhouette {r_px}");
        }
        let behind = Superquadric::upright([0.05; 3], [1.0, 1.0], DVec3::new(0.0, 0.0, -1.0), 0.0);
        assert!(silhouette_outline(&behind, &camera(), &DAffine3::IDENTITY, 24).is_empty());
    }

    #[test]
    fn sphere_silhouette_is_a_disc_of_the_right_radius() {
        let sq = sphere_at_1m();
        let m = object_masks(&[(0, sq)], &camera(), &DAffine3::IDENTITY, None, &MaskOptions::default()).expect("masks");
        // A sphere of radius r at distance d projects to a disc of radius f r / sqrt(d² - r²).
        let r_px = 540.0 * 0.05 / (1.0f64 - 0.0025).sqrt();
        let area = std::f64::consts::PI * r_px * r_px;
        let got = f64::from(m[0].silhouette_px);
        assert!((got - area).abs() / area < 0.03, "silhouette {got} px, disc {area:.0} px");
        assert_eq!(m[0].visible_px, m[0].silhouette_px);
        assert!((m[0].closest_m - 0.95).abs() < 1e-3, "closest {}", m[0].closest_m);
        let b = m[0].box_px;
        assert!((f64::from(b.width()) - 2.0 * r_px).abs() <= 2.0, "box {b:?}");
    }

    #[test]
    fn nearer_object_blacks_out_the_farther_one() {
        let near = Superquadric {
            size_m: [0.03; 3],
            shape: [1.0, 1.0],
            center_m: DVec3::new(0.0, 0.0, 0.8),
            rotation: DQuat::IDENTITY,
        };
        let far = Superquadric {
            size_m: [0.1, 0.1, 0.1],
            shape: [0.2, 0.2],
            center_m: DVec3::new(0.0, 0.0, 1.2),
            rotation: DQuat::IDENTITY,
        };
        for opts in [MaskOptions::default(), MaskOptions::paper()] {
            let m = object_masks(&[(0, near), (1, far)], &camera(), &DAffine3::IDENTITY, None, &opts).expect("masks");
            assert_eq!(m[0].visible_px, m[0].silhouette_px);
            assert!(!m[1].at(319, 239) && m[0].at(319, 239));
            assert_eq!(m[1].visible_px + m[0].visible_px, m[1].silhouette_px, "{:?}", opts.order);
        }
    }

    #[test]
    fn behind_the_camera_and_outside_the_image_give_empty_masks() {
        let behind = Superquadric::upright([0.05; 3], [1.0, 1.0], DVec3::new(0.0, 0.0, -1.0), 0.0);
        let aside = Superquadric::upright([0.05; 3], [1.0, 1.0], DVec3::new(5.0, 0.0, 1.0), 0.0);
        let m = object_masks(&[(3, behind), (4, aside)], &camera(), &DAffine3::IDENTITY, None, &MaskOptions::default())
            .expect("masks");
        assert!(m.iter().all(|m| m.visible_px == 0 && m.box_px.area() == 0));
        let rgb = RgbImage::new(640, 480, vec![7; 640 * 480 * 3]).expect("rgb");
        assert!(robot_crops(&rgb, &camera(), &m).expect("crops").is_empty());
    }

    #[test]
    fn crops_black_out_everything_outside_the_mask() {
        let sq = sphere_at_1m();
        let m = object_masks(&[(0, sq)], &camera(), &DAffine3::IDENTITY, None, &MaskOptions::default()).expect("masks");
        let rgb = RgbImage::new(640, 480, vec![200; 640 * 480 * 3]).expect("rgb");
        let c = &robot_crops(&rgb, &camera(), &m).expect("crops")[0];
        assert_eq!(c.masked.width_px, m[0].crop_box_px.width());
        let lit = c.masked.data.chunks(3).filter(|p| p[0] == 200).count();
        assert_eq!(lit as u32, m[0].visible_px);
        // Corners of the crop are outside the disc.
        assert_eq!(&c.masked.data[0..3], &[0, 0, 0]);
        assert!(c.plain.data.iter().all(|&x| x == 200));
        let wrong = RgbImage::new(320, 240, vec![0; 320 * 240 * 3]).expect("rgb");
        assert!(matches!(robot_crops(&wrong, &camera(), &m), Err(Error::SizeMismatch { .. })));
    }
}
