//! Full-resolution cluster membership: the clusters are found on decimated points, and every
//! valid point of the full cloud then joins the cluster of the nearest decimated cluster point
//! within the clustering tolerance, through a grid over the table plane.

use glam::Vec2;

use crate::robot::cluster::floor_i32;

/// Side of the sub-cells that thin the grid, m: side walls stack hundreds of points on one
/// footprint cell, so one point per 3 mm sub-cell and cluster is kept, which changes the tolerance
/// test by at most 4 mm and keeps lookups short.
const SUB_CELL_M: f32 = 0.003;

/// Dense cell indices up to this many cells (objects spread over 80 m at 2 cm); past it a sorted
/// list with binary search.
const MAX_DENSE_CELLS: i64 = 16_000_000;

/// The clusters' points on a grid of cells of side `tolerance_m` (plane frame, 2D).
pub(crate) struct ClusterIndex {
    tolerance_m: f32,
    /// `(cell, cluster, point)`, sorted by cell.
    grid: Vec<((i32, i32), u32, Vec2)>,
    /// Dense layout: the first cell, the cell counts, and each cell's start in `grid` (empty when
    /// sparse).
    first_cell: (i32, i32),
    cells: (i64, i64),
    cell_start: Vec<u32>,
}

impl ClusterIndex {
    /// Index `clusters` (indices into `points_2d`) with cells of `tolerance_m`.
    pub(crate) fn new(clusters: &[Vec<u32>], points_2d: &[Vec2], tolerance_m: f32) -> Self {
        let key = |p: Vec2| (floor_i32(p.x / tolerance_m), floor_i32(p.y / tolerance_m));
        let fine = |p: Vec2| (floor_i32(p.x / SUB_CELL_M), floor_i32(p.y / SUB_CELL_M));
        type Keyed = ((i32, i32), (i32, i32), u32, Vec2); // (cell, sub-cell, cluster, point)
        let mut keyed: Vec<Keyed> = Vec::new();
        for (cid, c) in clusters.iter().enumerate() {
            for &i in c {
                let p = points_2d[i as usize];
                keyed.push((key(p), fine(p), cid as u32, p));
            }
        }
        keyed.sort_unstable_by_key(|k| (k.0, k.1, k.2));
        keyed.dedup_by(|a, b| a.0 == b.0 && a.1 == b.1 && a.2 == b.2);
        let grid: Vec<((i32, i32), u32, Vec2)> = keyed.into_iter().map(|(k, _, c, p)| (k, c, p)).collect();
        let (kmin, kmax) = grid.iter().fold(((i32::MAX, i32::MAX), (i32::MIN, i32::MIN)), |(lo, hi), g| {
            ((lo.0.min(g.0 .0), lo.1.min(g.0 .1)), (hi.0.max(g.0 .0), hi.1.max(g.0 .1)))
        });
        let nx = (kmax.0 as i64 - kmin.0 as i64 + 1).max(0);
        let ny = (kmax.1 as i64 - kmin.1 as i64 + 1).max(0);
        let mut index = Self { tolerance_m, grid, first_cell: kmin, cells: (nx, ny), cell_start: Vec::new() };
        if !index.grid.is_empty() && nx * ny <= MAX_DENSE_CELLS {
            index.make_dense();
        }
        index
    }

    /// Sort the grid by dense cell index and count each cell's points (a prefix sum), so each
    /// lookup is an array access rather than a binary search.
    fn make_dense(&mut self) {
        let (nx, ny) = self.cells;
        let mut grid = std::mem::take(&mut self.grid);
        grid.sort_by_key(|g| self.linear(g.0).unwrap_or(usize::MAX));
        let mut cell_start = vec![0u32; (nx * ny) as usize + 1];
        for g in &grid {
            if let Some(l) = self.linear(g.0) {
                cell_start[l + 1] += 1;
            }
        }
        for l in 0..(nx * ny) as usize {
            cell_start[l + 1] += cell_start[l];
        }
        self.grid = grid;
        self.cell_start = cell_start;
    }

    fn key(&self, p: Vec2) -> (i32, i32) {
        (floor_i32(p.x / self.tolerance_m), floor_i32(p.y / self.tolerance_m))
    }

    /// The dense index of cell `k` (`None` outside the clusters' bounding box).
    fn linear(&self, k: (i32, i32)) -> Option<usize> {
        let (nx, ny) = self.cells;
        let (x, y) = (k.0 as i64 - self.first_cell.0 as i64, k.1 as i64 - self.first_cell.1 as i64);
        (x >= 0 && y >= 0 && x < nx && y < ny).then(|| (y * nx + x) as usize)
    }

    /// The grid entries of cell `k`.
    fn cell(&self, k: (i32, i32)) -> &[((i32, i32), u32, Vec2)] {
        let range = if !self.cell_start.is_empty() {
            self.linear(k).map_or(0..0, |l| self.cell_start[l] as usize..self.cell_start[l + 1] as usize)
        } else {
            let start = self.grid.partition_point(|g| g.0 < k);
            start..start + self.grid[start..].iter().take_while(|g| g.0 == k).count()
        };
        &self.grid[range]
    }

    /// The cluster of a point `p` of the plane (2D): the first cluster point within tolerance.
    /// Different clusters hold no pair within tolerance, so the first one found decides; the
    /// point's own cell is searched first.
    pub(crate) fn cluster_of(&self, p: Vec2) -> Option<u32> {
        let k = self.key(p);
        let tol2 = self.tolerance_m * self.tolerance_m;
        for (dx, dy) in [(0, 0), (-1, 0), (1, 0), (0, -1), (0, 1), (-1, -1), (1, -1), (-1, 1), (1, 1)] {
            if let Some(g) = self.cell((k.0 + dx, k.1 + dy)).iter().find(|g| g.2.distance_squared(p) <= tol2) {
                return Some(g.1);
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_join_the_cluster_within_tolerance_dense_or_sparse() {
        let pts = vec![Vec2::new(0.0, 0.0), Vec2::new(0.01, 0.0), Vec2::new(1.0, 1.0), Vec2::new(1000.0, 1000.0)];
        let near = ClusterIndex::new(&[vec![0, 1], vec![2]], &pts, 0.02);
        assert!(!near.cell_start.is_empty(), "a small box is indexed densely");
        assert_eq!(near.cluster_of(Vec2::new(0.025, 0.0)), Some(0));
        assert_eq!(near.cluster_of(Vec2::new(1.0, 0.985)), Some(1));
        assert_eq!(near.cluster_of(Vec2::new(0.5, 0.5)), None);
        // Clusters 1.4 km apart at 2 cm: 2.5e9 cells, so the sorted list answers.
        let far = ClusterIndex::new(&[vec![0, 1], vec![3]], &pts, 0.02);
        assert!(far.cell_start.is_empty());
        assert_eq!(far.cluster_of(Vec2::new(999.99, 1000.01)), Some(1));
        assert_eq!(far.cluster_of(Vec2::new(-0.015, 0.0)), Some(0));
        assert_eq!(far.cluster_of(Vec2::new(500.0, 0.0)), None);
    }
}
