//! Layouts: draw a table, a camera and objects from a spec, drop the objects with rapier3d and
//! check the physical constraints (no stacking but the spec's stacks, no tipping, on the table,
//! apart).
//!
//! Deterministic: the seeded [`SplitMix64`] stream, `libm` trigonometry and rapier's
//! `enhanced-determinism` give bit-identical poses on every platform for the same seed.

use gazepick_core::{base::camera::CameraModel, base::rng::SplitMix64, robot::superquadric::Superquadric};
use glam::{DAffine3, DQuat, DVec2, DVec3, Vec3};
use rapier3d::prelude::*;

use crate::catalog::{Catalog, Collider, Rgb};
use crate::mesh::{superquadric_mesh, Mesh};
use crate::spec::{SceneSpec, TableTexture};
use crate::stacks;

pub use crate::placed::{Placed, Reject, TIPPED_RAD};

/// Rings and segments of the render and collider meshes.
pub const MESH_RINGS: usize = 32;
/// See [`MESH_RINGS`].
pub const MESH_SEGMENTS: usize = 64;

/// Rings and segments of the collider meshes.
pub const COLLIDER_RINGS: usize = 12;
/// See [`COLLIDER_RINGS`].
pub const COLLIDER_SEGMENTS: usize = 24;

/// Per catalog object: its mesh and collider shape, built once.
#[derive(Debug)]
pub struct ObjectAssets {
    /// Render mesh, object frame.
    pub mesh: Mesh,
    /// Convex-hull collider of the mesh.
    pub shape: SharedShape,
    /// A primitive with flat caps, for specs with stacks: the bounding box of a boxy object
    /// (cross-section exponent below 0.5), else an upright cylinder of the mean horizontal
    /// semi-axis. (The hull's caps are shallow cones, 0.2-0.6 mm high: on the table they rest on
    /// their rim, but a jar on a box balanced cone tip on cone tip and most stacks toppled in
    /// rapier, even a tin centred on a sugar box; hulls with their poles flattened did not
    /// settle at all.)
    pub stack_shape: SharedShape,
}

/// Build the assets of every catalog object.
pub fn build_assets(catalog: &Catalog) -> Vec<ObjectAssets> {
    catalog
        .objects
        .iter()
        .map(|o| {
            let mesh = superquadric_mesh(o.size_m, o.shape, MESH_RINGS, MESH_SEGMENTS);
            let half = Vec3::new(o.size_m[0] as f32, o.size_m[1] as f32, o.size_m[2] as f32);
            let cuboid = || SharedShape::cuboid(half.x, half.y, half.z);
            let shape = match o.collider {
                Collider::Box => cuboid(),
                Collider::Hull => {
                    // The hull of a coarser mesh: thousands of near-coplanar hull faces make
                    // contacts jitter, a few hundred rest still.
                    let coarse = superquadric_mesh(o.size_m, o.shape, COLLIDER_RINGS, COLLIDER_SEGMENTS);
                    let points: Vec<Vec3> = coarse.vertices.iter().map(|v| Vec3::from(v.position)).collect();
                    // A closed superquadric always has a hull; the box is a safe fallback.
                    SharedShape::convex_hull(&points).unwrap_or_else(cuboid)
                }
            };
            let stack_shape = if o.collider == Collider::Box || o.shape[1] < 0.5 {
                cuboid()
            } else {
                // rapier's cylinder stands along y: turned onto z.
                let cylinder = SharedShape::cylinder(half.z, 0.5 * (half.x + half.y));
                SharedShape::compound(vec![(
                    Pose::from_parts(Vec3::ZERO, glam::Quat::from_rotation_x(std::f32::consts::FRAC_PI_2)),
                    cylinder,
                )])
            };
            ObjectAssets { mesh, shape, stack_shape }
        })
        .collect()
}

