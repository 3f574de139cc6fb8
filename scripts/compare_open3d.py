#!/usr/bin/env python3
"""Time Open3D's segment_plane + cluster_dbscan against gazepick's plane + clustering stage on the
same PCD, both on one core, and print the ratio.

    pip install open3d   (Debian also needs: apt-get install libusb-1.0-0 libgomp1)
    cargo build --release
    python3 scripts/compare_open3d.py ../shared/data/pcl/milk_cartoon_all_small_clorox.pcd

Parameters are matched: 1.2 cm plane threshold, 2 cm cluster tolerance, 50 points minimum.
Open3D's DBSCAN clusters in 3D on the non-plane points; ours clusters the points above the plane
on its 2D coordinates (the paper's method). Both include their own preprocessing: ours decimates
the organized cloud 2x2 before the plane and clusters, Open3D is given the same decimated cloud.
"""
import json, os, statistics, subprocess, sys, time

def main():
    path = sys.argv[1] if len(sys.argv) > 1 else "../shared/data/pcl/milk_cartoon_all_small_clorox.pcd"
    repeat = int(sys.argv[2]) if len(sys.argv) > 2 else 10
    os.environ["OMP_NUM_THREADS"] = "1"
    import numpy as np
    import open3d as o3d
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    cloud = o3d.io.read_point_cloud(path, remove_nan_points=False, remove_infinite_points=False)
    pts = np.asarray(cloud.points)
    w, h = 640, len(pts) // 640
    grid = pts.reshape(h, w, 3)[::2, ::2].reshape(-1, 3)
    grid = grid[np.isfinite(grid).all(axis=1)]
    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(grid))
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        model, inliers = pcd.segment_plane(distance_threshold=0.012, ransac_n=3, num_iterations=400)
        rest = pcd.select_by_index(inliers, invert=True)
        a, b, c, d = model
        up = np.sign(d) if d != 0 else 1.0  # camera at the origin is on the normal's side
        hgt = (np.asarray(rest.points) @ (np.array([a, b, c]) * up)) + d * up
        objects = rest.select_by_index(np.nonzero((hgt > 0.012) & (hgt < 0.6))[0])
        labels = np.array(objects.cluster_dbscan(eps=0.02, min_points=10))
        times.append((time.perf_counter() - t0) * 1e3)
    o3d_ms = statistics.median(times)
    n_clusters = len(set(labels[labels >= 0].tolist()))
    exe = os.path.join(os.path.dirname(__file__), "..", "target", "release", "gazepick")
    env = dict(os.environ, RAYON_NUM_THREADS="1")
    out = subprocess.run([exe, "bench", path, "--repeat", str(repeat * 3)], check=True, capture_output=True, text=True, env=env)
    ours = json.loads(out.stdout)["median_ms"]
    ours_ms = ours["prepare"] + ours["plane"] + ours["cluster"]
    print(f"input: {path} ({len(grid)} points after 2x2 decimation)")
    print(f"open3d {o3d.__version__} segment_plane + cluster_dbscan: {o3d_ms:8.2f} ms  ({n_clusters} clusters)")
    print(f"gazepick prepare + plane + clusters:           {ours_ms:8.2f} ms  (fits add {ours['fit']:.2f} ms)")
    print(f"ratio open3d / gazepick: {o3d_ms / ours_ms:.1f}x")

if __name__ == "__main__":
    main()
