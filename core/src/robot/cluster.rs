//! Euclidean clustering of object points on the table plane's 2D coordinates (paper §4.1).
//!
//! Two points belong to one cluster when a chain of points links them with steps no longer than
//! `tolerance_m`, measured on the plane. A grid of square cells of side `tolerance_m / sqrt 2` makes
//! this linear-time: all points of a cell are within tolerance of each other, so clustering reduces to
//! linking neighbouring cells that hold a close pair. Cells are kept sorted by key, so the result
//! never depends on hash order.

use glam::Vec2;

/// Clustering options.
#[derive(Debug, Clone)]
pub struct ClusterOptions {
    /// Largest gap inside one object, m (PCL's tabletop tutorial uses 2 cm).
    pub tolerance_m: f32,
    /// Smaller clusters are noise.
    pub min_points: usize,
    /// Larger clusters are not objects (a wall, a person).
    pub max_points: usize,
}

impl Default for ClusterOptions {
    fn default() -> Self {
        Self { tolerance_m: 0.02, min_points: 50, max_points: 1_000_000 }
    }
}

/// Cluster `points` (2D, m; non-finite points are skipped). Returns the clusters as index lists
/// into `points`, each sorted ascending; clusters ordered by their centroid's `x`, then `y`.
pub fn euclidean_clusters(points: &[Vec2], opts: &ClusterOptions) -> Vec<Vec<u32>> {
    let tol = opts.tolerance_m;
    if !(tol.is_finite() && tol > 0.0) {
        return Vec::new();
    }
    let cell = tol / std::f32::consts::SQRT_2;
    let key_of = |p: Vec2| -> (i32, i32) { (floor_i32(p.x / cell), floor_i32(p.y / cell)) };
    let mut keyed: Vec<((i32, i32), u32)> = (0..points.len() as u32)
        .filter(|&i| points[i as usize].is_finite())
        .map(|i| (key_of(points[i as usize]), i))
        .collect();
    keyed.sort_unstable();
    let order: Vec<u32> = keyed.iter().map(|&(_, i)| i).collect();
    // Runs of equal keys are the cells.
    let mut cells: Vec<((i32, i32), std::ops::Range<usize>)> = Vec::new();
    let mut start = 0;
    for i in 1..=keyed.len() {
        if i == keyed.len() || keyed[i].0 != keyed[start].0 {
            cells.push((keyed[start].0, start..i));
            start = i;
        }
    }
    let find_cell = |k: (i32, i32)| cells.binary_search_by(|(ck, _)| ck.cmp(&k)).ok();
    // Bounding box per cell: most cell pairs are decided by their boxes alone.
    let boxes: Vec<(Vec2, Vec2)> = cells
        .iter()
        .map(|(_, r)| {
            order[r.clone()]
                .iter()
                .fold((Vec2::splat(f32::INFINITY), Vec2::splat(f32::NEG_INFINITY)), |(lo, hi), &i| {
                    (lo.min(points[i as usize]), hi.max(points[i as usize]))
                })
        })
        .collect();
    let mut parent: Vec<usize> = (0..cells.len()).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    let tol2 = tol * tol;
    for (ci, (k, range)) in cells.iter().enumerate() {
        // Cells within tolerance lie at most two cells away (cell side = tol / sqrt 2).
        for dx in -2..=2i32 {
            for dy in -2..=2i32 {
                if (dx, dy) <= (0, 0) {
                    continue; // each unordered pair once
                }
                let Some(cj) = find_cell((k.0 + dx, k.1 + dy)) else {
                    continue;
                };
                if root(&mut parent, ci) == root(&mut parent, cj) {
                    continue;
                }
                let other = &cells[cj].1;
                let (alo, ahi) = boxes[ci];
                let (blo, bhi) = boxes[cj];
                let gap = (blo - ahi).max(alo - bhi).max(Vec2::ZERO);
                if gap.length_squared() > tol2 {
                    continue;
                }
                let span = ahi.max(bhi) - alo.min(blo);
                let close = span.length_squared() <= tol2
                    || order[range.clone()].iter().any(|&a| {
                        order[other.clone()]
                            .iter()
                            .any(|&b| points[a as usize].distance_squared(points[b as usize]) <= tol2)
                    });
                if close {
                    let (ra, rb) = (root(&mut parent, ci), root(&mut parent, cj));
                    parent[ra.max(rb)] = ra.min(rb);
                }
            }
        }
    }
    let mut groups: Vec<Vec<u32>> = Vec::new();
    let mut group_of_root = vec![usize::MAX; cells.len()];
    for ci in 0..cells.len() {
        let r = root(&mut parent, ci);
        if group_of_root[r] == usize::MAX {
            group_of_root[r] = groups.len();
            groups.push(Vec::new());
        }
        groups[group_of_root[r]].extend_from_slice(&order[cells[ci].1.clone()]);
    }
    let mut clusters: Vec<(Vec2, Vec<u32>)> = groups
        .into_iter()
        .filter(|g| g.len() >= opts.min_points && g.len() <= opts.max_points)
        .map(|mut g| {
            g.sort_unstable();
            let c = g.iter().map(|&i| points[i as usize]).sum::<Vec2>() / g.len() as f32;
            (c, g)
        })
        .collect();
    clusters.sort_by(|a, b| a.0.x.total_cmp(&b.0.x).then(a.0.y.total_cmp(&b.0.y)).then(a.1[0].cmp(&b.1[0])));
    clusters.into_iter().map(|(_, g)| g).collect()
}