/// The table: a slab whose top is at `height_m`, `base` frame.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Table {
    /// Centre of the top, `x, y`, m.
    pub center_m: DVec2,
    /// Half extents along `x, y`, m.
    pub half_m: DVec2,
    /// Height of the top, m.
    pub height_m: f64,
    /// Texture.
    pub texture: TableTexture,
    /// Main colour.
    pub color: Rgb,
}

/// A directional light plus ambient.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct Light {
    /// Unit vector towards the light, `base` frame.
    pub direction: DVec3,
    /// Directional intensity.
    pub intensity: f64,
    /// Ambient intensity.
    pub ambient: f64,
}

/// A complete layout: everything needed to render a scene.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Layout {
    /// The table.
    pub table: Table,
    /// The robot camera's intrinsics.
    #[serde(skip)]
    pub camera: CameraModel,
    /// `base_from_camera` (optical frame).
    #[serde(skip)]
    pub base_from_camera: DAffine3,
    /// The objects; object `k` has instance id `k + 1`.
    pub objects: Vec<Placed>,
    /// The light.
    pub light: Light,
    /// Exposure gain of this scene's RGB.
    pub exposure: f64,
}

impl Layout {
    /// Object `k`'s ground-truth superquadric in the `base` frame.
    pub fn superquadric(&self, catalog: &Catalog, k: usize) -> Option<Superquadric> {
        let p = self.objects.get(k)?;
        Some(catalog.objects.get(p.catalog_index)?.superquadric(p.position_m, p.rotation))
    }
}

fn quat_z(yaw: f64) -> DQuat {
    DQuat::from_xyzw(0.0, 0.0, libm::sin(0.5 * yaw), libm::cos(0.5 * yaw))
}

fn pick<T: Copy>(rng: &mut SplitMix64, items: &[T]) -> Option<T> {
    items.get(rng.below(items.len().max(1))).copied()
}

/// The seed of scene `index` of a spec whose first seed is `seed` (what `gazepick generate` uses).
pub fn scene_seed(seed: u64, index: u64) -> u64 {
    SplitMix64::new(seed ^ index.wrapping_mul(0xd1b5_4a32_d192_ed03)).next_u64()
}

/// The settled layout of attempt `attempt` (1-based, as `SceneTruth::attempts` counts) of the
/// scene with seed `seed`, without the renderer. The renderer's visibility checks decide which
/// attempt a scene keeps but draw nothing from the seed's stream (only [`propose`] does), so
/// replaying the proposals up to the kept attempt and settling it reproduces the scene's layout:
/// its [`pose_hash`] equals the generated scene's on any platform (the browser's check that its
/// physics is the native one).
pub fn replay_attempt(
    spec: &SceneSpec,
    catalog: &Catalog,
    assets: &[ObjectAssets],
    pool: &[usize],
    seed: u64,
    attempt: u32,
) -> Result<Layout, Reject> {
    let mut rng = SplitMix64::new(seed);
    for _ in 1..attempt.max(1) {
        let _ = propose(spec, catalog, assets, pool, &mut rng);
    }
    let mut layout = propose(spec, catalog, assets, pool, &mut rng)?;
    prefilter(&layout, spec, catalog)?;
    settle(&mut layout, spec, catalog, assets)?;
    Ok(layout)
}

