//! The robot-side stage of the paper (§4.1-§4.2): cloud -> table plane -> object clusters ->
//! superquadrics, with the object shapes and poses returned in the input cloud's frame.
//!
//! The *plane frame* used inside: origin at the sensor's foot on the table, `z` along the oriented
//! table normal, `x` along the input frame's x axis projected on the table (y if x is nearly
//! normal). Yaw angles are reported about the table normal from that `x` axis.

use glam::{DAffine3, DMat3, DVec2, DVec3, Vec2, Vec3};
use serde::Serialize;

use crate::base::cloud::PointCloud;
use crate::robot::cluster::{euclidean_clusters, ClusterOptions};
use crate::robot::fit::{fit_superquadric, FitInit, FitOptions, FitReport};
use crate::robot::hull::{convex_hull, extrude_hull, min_area_rect, ExtrusionOptions};
use crate::robot::membership::ClusterIndex;
use crate::robot::plane::{fit_plane, Plane, PlaneFit, PlaneOptions};
use crate::robot::probes::{
    free_space_probes_from_rays, probe_rays, Occluder, ProbeObject, ProbeOptions, ProbeRay, RayIndex, Seen,
};
use crate::robot::segment::{
    cluster_occluders, decimated_valid, on_table, part_occluder, split_stacks, table_hull, StackPart,
};
use crate::robot::stacks::{self, StackOptions};
use crate::robot::superquadric::Superquadric;
use crate::{Error, Result};

/// How occluded and unseen parts are handled before fitting.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reconstruction {
    /// Ours: fit the observed points with free-space constraints along the camera rays.
    FreeSpace,
    /// The paper's: fit the convex hull extruded from table to top, with Eq. 2.
    PaperHull,
}

/// Options of the whole stage. Defaults suit a Kinect-class camera 0.5-1.5 m from the table.
#[derive(Debug, Clone)]
pub struct EstimateOptions {
    /// Table plane RANSAC.
    pub plane: PlaneOptions,
    /// Clustering on the plane.
    pub cluster: ClusterOptions,
    /// Points lower than this above the table belong to it, m.
    pub min_height_m: f32,
    /// Points higher than this above the table are not objects on it, m.
    pub max_height_m: f32,
    /// Keep only objects whose footprint centroid lies over the table's convex hull (PCL's
    /// polygonal prism, judged per object so one overhanging the edge stays whole); off for floors
    /// and tables cut by the image.
    pub within_table_hull: bool,
    /// An object whose footprint centroid is outside the table's hull by at most this still
    /// counts as on the table, m: an object near the image's bottom edge hides the table behind
    /// it while the image cuts the table in front of it, so its centroid can sit on the hull.
    pub table_hull_margin_m: f32,
    /// Use every `decimate`-th row and column of an organized cloud for plane and clusters
    /// (object membership and fits still use every point).
    pub decimate: u32,
    /// Occlusion handling.
    pub reconstruction: Reconstruction,
    /// Superquadric fit.
    pub fit: FitOptions,
    /// Free-space probes.
    pub probes: ProbeOptions,
    /// The paper's extrusion (for [`Reconstruction::PaperHull`]).
    pub extrusion: ExtrusionOptions,
    /// Splitting clusters of objects stacked on each other.
    pub stacks: StackOptions,
}

impl Default for EstimateOptions {
    fn default() -> Self {
        Self {
            plane: PlaneOptions::default(),
            cluster: ClusterOptions::default(),
            min_height_m: 0.012,
            max_height_m: 0.6,
            within_table_hull: true,
            table_hull_margin_m: 0.04,
            decimate: 2,
            reconstruction: Reconstruction::FreeSpace,
            fit: FitOptions::default(),
            probes: ProbeOptions::default(),
            extrusion: ExtrusionOptions::default(),
            stacks: StackOptions::default(),
        }
    }
}

impl EstimateOptions {
    /// The paper's pipeline: hull extrusion and Eq. 2.
    pub fn paper() -> Self {
        Self { reconstruction: Reconstruction::PaperHull, fit: FitOptions::paper(), ..Self::default() }
    }
}