/// `x.floor() as i32` without a libm call (x86-64's baseline has no SSE4.1 `roundss`, and the
/// grid keys are computed for every point). Saturates like `as`.
pub(crate) fn floor_i32(x: f32) -> i32 {
    let i = x as i32;
    if (i as f32) > x {
        i - 1
    } else {
        i
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::rng::SplitMix64;

    fn blob(rng: &mut SplitMix64, c: Vec2, r: f32, n: usize) -> Vec<Vec2> {
        (0..n).map(|_| c + Vec2::new(rng.uniform(-1.0, 1.0) as f32, rng.uniform(-1.0, 1.0) as f32) * r).collect()
    }

    #[test]
    fn separates_blobs_drops_noise_and_orders_by_x() {
        let mut rng = SplitMix64::new(9);
        let mut pts = blob(&mut rng, Vec2::new(0.5, 0.0), 0.04, 400);
        pts.extend(blob(&mut rng, Vec2::new(0.0, 0.0), 0.04, 300));
        pts.extend(blob(&mut rng, Vec2::new(0.0, 0.2), 0.03, 200));
        pts.push(Vec2::new(2.0, 2.0)); // isolated noise
        pts.push(Vec2::NAN);
        let c = euclidean_clusters(&pts, &ClusterOptions::default());
        assert_eq!(c.len(), 3);
        assert_eq!(c.iter().map(Vec::len).collect::<Vec<_>>(), vec![300, 200, 400]);
        assert!(c[0].iter().all(|&i| (300..700).contains(&(i as usize))));
    }

    #[test]
    fn floor_i32_matches_floor() {
        for x in [-2.5f32, -2.0, -1.0001, -0.5, -0.0, 0.0, 0.3, 1.0, 1.9999, 1e6, -1e6] {
            assert_eq!(floor_i32(x), x.floor() as i32, "{x}");
        }
        assert_eq!(floor_i32(f32::NAN), 0);
    }

    #[test]
    fn gap_just_above_and_below_tolerance() {
        let line = |x0: f32, n: usize| (0..n).map(move |i| Vec2::new(x0 + i as f32 * 0.005, 0.0));
        let opts = ClusterOptions { min_points: 1, ..Default::default() };
        let joined: Vec<Vec2> = line(0.0, 10).chain(line(0.045 + 0.019, 10)).collect();
        assert_eq!(euclidean_clusters(&joined, &opts).len(), 1);
        let split: Vec<Vec2> = line(0.0, 10).chain(line(0.045 + 0.021, 10)).collect();
        assert_eq!(euclidean_clusters(&split, &opts).len(), 2);
        assert!(euclidean_clusters(&[], &opts).is_empty());
    }
}