/// Draw the camera, table and light, and place the objects (before physics).
pub fn propose(
    spec: &SceneSpec,
    catalog: &Catalog,
    assets: &[ObjectAssets],
    pool: &[usize],
    rng: &mut SplitMix64,
) -> Result<Layout, Reject> {
    let deg = std::f64::consts::PI / 180.0;
    let table_h = rng.uniform(spec.table.height_m[0], spec.table.height_m[1]);
    // Camera: height and tilt drawn, distance follows (the optical axis meets the objects' middle).
    let mut cam = None;
    for _ in 0..64 {
        let h = rng.uniform(spec.camera.height_m[0], spec.camera.height_m[1]);
        let tilt = rng.uniform(spec.camera.tilt_deg[0], spec.camera.tilt_deg[1]) * deg;
        let d = (h - table_h - 0.06) / libm::tan(-tilt);
        if d.is_finite() && (spec.camera.distance_m[0]..=spec.camera.distance_m[1]).contains(&d) {
            cam = Some((h, d));
            break;
        }
    }
    let (cam_h, dist) = cam.ok_or(Reject::Camera)?;
    let eye = DVec3::new(0.0, 0.0, cam_h);
    let center = DVec2::new(dist, 0.0);
    let pan = rng.uniform(-spec.camera.pan_jitter_deg, spec.camera.pan_jitter_deg) * deg;
    let target = DVec3::new(center.x, center.x * libm::tan(pan), table_h + 0.06);
    let base_from_camera = gazepick_core::robot::synthetic::look_at(eye, target).ok_or(Reject::Camera)?;
    let [fx, fy, cx, cy] = spec.camera.intrinsics;
    let camera = CameraModel::pinhole(spec.camera.size_px[0], spec.camera.size_px[1], fx, fy, cx, cy)
        .map_err(|_| Reject::Camera)?;

    // Table: holds the placement area, drawn around it.
    let area = DVec2::new(spec.objects.area_m[0], spec.objects.area_m[1]);
    let size = DVec2::new(
        rng.uniform(spec.table.depth_m[0], spec.table.depth_m[1]),
        rng.uniform(spec.table.width_m[0], spec.table.width_m[1]),
    );
    let slack = (size - area).max(DVec2::ZERO) * 0.5;
    let table_center = center + DVec2::new(rng.uniform(-slack.x, slack.x), rng.uniform(-slack.y, slack.y));
    let table = Table {
        center_m: table_center,
        half_m: size * 0.5,
        height_m: table_h,
        texture: pick(rng, &spec.table.textures).unwrap_or(TableTexture::Plain),
        color: pick(rng, &spec.table.colors).unwrap_or(Rgb([128, 128, 128])),
    };

    // Objects: a draw without repetition, then positions, uniformly or behind / in front of an
    // object already placed (as seen from the camera), which makes partial occlusions common.
    let mut order: Vec<usize> = pool.to_vec();
    for i in 0..order.len() {
        let j = i + rng.below(order.len() - i);
        order.swap(i, j);
    }
    order.truncate(spec.objects.count);
    let mut placed: Vec<Placed> = Vec::new();
    let roles = spec.stack_roles(catalog);
    for &ci in &order {
        let o = catalog.objects.get(ci).ok_or(Reject::NoRoom)?;
        if let Some(k) = stacks::draw_carrier(&spec.stacks, &roles, &placed, ci, rng) {
            let on = placed.get(k).and_then(|c| stacks::place_on(catalog, c, k, ci, rng));
            placed.push(on.ok_or(Reject::NoRoom)?);
            continue;
        }
        let r = o.footprint_radius_m();
        let mut ok = None;
        for _ in 0..80 {
            let yaw = rng.uniform(0.0, 2.0 * std::f64::consts::PI);
            let xy = match placed.get(rng.below(placed.len().max(1))) {
                Some(other) if rng.next_f64() < spec.objects.behind_probability => {
                    let po = other.position_m.truncate();
                    let ro = catalog.objects.get(other.catalog_index).map_or(0.05, |d| d.footprint_radius_m());
                    let view = (po - eye.truncate()).try_normalize().unwrap_or(DVec2::X);
                    let side = DVec2::new(-view.y, view.x);
                    let along = (ro + r) * rng.uniform(0.7, 1.6) + spec.objects.min_gap_m;
                    let sign = if rng.next_f64() < 0.5 { -1.0 } else { 1.0 };
                    po + view * (sign * along) + side * (rng.uniform(-1.0, 1.0) * (ro + r) * 0.7)
                }
                _ => center + DVec2::new(rng.uniform(-0.5, 0.5) * area.x, rng.uniform(-0.5, 0.5) * area.y),
            };
            let rel = xy - center;
            if rel.x.abs() > 0.5 * area.x || rel.y.abs() > 0.5 * area.y {
                continue;
            }
            let cand = Placed {
                catalog_index: ci,
                name: o.name.clone(),
                position_m: DVec3::new(xy.x, xy.y, table_h + o.size_m[2] + 0.001),
                rotation: quat_z(yaw),
                supported_by: None,
            };
            let clear =
                placed.iter().all(|p| gap_m(assets, p, &cand).is_some_and(|g| g >= spec.objects.min_gap_m + 0.003));
            if clear {
                ok = Some(cand);
                break;
            }
        }
        placed.push(ok.ok_or(Reject::NoRoom)?);
    }

    // Too few stacks is known before any physics or rendering (the draws below are the light's).
    if placed.iter().filter(|p| p.supported_by.is_some()).count() < spec.stacks.min_stacks {
        return Err(Reject::TooFewStacks);
    }
    let az = rng.uniform(spec.lighting.azimuth_deg[0], spec.lighting.azimuth_deg[1]) * deg;
    let el = rng.uniform(spec.lighting.elevation_deg[0], spec.lighting.elevation_deg[1]) * deg;
    let light = Light {
        direction: DVec3::new(libm::cos(el) * libm::cos(az), libm::cos(el) * libm::sin(az), libm::sin(el)),
        intensity: rng.uniform(spec.lighting.intensity[0], spec.lighting.intensity[1]),
        ambient: rng.uniform(spec.lighting.ambient[0], spec.lighting.ambient[1]),
    };
    let exposure = rng.uniform(spec.sensor.exposure[0], spec.sensor.exposure[1]);
    Ok(Layout { table, camera, base_from_camera, objects: placed, light, exposure })
}