/// One object on the table.
#[derive(Debug, Clone, Serialize)]
pub struct ObjectEstimate {
    /// Id, from the stable cluster order (footprint centroid x, then y, in the plane frame).
    pub id: usize,
    /// The superquadric in the input cloud's frame.
    pub superquadric: Superquadric,
    /// The same in the plane frame.
    #[serde(skip)]
    pub superquadric_in_plane: Superquadric,
    /// Yaw about the table normal, radians in `[0, pi)`.
    pub yaw_rad: f64,
    /// Height of the object's top above the table (fitted), m.
    pub height_m: f64,
    /// Points of the cluster (full resolution).
    pub points: usize,
    /// Indices of the cluster's points in the input cloud, ascending.
    #[serde(skip)]
    pub indices: Vec<u32>,
    /// RMS radial distance of the points to the fitted surface, m.
    pub rms_m: f64,
    /// LM iterations.
    pub iterations: usize,
    /// Id of the object this one stands on (a stack split out of one cluster); `None`: on the
    /// table.
    pub supported_by: Option<usize>,
}

/// Wall-clock time of each step, milliseconds (measured with the caller's clock).
#[derive(Debug, Clone, Copy, Default, Serialize)]
pub struct Timing {
    /// Decimation and validity filtering.
    pub prepare_ms: f64,
    /// RANSAC and refinement.
    pub plane_ms: f64,
    /// Height band, table hull and clustering.
    pub cluster_ms: f64,
    /// All superquadric fits.
    pub fit_ms: f64,
    /// Everything.
    pub total_ms: f64,
}

/// The result of [`estimate_scene`].
#[derive(Debug, Clone)]
pub struct SceneEstimate {
    /// The table plane, input frame.
    pub plane: PlaneFit,
    /// `plane_from_input`: maps input-frame points into the plane frame.
    pub plane_from_input: DAffine3,
    /// Objects, by id.
    pub objects: Vec<ObjectEstimate>,
    /// Step timings (zero without a clock).
    pub timing: Timing,
}

impl SceneEstimate {
    /// The object whose centre is nearest to `p` (input frame), e.g. to match ground truth or a
    /// point the user picked. `None` without objects.
    pub fn nearest(&self, p: DVec3) -> Option<&ObjectEstimate> {
        self.objects
            .iter()
            .min_by(|a, b| a.superquadric.center_m.distance(p).total_cmp(&b.superquadric.center_m.distance(p)))
    }
}

/// The plane frame for `plane`, seen from `sensor` (both in the input frame).
pub fn plane_frame(plane: &crate::robot::plane::Plane, sensor: Vec3) -> DAffine3 {
    let n = plane.normal.as_dvec3();
    let s = sensor.as_dvec3();
    let foot = s - n * (n.dot(s) + plane.offset_m as f64);
    let x = (DVec3::X - n * n.x)
        .try_normalize()
        .filter(|_| n.x.abs() < 0.9)
        .or_else(|| (DVec3::Y - n * n.y).try_normalize());
    let x = x.unwrap_or_else(|| n.any_orthonormal_vector());
    let y = n.cross(x);
    let input_from_plane = DAffine3 { matrix3: DMat3::from_cols(x, y, n), translation: foot };
    input_from_plane.inverse()
}

/// Fit one object: `points` are its points in the plane frame, `seen` what the camera saw there
/// (the rays of the observed points, those labelled `label` are the object's own and skipped; the
/// objects' boxes, its own skipped too). `None` when the cluster is degenerate (fewer than 10
/// finite points or no footprint).
pub fn fit_cluster(points: &[DVec3], seen: &Seen<'_>, label: u32, opts: &EstimateOptions) -> Option<FitReport> {
    fit_cluster_views(points, &[(*seen, &[label])], opts)
}

