//! Analytic tabletop scenes, ray-cast in code: superquadric objects on a table plane seen by a
//! depth camera with Xtion-like axial noise.
//!
//! This is the geometry-only test world of the core (exact ground truth, no rendering stack); the
//! `gazepick-sim` crate builds the full simulation. Frames: `base` (x forward, y left, z up), the
//! camera's optical frame (x right, y down, z forward).

use glam::{DAffine3, DMat3, DVec2, DVec3};

use crate::base::camera::CameraModel;
use crate::base::cloud::{cloud_from_depth, DepthData, DepthImage, PointCloud};
use crate::base::rng::SplitMix64;
use crate::robot::superquadric::{ln_inside_outside_grad, Superquadric};
use crate::Result;

/// A table with superquadric objects and a depth camera, all in `base`.
#[derive(Debug, Clone)]
pub struct SyntheticScene {
    /// Height of the table top, m.
    pub table_height_m: f64,
    /// Table centre (x, y), m.
    pub table_center_m: DVec2,
    /// Table half sizes (x, y), m.
    pub table_half_m: DVec2,
    /// Objects standing on the table, `base` frame.
    pub objects: Vec<Superquadric>,
    /// Names of the objects, for printing.
    pub names: Vec<String>,
    /// The depth camera.
    pub camera: CameraModel,
    /// Camera pose.
    pub base_from_camera: DAffine3,
    /// Multiplies the Xtion axial noise model (0 = noise-free).
    pub noise_scale: f64,
    /// The room around the table: floor height and the half size of its square walls, m.
    /// `None` for an empty void around the table.
    pub room: Option<Room>,
}

/// A square room: floor and four walls, centred on the table.
#[derive(Debug, Clone, Copy)]
pub struct Room {
    /// Floor height, m.
    pub floor_m: f64,
    /// Half the side of the square of walls, m.
    pub half_m: f64,
    /// Wall height above the floor, m.
    pub wall_height_m: f64,
}

impl Room {
    /// A 5 x 5 m room with its floor `table_height_m` below the table top.
    pub fn around_table(table_top_m: f64, table_height_m: f64) -> Self {
        Self { floor_m: table_top_m - table_height_m, half_m: 2.5, wall_height_m: 2.6 }
    }
}

/// Pixel ids of [`Render::ids`].
pub mod ids {
    /// No return.
    pub const NONE: u16 = 0;
    /// The table top.
    pub const TABLE: u16 = 1;
    /// Floor and walls.
    pub const ROOM: u16 = 2;
    /// Object `k` has id `OBJECT0 + k`.
    pub const OBJECT0: u16 = 3;
}

/// What a render produced.
#[derive(Debug, Clone)]
pub struct Render {
    /// Depth, `32FC1` metres (0 = no return).
    pub depth: DepthImage,
    /// Per pixel id, see [`ids`].
    pub ids: Vec<u16>,
}

/// Axial depth noise of Kinect v1 / Xtion (Nguyen et al. 2012), metres, at depth `z_m`.
pub fn xtion_axial_sigma_m(z_m: f64) -> f64 {
    0.0012 + 0.0019 * (z_m - 0.4) * (z_m - 0.4)
}

/// Optical-frame camera at `eye` looking at `target` with `base` z up. `None` when looking straight
/// up or down.
pub fn look_at(eye: DVec3, target: DVec3) -> Option<DAffine3> {
    let z = (target - eye).try_normalize()?;
    let x = z.cross(DVec3::Z).try_normalize()?;
    let y = z.cross(x);
    Some(DAffine3 { matrix3: DMat3::from_cols(x, y, z), translation: eye })
}