/// Cheap, sound rejections before any rendering, from each object's 3D bounding box projected
/// into the image: [`Reject::OutOfFrame`] when a box corner leaves the image (the silhouette may
/// still fit, so this is slightly stricter than the id-image test), [`Reject::TooFewOccluded`] when
/// fewer objects than required have a nearer object whose projected box overlaps theirs (no
/// overlap means fully visible).
pub fn prefilter(layout: &Layout, spec: &SceneSpec, catalog: &Catalog) -> Result<(), Reject> {
    let camera_from_base = layout.base_from_camera.inverse();
    let (w, h) = (f64::from(layout.camera.width_px), f64::from(layout.camera.height_px));
    let mut rects = Vec::with_capacity(layout.objects.len());
    for p in &layout.objects {
        let def = catalog.objects.get(p.catalog_index).ok_or(Reject::NoRoom)?;
        let a = DVec3::from(def.size_m);
        let mut r = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY, f64::INFINITY, 0.0];
        for k in 0..8 {
            let s = DVec3::new(
                if k & 1 == 0 { -1.0 } else { 1.0 },
                if k & 2 == 0 { -1.0 } else { 1.0 },
                if k & 4 == 0 { -1.0 } else { 1.0 },
            );
            let q = camera_from_base.transform_point3(p.position_m + p.rotation * (a * s));
            let px = layout.camera.project(q).ok_or(Reject::OutOfFrame)?;
            if q.z <= 0.0 || px.x < 0.0 || px.y < 0.0 || px.x >= w - 1.0 || px.y >= h - 1.0 {
                return Err(Reject::OutOfFrame);
            }
            r = [r[0].min(px.x), r[1].min(px.y), r[2].max(px.x), r[3].max(px.y), r[4].min(q.z), r[5].max(q.z)];
        }
        rects.push(r);
    }
    let overlapped = (0..rects.len())
        .filter(|&j| {
            let b = rects[j];
            (0..rects.len()).any(|i| {
                let a = rects[i];
                i != j && a[0] < b[2] && b[0] < a[2] && a[1] < b[3] && b[1] < a[3] && a[4] < b[5]
            })
        })
        .count();
    if overlapped < spec.objects.min_occluded {
        return Err(Reject::TooFewOccluded);
    }
    Ok(())
}