/// [`fit_cluster`] with the free space of several views, each with the labels of the object's
/// own points in it (a moving robot's views in one plane frame: [`crate::robot::fusion`]).
pub fn fit_cluster_views(points: &[DVec3], views: &[(Seen<'_>, &[u32])], opts: &EstimateOptions) -> Option<FitReport> {
    fit_cluster_topped(points, views, None, opts)
}

/// [`fit_cluster_views`] with the top's height given (`top_m`: another part stands there and
/// hides it) instead of read off the highest points.
fn fit_cluster_topped(
    points: &[DVec3],
    views: &[(Seen<'_>, &[u32])],
    top_m: Option<f64>,
    opts: &EstimateOptions,
) -> Option<FitReport> {
    let foot: Vec<DVec2> = points.iter().map(|p| p.truncate()).collect();
    // The starting rectangle and the flat-top test need the footprint only roughly: above 3000
    // points, every k-th point's hull (the paper's extrusion keeps the exact hull).
    let stride = match opts.reconstruction {
        Reconstruction::FreeSpace => (foot.len() / 3000).max(1),
        Reconstruction::PaperHull => 1,
    };
    let hull = if stride > 1 {
        convex_hull(&foot.iter().step_by(stride).copied().collect::<Vec<_>>())
    } else {
        convex_hull(&foot)
    };
    let rect = min_area_rect(&hull)?;
    let mut heights: Vec<f64> = points.iter().map(|p| p.z).filter(|z| z.is_finite()).collect();
    if heights.is_empty() {
        return None;
    }
    // Robust top: the 99.5th percentile, so a few flying pixels do not raise it.
    let k = ((heights.len() as f64 - 1.0) * 0.995) as usize;
    let seen_top = *heights.select_nth_unstable_by(k, f64::total_cmp).1;
    let top = top_m.unwrap_or(seen_top);
    let init = FitInit { rect, top_m: top };
    match opts.reconstruction {
        Reconstruction::FreeSpace => {
            let (lo, hi) =
                foot.iter().fold((DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)), |(lo, hi), p| {
                    (lo.min(*p), hi.max(*p))
                });
            let area = crate::robot::hull::polygon_area(&hull);
            let object = ProbeObject { points, footprint_min: lo, footprint_max: hi, foot_area_m2: area, top_m: top };
            let probes: Vec<DVec3> = views
                .iter()
                .flat_map(|(seen, own)| free_space_probes_from_rays(seen, own, &object, &opts.probes))
                .collect();
            fit_superquadric(points, &probes, &init, &opts.fit)
        }
        Reconstruction::PaperHull => {
            let ext = extrude_hull(&hull, top, &opts.extrusion);
            fit_superquadric(&ext, &[], &init, &opts.fit)
        }
    }
}

/// Run the stage with no clock (timings zero). See [`estimate_scene_timed`].
pub fn estimate_scene(cloud: &PointCloud, opts: &EstimateOptions) -> Result<SceneEstimate> {
    estimate_scene_timed(cloud, opts, &|| 0.0)
}

/// Run the stage: plane, objects, fits. `now_ms` is the caller's clock (the core has none, so it
/// runs in the browser). Errors: no valid points, no plane. Zero objects is a valid answer.
pub fn estimate_scene_timed(
    cloud: &PointCloud,
    opts: &EstimateOptions,
    now_ms: &dyn Fn() -> f64,
) -> Result<SceneEstimate> {
    let t0 = now_ms();
    check_options(opts)?;
    let work = decimated_valid(cloud, opts.decimate);
    if work.is_empty() {
        return Err(Error::NoValidPoints { what: "point cloud", total: cloud.points.len() });
    }
    let work_pts: Vec<Vec3> = work.iter().map(|&i| cloud.points[i as usize]).collect();
    let t1 = now_ms();
    let plane = fit_plane(&work_pts, cloud.sensor_origin, &opts.plane)?;
    let t2 = now_ms();
    let pfi = plane_frame(&plane.plane, cloud.sensor_origin);
    let view = view_parts(cloud, &work, &work_pts, &plane.plane, &pfi, opts);
    let t3 = now_ms();
    let fit_one = |(id, part): (usize, &StackPart)| -> Option<ObjectEstimate> {
        let own = [id as u32];
        let seen =
            Seen { sensor: view.sensor, rays: &view.rays, occluders: &view.occluders, index: Some(&view.ray_index) };
        let above: Vec<(f64, &[DVec3])> = (0..view.parts.len())
            .filter(|&p| view.parts[p].below == Some(id))
            .map(|p| (view.parts[p].base_m, &view.points[p][..]))
            .collect();
        let (points, top_m) = carrier_points(&view.points[id], &above);
        let report = fit_part(&points, part.base_m, top_m, &[(seen, &own[..])], opts)?;
        Some(object_estimate(id, &part.indices, &report, &pfi))
    };
    #[cfg(feature = "parallel")]
    let fitted: Vec<Option<ObjectEstimate>> = {
        use rayon::prelude::*;
        view.parts.par_iter().enumerate().map(fit_one).collect()
    };
    #[cfg(not(feature = "parallel"))]
    let fitted: Vec<Option<ObjectEstimate>> = view.parts.iter().enumerate().map(fit_one).collect();
    let objects = number_objects(fitted, &view.parts);
    let t4 = now_ms();
    Ok(SceneEstimate {
        plane,
        plane_from_input: pfi,
        objects,
        timing: Timing {
            prepare_ms: t1 - t0,
            plane_ms: t2 - t1,
            cluster_ms: t3 - t2,
            fit_ms: t4 - t3,
            total_ms: t4 - t0,
        },
    })
}

/// One view cut into parts in the plane frame `pfi` of `plane`: the stack parts of its clusters
/// with their points, the rays of its decimated points (labelled by part) and each part's box.
/// `work` are the decimated valid points' indices, `work_pts` those points.
#[derive(Debug)]
pub(crate) struct ViewParts {
    /// The parts, in cluster order.
    pub(crate) parts: Vec<StackPart>,
    /// Each part's full-resolution points, plane frame.
    pub(crate) points: Vec<Vec<DVec3>>,
    /// The decimated points' rays, labelled by part (`u32::MAX`: the table and the room).
    pub(crate) rays: Vec<ProbeRay>,
    /// The rays by azimuth round the sensor.
    pub(crate) ray_index: RayIndex,
    /// Each part's footprint box and top.
    pub(crate) occluders: Vec<Occluder>,
    /// The sensor, plane frame.
    pub(crate) sensor: DVec3,
}

/// See [`ViewParts`].
pub(crate) fn view_parts(
    cloud: &PointCloud,
    work: &[u32],
    work_pts: &[Vec3],
    plane: &Plane,
    pfi: &DAffine3,
    opts: &EstimateOptions,
) -> ViewParts {
    let pfi32 = glam::Affine3A::from_mat3_translation(pfi.matrix3.as_mat3(), pfi.translation.as_vec3());
    let to_plane = |p: Vec3| pfi32.transform_point3(p);
    let thr = opts.plane.distance_threshold_m;
    let mut table2d: Vec<Vec2> = Vec::new();
    let mut obj2d: Vec<Vec2> = Vec::new();
    let mut obj_z: Vec<f32> = Vec::new();
    let work_plane: Vec<Vec3> = work_pts.iter().map(|p| to_plane(*p)).collect();
    for &q in &work_plane {
        if q.z.abs() < thr {
            table2d.push(q.truncate());
        } else if q.z >= opts.min_height_m && q.z <= opts.max_height_m {
            obj2d.push(q.truncate());
            obj_z.push(q.z);
        }
    }
    let mut clusters = euclidean_clusters(&obj2d, &opts.cluster);
    if opts.within_table_hull {
        let hull = table_hull(&table2d);
        let margin_m = f64::from(opts.table_hull_margin_m);
        clusters.retain(|c| {
            let centroid = c.iter().map(|&i| obj2d[i as usize]).sum::<Vec2>() / c.len().max(1) as f32;
            on_table(&hull, centroid.as_dvec2(), margin_m)
        });
    }
    // Full-resolution membership: every valid point in the height band joins the cluster of the
    // nearest decimated cluster point within tolerance.
    let index = ClusterIndex::new(&clusters, &obj2d, opts.cluster.tolerance_m);
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); clusters.len()];
    for (i, p) in cloud.points.iter().enumerate() {
        // Height first (three multiply-adds); the full transform only for points in the band.
        let h = plane.height_m(*p);
        if !(p.is_finite() && h >= opts.min_height_m && h <= opts.max_height_m) {
            continue;
        }
        if let Some(cid) = index.cluster_of(to_plane(*p).truncate()) {
            members[cid as usize].push(i as u32);
        }
    }
    // Stacks: each cluster split into the parts that stand on each other (one part, on the
    // table, for almost every cluster).
    let sensor = to_plane(cloud.sensor_origin).as_dvec3();
    let sight = stacks::Sight { sensor, targets: &work_plane };
    let parts = split_stacks(&members, &|i| to_plane(cloud.points[i as usize]).as_dvec3(), &sight, &opts.stacks);
    // Everything observed, by part label, for the free-space probes (decimated points).
    let mut label = vec![u32::MAX; cloud.points.len()];
    for (pid, part) in parts.iter().enumerate() {
        for &i in &part.indices {
            label[i as usize] = pid as u32;
        }
    }
    let rays = probe_rays(sensor, work.iter().zip(&work_plane).map(|(&i, q)| (label[i as usize], q.as_dvec3())));
    let cluster_boxes = cluster_occluders(&clusters, &obj2d, &obj_z);
    let occluders: Vec<Occluder> = if parts.len() == clusters.len() {
        cluster_boxes
    } else {
        parts
            .iter()
            .enumerate()
            .map(|(pid, p)| part_occluder(pid, p, &cluster_boxes, &|i| to_plane(cloud.points[i as usize])))
            .collect()
    };
    let points = parts
        .iter()
        .map(|part| part.indices.iter().map(|&i| to_plane(cloud.points[i as usize]).as_dvec3()).collect())
        .collect();
    let ray_index = RayIndex::new(sensor, &rays);
    ViewParts { parts, points, rays, ray_index, occluders, sensor }
}

/// A part's points for its fit (`own`), and its top when parts stand on it (`above`: each one's
/// base height and points): then the top is where they stand (a wider part on it hides it), and
/// when its own top is not seen, the patch of it under each one's centre joins its points (as
/// many as a thirtieth of them, so that the fit's even subsample keeps them; without it a
/// carrier seen only from the front fits as a thin slab).
pub(crate) fn carrier_points<'a>(
    own: &'a [DVec3],
    above: &[(f64, &[DVec3])],
) -> (std::borrow::Cow<'a, [DVec3]>, Option<f64>) {
    let Some(top_m) = above.iter().map(|(base, _)| *base).reduce(f64::min) else {
        return (own.into(), None);
    };
    // A top seen (a face with something on it) needs no patch.
    let near_top = own.iter().filter(|p| p.z >= top_m - 0.01).count();
    if near_top * 20 >= own.len() {
        return (own.into(), Some(top_m));
    }
    let copies = (own.len() / (30 * above.len())).max(1);
    let mut points = own.to_vec();
    for (base, upper) in above {
        points.extend(stacks::contact_patch(upper, *base, copies));
    }
    (points.into(), Some(top_m))
}

