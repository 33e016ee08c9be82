#!/usr/bin/env python3
"""Register a folder of scans with the pcl_fuser Python module and write the poses.

    PYTHONPATH=build/python python3 examples/register.py ../shared/data/3dmatch_toolbox_rgbd_clip10 \
        --method classical-full --voxel 0.05 --output /tmp/poses.txt

If the folder has a poses.txt ground truth, the result is also scored against it. With
`--method icp --init odometry.txt` the poses you already have are refined instead.
"""
import argparse
from pathlib import Path

import pcl_fuser

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("folder", type=Path)
parser.add_argument("--method", default="fuser+icp", choices=pcl_fuser.available_methods())
parser.add_argument("--voxel", type=float, default=None, help="front-end voxel (m)")
parser.add_argument("--init", type=Path, help="poses to refine (method icp), matched by scan name")
parser.add_argument("--output", type=Path, default=Path("poses.txt"))
args = parser.parse_args()

names, clouds = pcl_fuser.load_scan_folder(args.folder)
print(f"{len(clouds)} scans, {sum(len(c) for c in clouds)} points")


def poses_by_name(path):
    """The poses of a pose file in the order of the scans (names with or without .ply)."""
    file_names, poses = pcl_fuser.read_poses(path)
    missing = [n for n in names if n not in file_names and n + ".ply" not in file_names]
    if missing:
        raise SystemExit(f"{path}: no pose for scan {missing[0]}")
    return poses[[file_names.index(n) if n in file_names else file_names.index(n + ".ply") for n in names]]


initial = poses_by_name(args.init) if args.init else None
result = pcl_fuser.register(clouds, method=args.method, voxel_size=args.voxel, initial_poses=initial,
                            progress=lambda stage, f: print(f"  {stage}: {100 * f:.0f}%", end="\r"))
print(f"\nconverged: {result.converged} in {result.seconds:.2f} s, "
      f"{len(result.edges)} edges, {result.num_pairs} pairwise registrations")
for w in result.warnings:
    print("warning:", w)

pcl_fuser.write_poses(args.output, names, result.poses)
print("poses written to", args.output)

gt_file = args.folder / "poses.txt"
if gt_file.exists():
    report = pcl_fuser.evaluate(result.poses, poses_by_name(gt_file), clouds)
    a = report["all"]
    print(f"RR {a['rr']:.1f}%  mean RE {a['mean_re_deg']:.2f} deg  mean TE {a['mean_te_m']:.3f} m")