fn iso(p: &Placed) -> Pose {
    Pose::from_parts(p.position_m.as_vec3(), p.rotation.as_quat())
}

/// Distance between two placed objects' colliders, m (`None` if a shape query fails).
pub fn gap_m(assets: &[ObjectAssets], a: &Placed, b: &Placed) -> Option<f64> {
    let sa = assets.get(a.catalog_index)?;
    let sb = assets.get(b.catalog_index)?;
    parry3d::query::distance(&iso(a), sa.shape.as_ref(), &iso(b), sb.shape.as_ref()).ok().map(|d| f64::from(d.distance))
}

/// An estimate whose centre is within this of a true object's centre is that object, when the
/// evaluation and the page score an answer against the truth, m.
pub const MATCH_RADIUS_M: f64 = 0.05;

/// Drop the objects on the table and let them settle (at most 2.5 s of simulated time), then check
/// the physical constraints. On success the layout's poses are the settled ones.
pub fn settle(layout: &mut Layout, spec: &SceneSpec, catalog: &Catalog, assets: &[ObjectAssets]) -> Result<(), Reject> {
    let mut bodies = RigidBodySet::new();
    let mut colliders = ColliderSet::new();
    let t = &layout.table;
    let slab = 0.02f32;
    let table_body = bodies.insert(RigidBodyBuilder::fixed().translation(Vec3::new(
        t.center_m.x as f32,
        t.center_m.y as f32,
        t.height_m as f32 - slab,
    )));
    colliders.insert_with_parent(
        ColliderBuilder::cuboid(t.half_m.x as f32, t.half_m.y as f32, slab).friction(0.6),
        table_body,
        &mut bodies,
    );
    let floor = bodies.insert(RigidBodyBuilder::fixed().translation(Vec3::new(0.0, 0.0, -0.05)));
    colliders.insert_with_parent(ColliderBuilder::cuboid(20.0, 20.0, 0.05), floor, &mut bodies);
    let mut handles = Vec::new();
    for p in &layout.objects {
        let (Some(def), Some(asset)) = (catalog.objects.get(p.catalog_index), assets.get(p.catalog_index)) else {
            return Err(Reject::NoRoom);
        };
        let h = bodies.insert(RigidBodyBuilder::dynamic().pose(iso(p)).can_sleep(true));
        colliders.insert_with_parent(
            ColliderBuilder::new(if spec.stacks.enabled() { asset.stack_shape.clone() } else { asset.shape.clone() })
                .mass(def.mass_kg as f32)
                .friction(def.friction as f32),
            h,
            &mut bodies,
        );
        handles.push(h);
    }
    let params = IntegrationParameters { dt: 1.0 / 60.0, num_solver_iterations: 8, ..IntegrationParameters::default() };
    let mut pipeline = PhysicsPipeline::new();
    let mut islands = IslandManager::new();
    let mut broad = BroadPhaseBvh::new();
    let mut narrow = NarrowPhase::new();
    let mut impulse = ImpulseJointSet::new();
    let mut multibody = MultibodyJointSet::new();
    let mut soft = SoftBodySet::new();
    let mut ccd = CCDSolver::new();
    for _ in 0..150 {
        pipeline.step(
            Vec3::new(0.0, 0.0, -9.81),
            &params,
            &mut islands,
            &mut broad,
            &mut narrow,
            &mut bodies,
            &mut colliders,
            &mut impulse,
            &mut multibody,
            &mut soft,
            &mut ccd,
            &(),
            &(),
        );
        if handles.iter().all(|&h| bodies.get(h).is_none_or(|b| b.is_sleeping())) {
            break;
        }
    }
    let stacked: Vec<bool> = (0..layout.objects.len())
        .map(|k| layout.objects[k].supported_by.is_some() || layout.objects.iter().any(|p| p.supported_by == Some(k)))
        .collect();
    for (k, (p, &h)) in layout.objects.iter_mut().zip(&handles).enumerate() {
        let body = bodies.get(h).ok_or(Reject::NoRoom)?;
        if body.linvel().length() > 0.05 || body.angvel().length() > 1.0 {
            // A stack still moving when the time is up is falling (a jar rolling off its box).
            return Err(if stacked[k] { Reject::Toppled } else { Reject::Unsettled });
        }
        let pose = body.position();
        p.position_m = pose.translation.as_dvec3();
        p.rotation = pose.rotation.as_dquat().normalize();
    }
    // Constraints: a stack that fell apart is that, whatever else it did on the way.
    stacks::check_stacks(&layout.objects, &spec.stacks, catalog)?;
    for p in &layout.objects {
        let def = catalog.objects.get(p.catalog_index).ok_or(Reject::NoRoom)?;
        let up = p.rotation * DVec3::Z;
        let tilt = libm::acos(up.z.clamp(-1.0, 1.0));
        let rel = p.position_m.truncate() - t.center_m;
        if rel.x.abs() > t.half_m.x || rel.y.abs() > t.half_m.y || p.position_m.z < t.height_m {
            return Err(Reject::OffTable);
        }
        if tilt > TIPPED_RAD && !spec.objects.allow_tipping {
            return Err(Reject::Tipped);
        }
        if p.supported_by.is_none() && tilt <= TIPPED_RAD && p.position_m.z - def.size_m[2] > t.height_m + 0.005 {
            return Err(Reject::Stacked);
        }
    }
    // An upright object rests flat on its flat bottom; the solver leaves it a few degrees off and
    // a few millimetres into the table. Snap those to the exact rest pose (yaw and position on
    // the table kept), so that renders and ground truth agree with the physics of a real table.
    // A carried object rests on its carrier's snapped top (carriers come first in the layout).
    for k in 0..layout.objects.len() {
        let p = &layout.objects[k];
        let def = catalog.objects.get(p.catalog_index).ok_or(Reject::NoRoom)?;
        let up = p.rotation * DVec3::Z;
        if libm::acos(up.z.clamp(-1.0, 1.0)) <= TIPPED_RAD {
            let rest_m = match p.supported_by.and_then(|c| layout.objects.get(c)) {
                Some(c) => c.position_m.z + catalog.objects.get(c.catalog_index).ok_or(Reject::NoRoom)?.size_m[2],
                None => t.height_m,
            };
            let p = &mut layout.objects[k];
            let x = p.rotation * DVec3::X;
            p.rotation = quat_z(libm::atan2(x.y, x.x));
            p.position_m.z = rest_m + def.size_m[2];
        }
    }
    for i in 0..layout.objects.len() {
        for j in i + 1..layout.objects.len() {
            let (Some(a), Some(b)) = (layout.objects.get(i), layout.objects.get(j)) else { continue };
            if a.supported_by == Some(j) || b.supported_by == Some(i) {
                continue;
            }
            if gap_m(assets, a, b).is_none_or(|g| g < spec.objects.min_gap_m) {
                return Err(Reject::TooClose);
            }
        }
    }
    Ok(())
}

/// FNV-1a over the bit patterns of the settled poses (and catalog indices): the determinism
/// fingerprint of a layout.
pub fn pose_hash(layout: &Layout) -> u64 {
    let bits = layout.objects.iter().flat_map(|p| {
        std::iter::once(p.catalog_index as u64)
            .chain(p.position_m.to_array().into_iter().chain(p.rotation.to_array()).map(f64::to_bits))
    });
    let camera = layout.base_from_camera.translation.to_array().map(f64::to_bits);
    fnv1a(bits.chain(camera).flat_map(u64::to_le_bytes))
}

/// FNV-1a (64 bit) of a byte stream: a fixed, platform-independent fingerprint.
pub fn fnv1a(bytes: impl IntoIterator<Item = u8>) -> u64 {
    bytes.into_iter().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}