/// Fit a part standing `base_m` above the table (0: on it) on its `points` (plane frame), with
/// the free space of every view in `views` (each with the labels of the part's own points there).
/// `top_m`: the height of its top when a part stands on it (a wider one hides it).
pub(crate) fn fit_part(
    points: &[DVec3],
    base_m: f64,
    top_m: Option<f64>,
    views: &[(Seen<'_>, &[u32])],
    opts: &EstimateOptions,
) -> Option<FitReport> {
    if base_m <= 0.0 {
        return fit_cluster_topped(points, views, top_m, opts);
    }
    // Fitted as standing on its support: the frame moved up onto it.
    let lift = DVec3::Z * base_m;
    let pts: Vec<DVec3> = points.iter().map(|p| *p - lift).collect();
    let lifted: Vec<_> = views.iter().map(|(s, _)| stacks::lifted(s.rays, s.occluders, base_m)).collect();
    let seen: Vec<(Seen<'_>, &[u32])> = views
        .iter()
        .zip(&lifted)
        // The index holds: the rays and the sensor moved up alike keep their azimuths.
        .map(|((s, own), (rays, occluders))| (Seen { sensor: s.sensor - lift, rays, occluders, index: s.index }, *own))
        .collect();
    let mut report = fit_cluster_topped(&pts, &seen, top_m.map(|t| t - base_m), opts)?;
    report.superquadric.center_m.z += base_m;
    Some(report)
}

/// The options' ranges: `decimate` in 1..=64, the height band not empty.
fn check_options(opts: &EstimateOptions) -> Result<()> {
    if opts.decimate == 0 || opts.decimate > 64 {
        return Err(Error::BadOption { name: "decimate", value: opts.decimate.to_string(), message: "must be 1..=64" });
    }
    if opts.min_height_m.partial_cmp(&opts.max_height_m) != Some(std::cmp::Ordering::Less) {
        return Err(Error::BadOption {
            name: "min_height_m",
            value: format!("{} (max {})", opts.min_height_m, opts.max_height_m),
            message: "must be below max_height_m",
        });
    }
    Ok(())
}

/// The estimate of cluster `id` (points `indices`) from its fit in the plane frame, with the
/// superquadric also in the input frame (`plane_from_input` inverted).
pub(crate) fn object_estimate(
    id: usize,
    indices: &[u32],
    report: &FitReport,
    plane_from_input: &DAffine3,
) -> ObjectEstimate {
    let sq_p = report.superquadric;
    let input_from_plane = plane_from_input.inverse();
    let sq_in = Superquadric {
        size_m: sq_p.size_m,
        shape: sq_p.shape,
        center_m: input_from_plane.transform_point3(sq_p.center_m),
        rotation: glam::DQuat::from_mat3(&input_from_plane.matrix3) * sq_p.rotation,
    };
    let top_fit = sq_p.center_m.z + (sq_p.rotation * DVec3::Z).z.abs() * sq_p.size_m[2];
    ObjectEstimate {
        id,
        superquadric: sq_in,
        superquadric_in_plane: sq_p,
        yaw_rad: report.yaw_rad,
        height_m: top_fit,
        points: indices.len(),
        indices: indices.to_vec(),
        rms_m: report.rms_m,
        iterations: report.iterations,
        supported_by: None,
    }
}

/// The fitted parts numbered in part order, those that did not fit dropped; `supported_by`
/// follows the numbering.
fn number_objects(fitted: Vec<Option<ObjectEstimate>>, parts: &[StackPart]) -> Vec<ObjectEstimate> {
    let mut id_of_part = vec![None; parts.len()];
    let mut next = 0;
    for (pid, f) in fitted.iter().enumerate() {
        if f.is_some() {
            id_of_part[pid] = Some(next);
            next += 1;
        }
    }
    let mut objects: Vec<ObjectEstimate> = fitted.into_iter().flatten().collect();
    for (k, o) in objects.iter_mut().enumerate() {
        let pid = id_of_part.iter().position(|&i| i == Some(k));
        o.id = k;
        o.supported_by = pid.and_then(|p| parts[p].below).and_then(|b| id_of_part[b]);
    }
    objects
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::synthetic::{demo_scene, render_cloud};

    #[test]
    fn demo_scene_objects_are_found_and_fitted() {
        let scene = demo_scene();
        let cloud = render_cloud(&scene, 3).expect("cloud");
        let est = estimate_scene(&cloud, &EstimateOptions::default()).expect("estimate");
        assert_eq!(est.objects.len(), scene.objects.len());
        assert!(est.plane.plane.normal.dot(Vec3::Z) > 0.999);
        assert!((est.plane.plane.offset_m + scene.table_height_m as f32).abs() < 0.003);
        for gt in &scene.objects {
            let near = est.nearest(gt.center_m).expect("objects");
            let d = near.superquadric.center_m.distance(gt.center_m);
            assert!(d < 0.02, "centre off by {d} m for {gt:?}: {near:?}");
        }
    }

    #[test]
    fn no_plane_and_no_points_are_errors_and_an_empty_table_is_zero_objects() {
        let mut scene = demo_scene();
        scene.objects.clear();
        let cloud = render_cloud(&scene, 1).expect("cloud");
        let est = estimate_scene(&cloud, &EstimateOptions::default()).expect("estimate");
        assert!(est.objects.is_empty());
        let nan = PointCloud::unorganized(vec![Vec3::NAN; 10], Vec3::ZERO);
        assert!(matches!(estimate_scene(&nan, &EstimateOptions::default()), Err(Error::NoValidPoints { .. })));
        let one = PointCloud::unorganized(vec![Vec3::ONE], Vec3::ZERO);
        assert!(matches!(estimate_scene(&one, &EstimateOptions::default()), Err(Error::TooFewPoints { .. })));
        let mut rng = crate::base::rng::SplitMix64::new(2);
        let blob: Vec<Vec3> =
            (0..5000).map(|_| Vec3::new(rng.normal() as f32, rng.normal() as f32, rng.normal() as f32 + 3.0)).collect();
        let blob = PointCloud::unorganized(blob, Vec3::ZERO);
        assert!(matches!(estimate_scene(&blob, &EstimateOptions::default()), Err(Error::NoPlane { .. })));
    }
}
