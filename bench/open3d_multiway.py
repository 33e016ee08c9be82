#!/usr/bin/python3
"""Open3D multiway registration as a benchmark peer (DESIGN section 8, "Fair peer runs").

    open3d_multiway.py [--variant tutorial|spanning-tree] [--voxel M] --out POSES.txt DIR

Open3D 0.16 (Debian's python3-open3d), the multiway-registration tutorial recipe as users run
it, with the global-registration tutorial's FPFH + RANSAC as the pairwise initialisation:
voxel_down_sample, normals (radius 2 voxels), FPFH (radius 5 voxels), for every pair i < j
registration_ransac_based_on_feature_matching (mutual filter, 1.5-voxel threshold, edge-length
and distance checkers, 100000 iterations / 0.999) then point-to-plane ICP (1.5 voxels), and a
PoseGraph optimised by global_optimization (LevenbergMarquardt, max_correspondence_distance =
1.5 voxels, edge_prune_threshold = 0.25, reference_node = 0).

  tutorial       edges between consecutive scans are odometry (uncertain=False) and give the
                 initial poses; all other pairs are loop closures (uncertain=True).
  spanning-tree  the same pairs, initial poses from the maximum spanning tree of the ICP
                 fitness scores, every edge uncertain (so a wrong consecutive edge can be pruned).

The voxel defaults to the project's scale-aware auto voxel (classical/preprocess.cpp, ported
below), so both pipelines see the same resolution. Scans: DIR/*.ply|*.pcd sorted by name (no
ground truth is read). Writes the poses (name + 16 numbers, scan -> scan 0) and prints one JSON
line with the pair count and stage times.
"""
import argparse
import glob
import json
import math
import os
import sys
import time

import numpy as np
import open3d as o3d

reg = o3d.pipelines.registration


