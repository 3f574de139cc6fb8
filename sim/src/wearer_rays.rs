//! Ray casting against the scene as the renderer draws it, for the wearer's gaze truth.

use glam::{DVec2, DVec3, Vec3};
use parry3d::math::Pose;
use parry3d::query::{Ray, RayCast};
use parry3d::shape::{Cuboid, TriMesh};

use crate::error::{Error, Result};
use crate::layout::{Layout, ObjectAssets};
use crate::render::{ID_NONE, ID_ROOM, ID_TABLE};

/// Ray casting against the scene as the renderer draws it: the objects' render meshes (parry3d
/// triangle meshes), the table top and legs, floor and walls. Ids as in the renderer's id image.
#[derive(Debug)]
pub struct SceneRays {
    shapes: Vec<(u32, Pose, Shape)>,
}

#[derive(Debug)]
enum Shape {
    Mesh(Box<TriMesh>),
    Cuboid(Cuboid),
}

impl SceneRays {
    /// The scene of `layout` (object `k` gets id `k + 1`).
    pub fn new(layout: &Layout, assets: &[ObjectAssets]) -> Result<Self> {
        let mut shapes = Vec::new();
        for (k, p) in layout.objects.iter().enumerate() {
            let Some(a) = assets.get(p.catalog_index) else { continue };
            let vertices: Vec<Vec3> = a.mesh.vertices.iter().map(|v| Vec3::from(v.position)).collect();
            let indices: Vec<[u32; 3]> = a.mesh.indices.chunks_exact(3).map(|t| [t[0], t[1], t[2]]).collect();
            let mesh = TriMesh::new(vertices, indices)
                .map_err(|e| Error::Gpu(format!("ray-cast mesh of {}: {e:?}", p.name)))?;
            let pose = Pose::from_parts(p.position_m.as_vec3(), p.rotation.as_quat());
            shapes.push((k as u32 + 1, pose, Shape::Mesh(Box::new(mesh))));
        }
        let boxed = |id: u32, center: DVec3, half: DVec3| {
            (id, Pose::from_parts(center.as_vec3(), glam::Quat::IDENTITY), Shape::Cuboid(Cuboid::new(half.as_vec3())))
        };
        let t = &layout.table;
        let (c, hf, h) = (t.center_m, t.half_m, t.height_m);
        shapes.push(boxed(ID_TABLE, c.extend(h - 0.015), hf.extend(0.015)));
        for (sx, sy) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            let leg = c + (hf - 0.05) * DVec2::new(sx, sy);
            shapes.push(boxed(ID_TABLE, leg.extend(0.5 * (h - 0.03)), DVec3::new(0.02, 0.02, 0.5 * (h - 0.03))));
        }
        for (center, half) in room_boxes(layout) {
            shapes.push(boxed(ID_ROOM, center, half));
        }
        Ok(Self { shapes })
    }

    /// The first surface hit from `origin` along `dir` (`base` frame, m): its id and distance.
    /// `(ID_NONE, inf)` when nothing is hit or `dir` is zero or not finite.
    pub fn cast(&self, origin: DVec3, dir: DVec3) -> (u32, f64) {
        let Some(dir) = dir.try_normalize() else { return (ID_NONE, f64::INFINITY) };
        let ray = Ray::new(origin.as_vec3(), dir.as_vec3());
        let mut best = (ID_NONE, f64::INFINITY);
        for (id, pose, shape) in &self.shapes {
            let hit = match shape {
                Shape::Mesh(m) => m.cast_ray(pose, &ray, 100.0, false),
                Shape::Cuboid(c) => c.cast_ray(pose, &ray, 100.0, false),
            };
            if let Some(t) = hit {
                let t = f64::from(t);
                if t < best.1 {
                    best = (*id, t);
                }
            }
        }
        best
    }
}

/// Floor and walls (centre, half extents), the same boxes the renderer draws.
pub fn room_boxes(layout: &Layout) -> [(DVec3, DVec3); 4] {
    let t = &layout.table;
    let (c, hf) = (t.center_m, t.half_m);
    [
        (DVec3::new(1.5, 0.0, -0.01), DVec3::new(4.0, 4.0, 0.01)),
        (DVec3::new(c.x + hf.x + 1.2, 0.0, 1.4), DVec3::new(0.01, 4.0, 1.4)),
        (DVec3::new(1.5, 2.6, 1.4), DVec3::new(4.0, 0.01, 1.4)),
        (DVec3::new(1.5, -2.6, 1.4), DVec3::new(4.0, 0.01, 1.4)),
    ]
}