/// First hit of the ray `o + t d` (t > 0, object frame) with the superquadric, by golden-section
/// search of the minimum of `ln F` inside the bounding box, then bisection to the surface.
fn ray_hit(sq: &Superquadric, o_parent: DVec3, d_parent: DVec3) -> Option<f64> {
    let inv = sq.rotation.inverse();
    let o = inv * (o_parent - sq.center_m);
    let d = inv * d_parent;
    let a = DVec3::from(sq.size_m);
    // Slab test against the bounding box [-a, a].
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for k in 0..3 {
        if d[k].abs() < 1e-15 {
            if o[k].abs() > a[k] {
                return None;
            }
            continue;
        }
        let (ta, tb) = ((-a[k] - o[k]) / d[k], (a[k] - o[k]) / d[k]);
        t0 = t0.max(ta.min(tb));
        t1 = t1.min(ta.max(tb));
    }
    if t0 >= t1 {
        return None;
    }
    let lnf = |t: f64| ln_inside_outside_grad(o + d * t, sq.size_m, sq.shape).ln_f;
    let (mut lo, mut hi) = (t0, t1);
    let gr = 0.618_033_988_749_895;
    let mut x1 = hi - gr * (hi - lo);
    let mut x2 = lo + gr * (hi - lo);
    let (mut f1, mut f2) = (lnf(x1), lnf(x2));
    for _ in 0..40 {
        if f1 < 0.0 || f2 < 0.0 {
            break;
        }
        if f1 < f2 {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - gr * (hi - lo);
            f1 = lnf(x1);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + gr * (hi - lo);
            f2 = lnf(x2);
        }
    }
    let inside = if f1 < 0.0 {
        x1
    } else if f2 < 0.0 {
        x2
    } else {
        return None;
    };
    // F decreases from the entry point to `inside` on a convex shape: bisect for F = 1.
    let (mut a_t, mut b_t) = (t0, inside);
    for _ in 0..50 {
        let m = 0.5 * (a_t + b_t);
        if lnf(m) > 0.0 {
            a_t = m;
        } else {
            b_t = m;
        }
    }
    Some(0.5 * (a_t + b_t))
}

/// Nearest hit of the ray with the room's floor or walls (from inside the room).
fn room_hit(room: &Room, center: DVec2, eye: DVec3, d: DVec3) -> Option<f64> {
    let mut best = f64::INFINITY;
    let inside = |p: DVec3| {
        (p.x - center.x).abs() <= room.half_m + 1e-9
            && (p.y - center.y).abs() <= room.half_m + 1e-9
            && p.z >= room.floor_m - 1e-9
            && p.z <= room.floor_m + room.wall_height_m
    };
    let mut consider = |t: f64| {
        if t > 0.0 && t < best && inside(eye + d * t) {
            best = t;
        }
    };
    if d.z.abs() > 1e-12 {
        consider((room.floor_m - eye.z) / d.z);
    }
    for (k, c) in [(0usize, center.x), (1, center.y)] {
        if d[k].abs() > 1e-12 {
            consider((c + room.half_m - eye[k]) / d[k]);
            consider((c - room.half_m - eye[k]) / d[k]);
        }
    }
    best.is_finite().then_some(best)
}

impl SyntheticScene {
    /// Ray-cast the scene. Noise is drawn from `seed`; the same seed gives the same image.
    pub fn render(&self, seed: u64) -> Result<Render> {
        let cam = &self.camera;
        let (w, h) = (cam.width_px, cam.height_px);
        let rays = cam.ray_table();
        let rot = self.base_from_camera.matrix3;
        let eye = self.base_from_camera.translation;
        let mut rng = SplitMix64::new(seed);
        let mut depth = vec![0.0f32; (w * h) as usize];
        let mut ids = vec![0u16; (w * h) as usize];
        for (i, ray) in rays.iter().enumerate() {
            if !ray.is_finite() {
                continue;
            }
            let d = rot * *ray; // not unit: t is then the optical depth z directly
            let mut best = (f64::INFINITY, 0u16);
            if d.z < -1e-9 {
                let t = (self.table_height_m - eye.z) / d.z;
                let p = eye + d * t;
                let rel = DVec2::new(p.x, p.y) - self.table_center_m;
                if t > 0.0 && rel.x.abs() <= self.table_half_m.x && rel.y.abs() <= self.table_half_m.y {
                    best = (t, 1);
                }
            }
            if let Some(room) = &self.room {
                if let Some(t) = room_hit(room, self.table_center_m, eye, d) {
                    if t < best.0 {
                        best = (t, ids::ROOM);
                    }
                }
            }
            for (k, sq) in self.objects.iter().enumerate() {
                if let Some(t) = ray_hit(sq, eye, d) {
                    if t > 0.0 && t < best.0 {
                        best = (t, ids::OBJECT0 + k as u16);
                    }
                }
            }
            if best.1 != 0 {
                let z = best.0 + rng.normal() * xtion_axial_sigma_m(best.0) * self.noise_scale;
                depth[i] = z as f32;
                ids[i] = best.1;
            }
        }
        Ok(Render { depth: DepthImage::new(w, h, DepthData::Metres(depth))?, ids })
    }
}

/// Render and back-project into `base`.
pub fn render_cloud(scene: &SyntheticScene, seed: u64) -> Result<PointCloud> {
    let r = scene.render(seed)?;
    cloud_from_depth(&r.depth, &scene.camera, &scene.base_from_camera)
}