def robust_diagonal(pts):
    step = max(1, len(pts) // 20000)
    p = pts[::step]
    p = p[np.isfinite(p).all(axis=1)]
    if len(p) < 2:
        return 0.0
    d2 = 0.0
    for a in range(3):
        v = np.sort(p[:, a])
        lo, hi = len(v) * 2 // 100, min(len(v) - 1, len(v) * 98 // 100)
        d2 += (float(v[hi]) - float(v[lo])) ** 2
    return math.sqrt(d2)


def occupied_voxels(pts, voxel):
    p = pts[np.isfinite(pts).all(axis=1)]
    return len(np.unique(np.floor(p / voxel).astype(np.int64), axis=0))


def auto_voxel(clouds, target_points=5000):
    """Port of pcl_fuser::classical::auto_voxel (same clamps, iterations and rounding)."""
    diags = sorted(d for d in (robust_diagonal(c) for c in clouds) if d > 0)
    if not diags:
        raise ValueError("scans have no spatial extent")
    extent = diags[len(diags) // 2]
    median_scan = sorted(clouds, key=len)[len(clouds) // 2]
    lo, hi = extent / 400.0, extent / 15.0
    v = extent / 80.0
    for _ in range(5):
        f = math.sqrt(max(1, occupied_voxels(median_scan, v)) / float(target_points))
        v = min(max(v * f, lo), hi)
        if abs(f - 1.0) < 0.05:
            break
    mag = 10.0 ** (math.floor(math.log10(v)) - 1)
    return max(mag, round(v / mag) * mag)


def list_scans(folder):
    files = sorted(glob.glob(os.path.join(folder, "*.ply")) + glob.glob(os.path.join(folder, "*.pcd")))
    if len(files) < 2:
        raise SystemExit(f"open3d_multiway: {folder}: need at least 2 .ply/.pcd scans, found {len(files)}")
    return files


def preprocess(pcd, voxel):
    down = pcd.voxel_down_sample(voxel)
    down.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2.0 * voxel, max_nn=30))
    fpfh = reg.compute_fpfh_feature(down, o3d.geometry.KDTreeSearchParamHybrid(radius=5.0 * voxel, max_nn=100))
    return down, fpfh


def pairwise(source, target, fs, ft, voxel):
    """Returns T_target<-source, its information matrix and the ICP fitness."""
    dist = 1.5 * voxel
    ransac = reg.registration_ransac_based_on_feature_matching(
        source, target, fs, ft, True, dist, reg.TransformationEstimationPointToPoint(False), 3,
        [reg.CorrespondenceCheckerBasedOnEdgeLength(0.9), reg.CorrespondenceCheckerBasedOnDistance(dist)],
        reg.RANSACConvergenceCriteria(100000, 0.999))
    icp = reg.registration_icp(source, target, dist, ransac.transformation,
                               reg.TransformationEstimationPointToPlane())
    info = reg.get_information_matrix_from_point_clouds(source, target, dist, icp.transformation)
    return icp.transformation, info, icp.fitness


def spanning_tree_poses(n, results):
    """Maximum spanning tree (Prim from node 0) over the ICP fitness; node pose = scan -> scan 0."""
    poses = [None] * n
    poses[0] = np.eye(4)
    while True:
        best = None
        for (s, t), (T, _, fit) in results.items():
            if (poses[s] is None) != (poses[t] is None) and (best is None or fit > best[0]):
                best = (fit, s, t, T)
        if best is None:
            break
        _, s, t, T = best  # T maps source s into target t: P_s = P_t T
        if poses[t] is not None:
            poses[s] = poses[t] @ T
        else:
            poses[t] = poses[s] @ np.linalg.inv(T)
    return [np.eye(4) if p is None else p for p in poses]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folder")
    ap.add_argument("--out", required=True)
    ap.add_argument("--variant", choices=["tutorial", "spanning-tree"], default="tutorial")
    ap.add_argument("--voxel", type=float, default=0.0, help="metres; 0 = the project's auto voxel")
    args = ap.parse_args(argv)
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)

    files = list_scans(args.folder)
    names = [os.path.splitext(os.path.basename(f))[0] for f in files]
    pcds = [o3d.io.read_point_cloud(f) for f in files]
    for f, p in zip(files, pcds):
        if not p.has_points():
            raise SystemExit(f"open3d_multiway: {f}: no points")
    t0 = time.perf_counter()
    voxel = args.voxel if args.voxel > 0 else auto_voxel([np.asarray(p.points) for p in pcds])
    feats = [preprocess(p, voxel) for p in pcds]
    t_pre = time.perf_counter() - t0

    n = len(pcds)
    results = {}
    for s in range(n):
        for t in range(s + 1, n):
            results[(s, t)] = pairwise(feats[s][0], feats[t][0], feats[s][1], feats[t][1], voxel)
    t_pairs = time.perf_counter() - t0 - t_pre

    graph = reg.PoseGraph()
    if args.variant == "tutorial":
        odometry = np.eye(4)
        graph.nodes.append(reg.PoseGraphNode(odometry))
        for s in range(n):
            for t in range(s + 1, n):
                T, info, _ = results[(s, t)]
                if t == s + 1:
                    odometry = T @ odometry
                    graph.nodes.append(reg.PoseGraphNode(np.linalg.inv(odometry)))
                    graph.edges.append(reg.PoseGraphEdge(s, t, T, info, uncertain=False))
                else:
                    graph.edges.append(reg.PoseGraphEdge(s, t, T, info, uncertain=True))
    else:
        for P in spanning_tree_poses(n, results):
            graph.nodes.append(reg.PoseGraphNode(P))
        for (s, t), (T, info, _) in results.items():
            graph.edges.append(reg.PoseGraphEdge(s, t, T, info, uncertain=True))
    option = reg.GlobalOptimizationOption(max_correspondence_distance=1.5 * voxel,
                                          edge_prune_threshold=0.25, reference_node=0)
    reg.global_optimization(graph, reg.GlobalOptimizationLevenbergMarquardt(),
                            reg.GlobalOptimizationConvergenceCriteria(), option)
    t_opt = time.perf_counter() - t0 - t_pre - t_pairs

    P0inv = np.linalg.inv(np.asarray(graph.nodes[0].pose))
    with open(args.out, "w") as f:
        for name, node in zip(names, graph.nodes):
            T = P0inv @ np.asarray(node.pose)
            f.write(name + " " + " ".join(f"{v:.17g}" for v in T.reshape(-1)) + "\n")
    print(json.dumps({"num_scans": n, "num_pair_registrations": len(results), "variant": args.variant,
                      "voxel": voxel, "seconds": {"preprocess": t_pre, "pairs": t_pairs, "optimize": t_opt,
                                                  "total": time.perf_counter() - t0}}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
