#!/usr/bin/env python3
"""Replace the pose-graph stage of a SLAM pipeline with pcl_fuser.

Input: a SLAM export folder with the keyframe scans (scan_*.ply, or *.ply / *.pcd, sorted by
name, each in its sensor frame) and the front end's odometry, one pose per scan in the same order:
a TUM trajectory (default trajectory.tum) or a KITTI pose file (--trajectory poses_kitti.txt, as
KISS-ICP writes; 12 values a line, any extension but .tum). The default method registers the scans
globally (the odometry is not needed: loop closures come for free); `--method icp` refines the
odometry itself (ICP on the pairs it says overlap, RANSAC only for the scans it misplaced; no
learned weights). The result is put into the odometry's world frame at the first scan, so it
replaces the optimised trajectory of the original back end.

Output (in --output): trajectory.tum (refined, original timestamps) or, for KITTI input,
trajectory_kitti.txt (refined, KITTI layout), poses.txt (named poses),
pose_graph.g2o and pose_graph.json (nodes + the measured pair constraints with information
matrices, for an optimiser of your own), and a per-scan report of the correction.

    PYTHONPATH=build/python python3 examples/replace_pose_graph.py slam_export/ --output refined/
"""
import argparse
from pathlib import Path

import numpy as np

import pcl_fuser

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("folder", type=Path)
parser.add_argument("--trajectory", default="trajectory.tum", help="odometry file in the folder")
parser.add_argument("--method", default="fuser+icp", choices=pcl_fuser.available_methods())
parser.add_argument("--voxel", type=float, default=None)
parser.add_argument("--output", type=Path, default=Path("refined"))
args = parser.parse_args()

names, clouds = pcl_fuser.load_scan_folder(args.folder)
kitti = not args.trajectory.lower().endswith(".tum")
if kitti:
    _, odometry = pcl_fuser.read_poses(args.folder / args.trajectory)  # no names: matched by order
else:
    stamps, odometry = pcl_fuser.read_tum(args.folder / args.trajectory)
if len(odometry) != len(clouds):
    raise SystemExit(f"{len(clouds)} scans but {len(odometry)} odometry poses")

initial = odometry if args.method == "icp" else None  # icp refines the odometry; the rest ignore it
result = pcl_fuser.register(clouds, method=args.method, voxel_size=args.voxel, reference=0,
                            initial_poses=initial)
# Result poses map each scan into scan 0; the odometry's pose of scan 0 puts them in its world.
refined = odometry[0] @ result.poses
for i in np.flatnonzero(~result.registered):  # keep the odometry where registration failed
    print(f"{names[i]}: not registered, keeping its odometry pose")
    refined[i] = odometry[i]

print(f"{args.method}: {len(result.edges)} edges, {result.seconds:.2f} s")
for i, name in enumerate(names):
    delta = np.linalg.inv(odometry[i]) @ refined[i]
    angle = np.degrees(np.arccos(np.clip((np.trace(delta[:3, :3]) - 1) / 2, -1, 1)))
    print(f"{name}: corrected by {angle:6.2f} deg, {np.linalg.norm(delta[:3, 3]):.3f} m")

args.output.mkdir(parents=True, exist_ok=True)
if kitti:
    pcl_fuser.write_kitti(args.output / "trajectory_kitti.txt", refined)
else:
    pcl_fuser.write_tum(args.output / "trajectory.tum", refined, stamps)
pcl_fuser.write_poses(args.output / "poses.txt", names, refined)
# The edges are relative (T_ij maps scan j into scan i), so they hold in any world frame.
pcl_fuser.write_poses(args.output / "pose_graph.g2o", names, refined, result.edges)
pcl_fuser.write_poses(args.output / "pose_graph.json", names, refined, result.edges)
print("written to", args.output)