/// Table 1 objects as ground-truth superquadrics: (name, [a1, a2, a3], [e1, e2]), `a3` vertical.
/// Sizes are the paper's estimates (DESIGN.md, first value vertical there). Exponents are ours,
/// physically plausible and close to the paper's estimates where the shape allows: boxes 0.1,
/// a can 0.1 / 1.0, jars with rounded shoulders 0.3 / 1.0, a rounded-rectangle olive-oil bottle
/// 0.2 / 0.35 (the paper estimates 0.41 / 0.35).
pub const TABLE1_OBJECTS: [(&str, [f64; 3], [f64; 2]); 12] = [
    ("cereal1", [0.103, 0.037, 0.157], [0.1, 0.1]),
    ("cereal2", [0.104, 0.034, 0.155], [0.1, 0.1]),
    ("milk1", [0.040, 0.033, 0.128], [0.1, 0.1]),
    ("milk2", [0.040, 0.034, 0.130], [0.1, 0.1]),
    ("jam1", [0.035, 0.034, 0.057], [0.3, 1.0]),
    ("jam2", [0.035, 0.035, 0.058], [0.3, 1.0]),
    ("jam3", [0.032, 0.030, 0.069], [0.3, 0.6]),
    ("sugar1", [0.056, 0.048, 0.059], [0.1, 0.4]),
    ("sugar2", [0.041, 0.036, 0.117], [0.1, 0.1]),
    ("nutella", [0.037, 0.037, 0.045], [0.3, 1.0]),
    ("olive-oil", [0.023, 0.018, 0.144], [0.2, 0.35]),
    ("tomato-sauce", [0.040, 0.038, 0.045], [0.1, 1.0]),
];

/// Look up a Table 1 object.
pub fn table1(name: &str) -> Option<([f64; 3], [f64; 2])> {
    TABLE1_OBJECTS.iter().find(|(n, _, _)| *n == name).map(|(_, a, e)| (*a, *e))
}

/// The built-in demo: four breakfast objects on a 0.75 m table, one partly hiding another, seen
/// by an Xtion on a Tiago-like head 1.25 m up, tilted about 40° down, 0.8 m from the objects.
pub fn demo_scene() -> SyntheticScene {
    let table_h = 0.75;
    let place = |name: &str, x: f64, y: f64, yaw: f64| {
        let (a, e) = table1(name).unwrap_or(([0.05; 3], [0.5, 0.5]));
        Superquadric::upright(a, e, DVec3::new(x, y, table_h + a[2]), yaw)
    };
    let names = ["cereal1", "milk1", "jam1", "tomato-sauce"];
    let objects = vec![
        place(names[0], 0.95, 0.12, 0.35),
        place(names[1], 0.84, -0.12, 1.2),
        place(names[2], 0.70, 0.16, 0.0),
        place(names[3], 0.73, 0.01, 0.0),
    ];
    let eye = DVec3::new(0.1, 0.0, 1.25);
    let base_from_camera = look_at(eye, DVec3::new(0.82, 0.03, table_h)).unwrap_or(DAffine3::IDENTITY);
    SyntheticScene {
        table_height_m: table_h,
        table_center_m: DVec2::new(0.9, 0.0),
        table_half_m: DVec2::new(0.4, 0.7),
        objects,
        names: names.iter().map(|s| s.to_string()).collect(),
        camera: CameraModel::xtion(),
        base_from_camera,
        noise_scale: 1.0,
        room: Some(Room::around_table(table_h, 0.75)),
    }
}

