//! One scene end to end: layout (with retries), renders, visibility constraints, sensor models,
//! ground truth.

use std::collections::BTreeMap;

use gazepick_core::{base::rng::SplitMix64, robot::superquadric::Superquadric};
use glam::{DAffine3, DQuat, DVec3, Mat4, Quat, Vec3};
use serde::Serialize;

use crate::appearance::{paint_texture, TEX_H, TEX_W};
use crate::catalog::Catalog;
use crate::error::{Error, Result};
use crate::layout::{self, Layout, ObjectAssets, Reject};
use crate::render::{DrawItem, Frame, Material, MeshRef, Outputs, Renderer, View, ID_ROOM, ID_TABLE};
use crate::sensor::{depth_image_mm, rgb_sensor, shift_rgb, DepthModel, Surfaces};
use crate::spec::{SceneSpec, TableTexture};

/// A layout that met every constraint, with its full render and each object's visibility.
struct Accepted {
    layout: Layout,
    frame: Frame,
    objects: Vec<Seen>,
}

/// How much of one object the camera sees: pixels and boxes in the full render and alone.
struct Seen {
    seen_px: u32,
    alone_px: u32,
    seen_box: Option<BoxPx>,
    alone_box: Option<BoxPx>,
}

/// The catalog, its meshes and colliders, and a renderer with them uploaded.
#[derive(Debug)]
pub struct World {
    /// The catalog.
    pub catalog: Catalog,
    /// Per-object meshes and colliders.
    pub assets: Vec<ObjectAssets>,
    /// The renderer.
    pub renderer: Renderer,
}

/// A 2D box in pixels: `[x0, y0, x1, y1]`, `x1`/`y1` exclusive.
pub type BoxPx = [u32; 4];

/// Ground truth of one object.
#[derive(Debug, Clone, Serialize)]
pub struct ObjectTruth {
    /// Instance id in the id image.
    pub id: u32,
    /// Catalog name.
    pub name: String,
    /// Look-alike family.
    pub family: Option<String>,
    /// Ground-truth superquadric in the robot `base` frame.
    pub superquadric: Superquadric,
    /// The same in the camera optical frame.
    pub superquadric_in_camera: Superquadric,
    /// Yaw about `base` z, radians.
    pub yaw_rad: f64,
    /// Visible pixels / pixels of the object rendered alone.
    pub visible_fraction: f64,
    /// Visible pixels.
    pub visible_px: u32,
    /// Pixels of the object rendered alone.
    pub unoccluded_px: u32,
    /// Box of the visible pixels.
    pub bbox_px: Option<BoxPx>,
    /// Box of the object rendered alone.
    pub unoccluded_bbox_px: Option<BoxPx>,
    /// Instance id of the object this one stands on; `None`: on the table.
    pub supported_by: Option<u32>,
}

/// A rigid transform, `parent_from_child`: translation (m) and quaternion `[x, y, z, w]`.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct TransformTruth {
    /// Parent frame.
    pub parent: &'static str,
    /// Child frame.
    pub child: &'static str,
    /// Translation, m.
    pub translation_m: [f64; 3],
    /// Rotation `[x, y, z, w]`.
    pub rotation_xyzw: [f64; 4],
}

impl TransformTruth {
    /// From an affine transform.
    pub fn new(parent: &'static str, child: &'static str, t: &DAffine3) -> Self {
        let q = DQuat::from_mat3(&t.matrix3).normalize();
        Self { parent, child, translation_m: t.translation.to_array(), rotation_xyzw: q.to_array() }
    }
}

/// Ground truth of a scene (the JSON of the log's `/gazepick/ground_truth` topic).
#[derive(Debug, Clone, Serialize)]
pub struct SceneTruth {
    /// Spec name.
    pub spec: String,
    /// Scene seed.
    pub seed: u64,
    /// Layout attempts it took.
    pub attempts: u32,
    /// Rejected attempts by reason.
    pub rejections: BTreeMap<String, u32>,
    /// Image size and pinhole intrinsics `[fx, fy, cx, cy]`.
    pub size_px: [u32; 2],
    /// `[fx, fy, cx, cy]`.
    pub intrinsics: [f64; 4],
    /// `base_from_camera` (optical frame).
    pub base_from_camera: TransformTruth,
    /// The table, light and exposure.
    pub layout: Layout,
    /// Objects, by id (object `k` has id `k + 1`).
    pub objects: Vec<ObjectTruth>,
    /// Determinism fingerprint of the settled poses, hex.
    pub pose_hash: String,
    /// FNV-1a of the id image, hex.
    pub id_hash: String,
}

