//! One robot view cut into the objects on the table: the decimated points the plane and the
//! clusters are found on, the table's outline, each cluster's box for the visibility of rim
//! probes, and the clusters' stack parts. [`crate::robot::estimate`] runs these on one frame,
//! [`crate::robot::fusion`] on every view of a moving robot.

use glam::{DVec2, DVec3, Vec2, Vec3};

use crate::base::cloud::PointCloud;
use crate::robot::cluster::{euclidean_clusters, ClusterOptions};
use crate::robot::hull::{convex_hull, within_convex};
use crate::robot::probes::Occluder;
use crate::robot::stacks::{self, StackOptions};

/// Indices of the finite points the plane and the clusters are found on: every `decimate`-th row
/// and column of an organised cloud, every point of an unorganised one.
pub(crate) fn decimated_valid(cloud: &PointCloud, decimate: u32) -> Vec<u32> {
    let organized = cloud.height > 1 && (cloud.width as usize * cloud.height as usize) == cloud.points.len();
    let width = cloud.width as usize;
    if organized {
        let step = decimate as usize;
        (0..cloud.height as usize)
            .step_by(step)
            .flat_map(|row| (0..width).step_by(step).map(move |col| (row * width + col) as u32))
            .filter(|&i| cloud.points[i as usize].is_finite())
            .collect()
    } else {
        (0..cloud.points.len() as u32).filter(|&i| cloud.points[i as usize].is_finite()).collect()
    }
}

/// The table's outline (plane frame, counter-clockwise): the convex hull of the large connected
/// patches of plane inliers. Walls that cut the plane's height elsewhere leave thin strips that
/// must not widen it, while a tall object in front can split the visible table in two (its
/// occlusion shadow reaches past the far edge), and both halves are the table.
pub(crate) fn table_hull(table_2d: &[Vec2]) -> Vec<DVec2> {
    let stride = (table_2d.len() / 2500).max(1);
    let sub: Vec<Vec2> = table_2d.iter().step_by(stride).copied().collect();
    let patch_opts = ClusterOptions { tolerance_m: 0.06, min_points: 1, max_points: usize::MAX };
    let patches = euclidean_clusters(&sub, &patch_opts);
    let largest = patches.iter().map(Vec::len).max().unwrap_or(0);
    let keep = (largest / 5).max(20);
    let pts: Vec<DVec2> = patches
        .iter()
        .filter(|p| p.len() >= keep)
        .flat_map(|p| p.iter().map(|&i| sub[i as usize].as_dvec2()))
        .collect();
    convex_hull(&pts)
}

/// Whether `p` lies inside `hull` or within `margin_m` of its outline (always, without a hull).
pub(crate) fn on_table(hull: &[DVec2], p: DVec2, margin_m: f64) -> bool {
    hull.len() < 3 || within_convex(hull, p, margin_m)
}

/// Each cluster's footprint box and top (plane frame), for the visibility of the others' rim
/// probes.
pub(crate) fn cluster_occluders(clusters: &[Vec<u32>], points_2d: &[Vec2], heights_m: &[f32]) -> Vec<Occluder> {
    clusters
        .iter()
        .enumerate()
        .map(|(cid, c)| {
            let (lo, hi, top) = c.iter().fold(
                (Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY), 0.0f32),
                |(lo, hi, top), &i| {
                    (lo.min(points_2d[i as usize]), hi.max(points_2d[i as usize]), top.max(heights_m[i as usize]))
                },
            );
            Occluder { label: cid as u32, lo: lo.as_dvec2(), hi: hi.as_dvec2(), top_m: top as f64 }
        })
        .collect()
}

/// One part of a cluster: the whole cluster on the table, or one level of a stack.
#[derive(Debug)]
pub(crate) struct StackPart {
    /// Full-resolution point indices.
    pub(crate) indices: Vec<u32>,
    /// Height of its support above the table, m.
    pub(crate) base_m: f64,
    /// The part it stands on.
    pub(crate) below: Option<usize>,
    /// The cluster it came from.
    pub(crate) cluster: usize,
}

/// Each cluster's members split into parts ([`stacks::split_cluster`]), in cluster order;
/// `plane_point` maps a cloud index to the plane frame.
pub(crate) fn split_stacks(
    members: &[Vec<u32>],
    plane_point: &dyn Fn(u32) -> DVec3,
    sight: &stacks::Sight<'_>,
    opts: &StackOptions,
) -> Vec<StackPart> {
    let mut parts = Vec::with_capacity(members.len());
    for (cid, m) in members.iter().enumerate() {
        let split = if opts.enabled {
            let pts: Vec<DVec3> = m.iter().map(|&i| plane_point(i)).collect();
            stacks::split_cluster(&pts, sight, opts)
        } else {
            Vec::new()
        };
        if split.len() <= 1 {
            parts.push(StackPart { indices: m.clone(), base_m: 0.0, below: None, cluster: cid });
            continue;
        }
        let first = parts.len();
        for p in split {
            let indices = p.members.iter().map(|&k| m[k]).collect();
            parts.push(StackPart { indices, base_m: p.base_m, below: p.below.map(|b| first + b), cluster: cid });
        }
    }
    parts
}

/// The occluder of part `pid`: its cluster's box when the cluster is whole, else the box and top
/// of its own points (plane frame, `plane_point`).
pub(crate) fn part_occluder(
    pid: usize,
    part: &StackPart,
    clusters: &[Occluder],
    plane_point: &dyn Fn(u32) -> Vec3,
) -> Occluder {
    let whole = part.base_m == 0.0 && part.below.is_none();
    match clusters.get(part.cluster) {
        Some(c) if whole => Occluder { label: pid as u32, ..*c },
        _ => {
            let (lo, hi, top) = part
                .indices
                .iter()
                .map(|&i| plane_point(i))
                .fold((Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY), 0.0f32), |(lo, hi, top), p| {
                    (lo.min(p.truncate()), hi.max(p.truncate()), top.max(p.z))
                });
            Occluder { label: pid as u32, lo: lo.as_dvec2(), hi: hi.as_dvec2(), top_m: f64::from(top) }
        }
    }
}