/// A single-object view for the fitting accuracy tests: the object stands at the origin of a
/// table at `z = 0`, yawed by `yaw_rad`, seen from `distance_m` at `elevation_rad` above the table
/// and `azimuth_rad` around it.
pub fn single_object_view(
    size: [f64; 3],
    shape: [f64; 2],
    yaw_rad: f64,
    elevation_rad: f64,
    azimuth_rad: f64,
    distance_m: f64,
) -> SyntheticScene {
    let sq = Superquadric::upright(size, shape, DVec3::new(0.0, 0.0, size[2]), yaw_rad);
    let target = DVec3::new(0.0, 0.0, size[2] * 0.6);
    let eye = target
        + DVec3::new(
            -elevation_rad.cos() * azimuth_rad.cos(),
            -elevation_rad.cos() * azimuth_rad.sin(),
            elevation_rad.sin(),
        ) * distance_m;
    SyntheticScene {
        table_height_m: 0.0,
        table_center_m: DVec2::ZERO,
        table_half_m: DVec2::new(0.6, 0.5),
        objects: vec![sq],
        names: vec!["object".into()],
        camera: CameraModel::xtion(),
        base_from_camera: look_at(eye, target).unwrap_or(DAffine3::IDENTITY),
        noise_scale: 1.0,
        room: Some(Room::around_table(0.0, 0.75)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rendered_points_lie_on_their_surfaces() {
        let mut scene = demo_scene();
        scene.noise_scale = 0.0;
        let r = scene.render(1).expect("render");
        let cloud = cloud_from_depth(&r.depth, &scene.camera, &scene.base_from_camera).expect("cloud");
        let mut seen = [0usize; 4];
        for (p, id) in cloud.points.iter().zip(&r.ids) {
            match id {
                &ids::NONE => assert!(!p.is_finite()),
                &ids::TABLE => assert!((p.z as f64 - scene.table_height_m).abs() < 1e-4),
                &ids::ROOM => assert!(p.is_finite()),
                k => {
                    let sq = &scene.objects[(*k - ids::OBJECT0) as usize];
                    seen[(*k - ids::OBJECT0) as usize] += 1;
                    assert!(sq.radial_distance(p.as_dvec3()).abs() < 2e-4, "{}", sq.radial_distance(p.as_dvec3()));
                }
            }
        }
        assert!(seen.iter().all(|&n| n > 300), "{seen:?}");
        // Noise is deterministic per seed.
        assert_eq!(demo_scene().render(5).expect("r").depth, demo_scene().render(5).expect("r").depth);
    }
}

/// One view of the fitting accuracy set.
#[derive(Debug, Clone)]
pub struct FitView {
    /// `object/yaw/elevation` label.
    pub label: String,
    /// The rendered world (one object on a table at z = 0).
    pub scene: SyntheticScene,
}

/// The 48 single views of the fitting accuracy set: box-like (cereal1, milk1, the rounded-box
/// olive-oil bottle), cylinder-like (tomato-sauce) and jar-like (jam1, nutella) objects with Table 1
/// sizes, each at four yaws and two camera elevations (30° at 0.8 m, 45° at 1.0 m, the range of a
/// Tiago head), with Xtion axial noise (1.5-1.9 mm at these depths).
pub fn fit_views() -> Vec<FitView> {
    let mut out = Vec::new();
    for name in ["cereal1", "milk1", "olive-oil", "tomato-sauce", "jam1", "nutella"] {
        let Some((a, e)) = table1(name) else { continue };
        for yaw_deg in [15.0f64, 60.0, 105.0, 150.0] {
            for (el_deg, dist) in [(30.0f64, 0.8), (45.0, 1.0)] {
                out.push(FitView {
                    label: format!("{name}/yaw{yaw_deg:.0}/el{el_deg:.0}"),
                    scene: single_object_view(a, e, yaw_deg.to_radians(), el_deg.to_radians(), 0.0, dist),
                });
            }
        }
    }
    out
}

/// Errors of an estimated superquadric against ground truth (both canonical, same frame).
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct FitErrors {
    /// Mean absolute semi-axis error, m.
    pub axes_m: f64,
    /// Centre distance, m.
    pub center_m: f64,
    /// Yaw error modulo the shape's symmetry, rad; `None` for round cross-sections.
    pub yaw_rad: Option<f64>,
    /// Mean symmetric surface distance (the paper's metric), m.
    pub surface_m: f64,
}

/// Compare `est` with `gt`. Yaw symmetry: a half turn always; a quarter turn too when the two
/// horizontal axes are within 6 % (then they may swap); none when also `e2 > 0.7` (a round
/// cross-section has no observable yaw).
pub fn fit_errors(est: &Superquadric, gt: &Superquadric) -> FitErrors {
    let axes = (0..3).map(|i| (est.size_m[i] - gt.size_m[i]).abs()).sum::<f64>() / 3.0;
    let square = gt.size_m[0] <= 1.06 * gt.size_m[1];
    let round = square && gt.shape[1] > 0.7;
    let yaw = (!round).then(|| {
        let period = if square { std::f64::consts::FRAC_PI_2 } else { std::f64::consts::PI };
        let d = (est.yaw_rad() - gt.yaw_rad()).rem_euclid(period);
        d.min(period - d)
    });
    FitErrors {
        axes_m: axes,
        center_m: est.center_m.distance(gt.center_m),
        yaw_rad: yaw,
        surface_m: crate::robot::superquadric::surface_distance(est, gt, 1500),
    }
}