/// A generated scene: the clean renders, the sensor images, the ground truth.
#[derive(Debug, Clone)]
pub struct Scene {
    /// The layout.
    pub layout: Layout,
    /// Noise-free render (RGB, depth, incidence, ids).
    pub frame: Frame,
    /// Sensor RGB8.
    pub rgb: Vec<u8>,
    /// Sensor depth, `16UC1` mm, 0 invalid.
    pub depth_mm: Vec<u16>,
    /// Ground truth.
    pub truth: SceneTruth,
}

impl Scene {
    /// The robot's depth as a point cloud in `base` (the scene's true camera pose).
    pub fn cloud(&self) -> Result<gazepick_core::base::cloud::PointCloud> {
        depth_cloud(&self.frame, &self.depth_mm, &self.layout.camera, &self.layout.base_from_camera)
    }
}

/// A rendered frame's sensor depth (`depth_mm`, the frame's size) as a point cloud in `base`,
/// through the camera at `base_from_camera`.
pub(crate) fn depth_cloud(
    frame: &Frame,
    depth_mm: &[u16],
    camera: &gazepick_core::base::camera::CameraModel,
    base_from_camera: &DAffine3,
) -> Result<gazepick_core::base::cloud::PointCloud> {
    use gazepick_core::base::cloud::{cloud_from_depth, DepthData, DepthImage};
    let depth = DepthImage::new(frame.width_px, frame.height_px, DepthData::Millimetres(depth_mm.to_vec()))?;
    Ok(cloud_from_depth(&depth, camera, base_from_camera)?)
}

/// FNV-1a of `u32` values (little-endian bytes).
pub fn hash_u32s(values: &[u32]) -> u64 {
    layout::fnv1a(values.iter().flat_map(|v| v.to_le_bytes()))
}

fn bbox(ids: &[u32], width: u32, id: u32) -> (u32, Option<BoxPx>) {
    let mut n = 0u32;
    let mut b = [u32::MAX, u32::MAX, 0, 0];
    for (i, &v) in ids.iter().enumerate() {
        if v == id {
            let (x, y) = ((i as u32) % width, (i as u32) / width);
            n += 1;
            b = [b[0].min(x), b[1].min(y), b[2].max(x + 1), b[3].max(y + 1)];
        }
    }
    (n, (n > 0).then_some(b))
}

pub use crate::layout::scene_seed;

impl World {
    /// Build the assets and a renderer for `catalog`.
    #[cfg(feature = "render")]
    pub fn new(catalog: Catalog) -> Result<Self> {
        pollster::block_on(Self::new_async(catalog))
    }

    /// [`World::new`] without blocking (the browser build).
    pub async fn new_async(catalog: Catalog) -> Result<Self> {
        let assets = layout::build_assets(&catalog);
        let mut renderer = Renderer::new_async().await?;
        renderer.upload_meshes(&assets.iter().map(|a| &a.mesh).collect::<Vec<_>>());
        let textures: Vec<Vec<u8>> = catalog.objects.iter().map(|o| paint_texture(&o.appearance)).collect();
        renderer.upload_labels(TEX_W, TEX_H, &textures)?;
        Ok(Self { catalog, assets, renderer })
    }

    /// The draw list of a layout: table, legs, floor, walls, then the objects (id `k + 1`);
    /// `only` draws just that object (for its unoccluded silhouette).
    pub fn draw_items(&self, layout: &Layout, only: Option<usize>) -> Vec<DrawItem> {
        let mut items = Vec::new();
        let boxed = |center: Vec3, half: Vec3| Mat4::from_scale_rotation_translation(half, Quat::IDENTITY, center);
        if only.is_none() {
            let t = &layout.table;
            let (c, hf) = (t.center_m.as_vec2(), t.half_m.as_vec2());
            let h = t.height_m as f32;
            items.push(DrawItem {
                mesh: MeshRef::UnitBox,
                base_from_object: boxed(c.extend(h - 0.015), hf.extend(0.015)),
                size_m: Vec3::ONE,
                id: ID_TABLE,
                material: Material::Table,
            });
            for (sx, sy) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                let leg = c + (hf - 0.05) * glam::Vec2::new(sx, sy);
                items.push(DrawItem {
                    mesh: MeshRef::UnitBox,
                    base_from_object: boxed(leg.extend(0.5 * (h - 0.03)), Vec3::new(0.02, 0.02, 0.5 * (h - 0.03))),
                    size_m: Vec3::ONE,
                    id: ID_TABLE,
                    material: Material::Flat([0.25, 0.2, 0.18]),
                });
            }
            let room = [
                (Vec3::new(1.5, 0.0, -0.01), Vec3::new(4.0, 4.0, 0.01), [0.55, 0.55, 0.52]),
                (Vec3::new(c.x + hf.x + 1.2, 0.0, 1.4), Vec3::new(0.01, 4.0, 1.4), [0.82, 0.8, 0.74]),
                (Vec3::new(1.5, 2.6, 1.4), Vec3::new(4.0, 0.01, 1.4), [0.75, 0.78, 0.8]),
                (Vec3::new(1.5, -2.6, 1.4), Vec3::new(4.0, 0.01, 1.4), [0.75, 0.78, 0.8]),
            ];
            for (center, half, color) in room {
                items.push(DrawItem {
                    mesh: MeshRef::UnitBox,
                    base_from_object: boxed(center, half),
                    size_m: Vec3::ONE,
                    id: ID_ROOM,
                    material: Material::Flat(color),
                });
            }
        }
        for (k, p) in layout.objects.iter().enumerate() {
            if only.is_some_and(|o| o != k) {
                continue;
            }
            let Some(def) = self.catalog.objects.get(p.catalog_index) else { continue };
            let a = &def.appearance;
            items.push(DrawItem {
                mesh: MeshRef::Object(p.catalog_index),
                base_from_object: Mat4::from_rotation_translation(p.rotation.as_quat(), p.position_m.as_vec3()),
                size_m: Vec3::new(def.size_m[0] as f32, def.size_m[1] as f32, def.size_m[2] as f32),
                id: k as u32 + 1,
                material: Material::Label {
                    layer: p.catalog_index as u32,
                    lid: a.lid.unwrap_or(a.base).to_f32(),
                    bottom: a.bottom.unwrap_or(a.base).to_f32(),
                    gloss: a.gloss as f32,
                },
            });
        }
        items
    }

    /// The render view of a layout.
    pub fn view(layout: &Layout) -> View {
        View {
            camera: layout.camera,
            base_from_camera: layout.base_from_camera,
            light_dir: layout.light.direction.as_vec3(),
            light_intensity: layout.light.intensity as f32,
            ambient: layout.light.ambient as f32,
            table_texture: match layout.table.texture {
                TableTexture::Wood => 0,
                TableTexture::Cloth => 1,
                TableTexture::Plain => 2,
            },
            table_color: layout.table.color.to_f32(),
        }
    }

    /// Generate the scene with seed `seed` from `spec` (`pool`: catalog indices, from
    /// [`SceneSpec::pool_indices`]). Retries layouts until every constraint holds, at most
    /// `spec.max_attempts` times, then fails with the rejection counts.
    #[cfg(feature = "render")]
    pub fn generate(&mut self, spec: &SceneSpec, pool: &[usize], seed: u64) -> Result<Scene> {
        pollster::block_on(self.generate_async(spec, pool, seed))
    }

    /// [`World::generate`] without blocking (the browser build): the same scene.
    pub async fn generate_async(&mut self, spec: &SceneSpec, pool: &[usize], seed: u64) -> Result<Scene> {
        let mut rng = SplitMix64::new(seed);
        let mut rejected: BTreeMap<Reject, u32> = BTreeMap::new();
        for attempt in 1..=spec.max_attempts {
            match self.attempt(spec, pool, &mut rng).await? {
                Ok(accepted) => {
                    let mut scene = self.finish(spec, seed, attempt, accepted, &mut rng);
                    scene.truth.rejections = rejected.iter().map(|(r, n)| (r.name().to_string(), *n)).collect();
                    return Ok(scene);
                }
                Err(r) => *rejected.entry(r).or_default() += 1,
            }
        }
        Err(Error::ConstraintsUnmet {
            spec: spec.name.clone(),
            seed,
            attempts: spec.max_attempts,
            reasons: rejected.iter().map(|(r, n)| format!("{}: {n}", r.name())).collect::<Vec<_>>().join(", "),
        })
    }

    /// One layout drawn, settled and rendered: accepted when every constraint holds.
    async fn attempt(
        &mut self,
        spec: &SceneSpec,
        pool: &[usize],
        rng: &mut SplitMix64,
    ) -> Result<Result<Accepted, Reject>> {
        let mut layout = match layout::propose(spec, &self.catalog, &self.assets, pool, rng) {
            Ok(l) => l,
            Err(r) => return Ok(Err(r)),
        };
        if let Err(r) = layout::prefilter(&layout, spec, &self.catalog) {
            return Ok(Err(r));
        }
        // Visibility before physics, with a margin: the drop moves objects by millimetres, and
        // most rejections are visibility ones, so this skips most physics runs.
        if let Err(r) = self.visibility(spec, &layout, 0.03).await? {
            return Ok(Err(r));
        }
        if let Err(r) = layout::settle(&mut layout, spec, &self.catalog, &self.assets) {
            return Ok(Err(r));
        }
        let lone = match self.visibility(spec, &layout, 0.0).await? {
            Ok(lone) => lone,
            Err(r) => return Ok(Err(r)),
        };
        // The full render: its id image is the ground truth, so the constraints are checked on
        // it once more (the table cannot hide an object standing on it, so this rarely differs).
        let view = Self::view(&layout);
        let frame = self.renderer.render_async(&view, &self.draw_items(&layout, None), Outputs::ALL).await?;
        let w = frame.width_px;
        let mut objects = Vec::new();
        let mut occluded = 0;
        for (k, &(alone, alone_box)) in lone.iter().enumerate() {
            let id = k as u32 + 1;
            let (seen, seen_box) = bbox(&frame.ids, w, id);
            let fraction = f64::from(seen) / f64::from(alone.max(1));
            let [lo, hi] = spec.objects.visible_fraction;
            if fraction < lo || fraction > hi {
                return Ok(Err(Reject::Visibility));
            }
            occluded += usize::from(fraction < spec.objects.occluded_below);
            objects.push(Seen { seen_px: seen, alone_px: alone, seen_box, alone_box });
        }
        if occluded < spec.objects.min_occluded {
            return Ok(Err(Reject::TooFewOccluded));
        }
        Ok(Ok(Accepted { layout, frame, objects }))
    }

    /// Check the visibility constraints on the objects alone (id images only), each bound
    /// loosened by `margin`; on success, each object's lone silhouette (pixels, box).
    #[allow(clippy::type_complexity)]
    async fn visibility(
        &mut self,
        spec: &SceneSpec,
        layout: &Layout,
        margin: f64,
    ) -> Result<Result<Vec<(u32, Option<BoxPx>)>, Reject>> {
        let view = Self::view(layout);
        let objects_only: Vec<DrawItem> =
            self.draw_items(layout, None).into_iter().filter(|d| matches!(d.mesh, MeshRef::Object(_))).collect();
        let all = self.renderer.render_async(&view, &objects_only, Outputs::IDS).await?;
        let (w, h) = (all.width_px, all.height_px);
        let mut occluded = 0;
        let mut lone = Vec::with_capacity(layout.objects.len());
        for k in 0..layout.objects.len() {
            let id = k as u32 + 1;
            let solo = self.renderer.render_async(&view, &self.draw_items(layout, Some(k)), Outputs::IDS).await?;
            let (alone, alone_box) = bbox(&solo.ids, w, id);
            lone.push((alone, alone_box));
            match alone_box {
                Some(b) if b[0] > 0 && b[1] > 0 && b[2] < w && b[3] < h => {}
                _ => return Ok(Err(Reject::OutOfFrame)),
            }
            let seen = all.ids.iter().filter(|&&v| v == id).count() as f64;
            let fraction = seen / f64::from(alone.max(1));
            let [lo, hi] = spec.objects.visible_fraction;
            if fraction < lo - margin || fraction > hi + margin {
                return Ok(Err(Reject::Visibility));
            }
            occluded += usize::from(fraction < spec.objects.occluded_below + margin);
        }
        if occluded < spec.objects.min_occluded {
            return Ok(Err(Reject::TooFewOccluded));
        }
        Ok(Ok(lone))
    }

    /// The material of every pixel of `frame`: its rendered colour's luminance and its
    /// surface's gloss (objects: the catalog's; the table 0.1; the room and nothing 0).
    fn surfaces(&self, layout: &Layout, frame: &Frame) -> Surfaces {
        let gloss_of = |id: u32| -> f32 {
            match id {
                ID_TABLE => 0.1,
                ID_ROOM | crate::render::ID_NONE => 0.0,
                k => layout
                    .objects
                    .get(k as usize - 1)
                    .and_then(|p| self.catalog.objects.get(p.catalog_index))
                    .map_or(0.0, |d| d.appearance.gloss as f32),
            }
        };
        Surfaces {
            luminance: frame
                .rgb
                .chunks_exact(3)
                .map(|c| (0.2126 * f32::from(c[0]) + 0.7152 * f32::from(c[1]) + 0.0722 * f32::from(c[2])) / 255.0)
                .collect(),
            gloss: frame.ids.iter().map(|&id| gloss_of(id)).collect(),
        }
    }

    /// What the robot's sensor gives for the clean render `frame` of `layout`: depth (`16UC1`
    /// mm, 0 invalid) through the depth model and RGB8 through exposure, noise and the colour
    /// shift, drawn from `rng`.
    pub(crate) fn sensor_images(
        &self,
        spec: &SceneSpec,
        layout: &Layout,
        frame: &Frame,
        rng: &mut SplitMix64,
    ) -> (Vec<u16>, Vec<u8>) {
        let sensor = &spec.sensor;
        let surfaces = (sensor.dark_dropout > 0.0 || sensor.glossy_dropout > 0.0).then(|| self.surfaces(layout, frame));
        let model = DepthModel { sensor, fx_px: layout.camera.fx };
        let depth_mm = depth_image_mm(frame, model, surfaces.as_ref(), rng);
        let rgb = rgb_sensor(&frame.rgb, layout.exposure, sensor.rgb_noise, rng);
        let (w, h) = (frame.width_px as usize, frame.height_px as usize);
        (depth_mm, shift_rgb(&rgb, w, h, sensor.colour_shift_px))
    }

    /// The scene of an accepted layout: sensor images and ground truth.
    fn finish(&self, spec: &SceneSpec, seed: u64, attempts: u32, accepted: Accepted, rng: &mut SplitMix64) -> Scene {
        let Accepted { layout, frame, objects } = accepted;
        let (depth_mm, rgb) = self.sensor_images(spec, &layout, &frame, rng);
        let camera_from_base = layout.base_from_camera.inverse();
        let truths = layout
            .objects
            .iter()
            .zip(objects)
            .enumerate()
            .filter_map(|(k, (p, Seen { seen_px: seen, alone_px: alone, seen_box, alone_box }))| {
                let def = self.catalog.objects.get(p.catalog_index)?;
                let sq = def.superquadric(p.position_m, p.rotation);
                let in_cam = Superquadric {
                    center_m: camera_from_base.transform_point3(p.position_m),
                    rotation: DQuat::from_mat3(&camera_from_base.matrix3) * p.rotation,
                    ..sq
                };
                let x = p.rotation * DVec3::X;
                Some(ObjectTruth {
                    id: k as u32 + 1,
                    name: def.name.clone(),
                    family: def.family.clone(),
                    superquadric: sq,
                    superquadric_in_camera: in_cam,
                    yaw_rad: x.y.atan2(x.x),
                    visible_fraction: f64::from(seen) / f64::from(alone.max(1)),
                    visible_px: seen,
                    unoccluded_px: alone,
                    bbox_px: seen_box,
                    unoccluded_bbox_px: alone_box,
                    supported_by: p.supported_by.map(|c| c as u32 + 1),
                })
            })
            .collect();
        let [fx, fy, cx, cy] = spec.camera.intrinsics;
        let truth = SceneTruth {
            spec: spec.name.clone(),
            seed,
            attempts,
            rejections: BTreeMap::new(),
            size_px: [frame.width_px, frame.height_px],
            intrinsics: [fx, fy, cx, cy],
            base_from_camera: TransformTruth::new("base_link", "xtion_rgb_optical_frame", &layout.base_from_camera),
            layout: layout.clone(),
            objects: truths,
            pose_hash: format!("{:016x}", layout::pose_hash(&layout)),
            id_hash: format!("{:016x}", hash_u32s(&frame.ids)),
        };
        Scene { layout, frame, rgb, depth_mm, truth }
    }
}
