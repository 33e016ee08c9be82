"""The benchmarked methods and the command line each runs (every one a separate process, so its
wall time, CPU time and peak RSS are its own, file reading included).

  identity              every scan keeps its sensor frame (the baseline; no process)
  odometry              a drifting odometry from the ground truth (benchlib/odometry.py; no process)
  fuser, fuser-df, fuser+icp, classical-full, classical-sparse
                        fuser_align --method <name>
  fuser-df+icp          fuser_align --method fuser+icp --surrogate <surrogate>: ICP from the
                        FUSER-DF layout instead of FUSER's
  icp                   fuser_align --method icp --init <the odometry baseline's poses>
  icp-gaps              the same with every 4th initial pose missing (a scan the file does not
                        name: icp places it by FPFH + RANSAC)
  icp-gt                fuser_align --method icp --init <the ground truth>: the ceiling of
                        registration that verifies a layout by ICP
  open3d-tutorial       bench/open3d_multiway.py --variant tutorial (Open3D's multiway recipe)
  open3d-spanning-tree  bench/open3d_multiway.py --variant spanning-tree (same pairs, MST init)
  pcl-lum               bench_pcl_lum: pcl::registration::LUM on the classical pairwise edges
"""
import json
import os
import re

from . import odometry

ALL_METHODS = ("identity", "odometry", "fuser", "fuser-df", "fuser+icp", "fuser-df+icp", "classical-full", "classical-sparse",
               "icp", "icp-gaps", "icp-gt", "open3d-tutorial", "open3d-spanning-tree", "pcl-lum")
BASELINES = ("identity", "odometry")  # poses written directly, no process
ALIGN_METHODS = ("fuser", "fuser-df", "fuser+icp", "fuser-df+icp", "classical-full", "classical-sparse", "icp", "icp-gaps", "icp-gt")
GAP_EVERY = 4  # icp-gaps: scans 3, 7, 11, ... have no initial pose
FUSER_METHODS = ("fuser", "fuser-df", "fuser+icp", "fuser-df+icp")
# Methods that register all N(N-1)/2 pairs: their cost grows quadratically.
ALL_PAIRS_METHODS = ("classical-full", "open3d-tutorial", "open3d-spanning-tree", "pcl-lum")


class Models:
    """The prior / surrogate files the FUSER methods run with, and whether they are trained."""

    def __init__(self, prior, surrogate, trained, label):
        self.prior, self.surrogate, self.trained, self.label = prior, surrogate, trained, label


def command(method, data_dir, pred_path, ctx):
    """The command line of `method`, or None for a baseline. ctx: build dir, threads, models, python."""
    bin_dir, threads = ctx["bin_dir"], str(ctx["threads"])
    if method in ALIGN_METHODS:
        cmd = [os.path.join(bin_dir, "fuser_align"), "--method", {"icp-gaps": "icp", "icp-gt": "icp", "fuser-df+icp": "fuser+icp"}.get(method, method), "--threads", threads,
               "--out", pred_path]
        if method in ("icp", "icp-gaps", "icp-gt"):
            init = pred_path + ".init.txt"
            odometry.write_drifted(data_dir, scan_names(data_dir), init,
                                   missing_every=GAP_EVERY if method == "icp-gaps" else 0,
                                   exact=method == "icp-gt")
            cmd += ["--init", init]
        if method in FUSER_METHODS:
            cmd += ["--model", ctx["models"].prior]
            if method in ("fuser-df", "fuser-df+icp"):
                cmd += ["--surrogate", ctx["models"].surrogate]
        return cmd + [data_dir]
    if method.startswith("open3d-"):
        return [ctx["python"], os.path.join(ctx["bench_dir"], "open3d_multiway.py"),
                "--variant", method[len("open3d-"):], "--out", pred_path, data_dir]
    if method == "pcl-lum":
        return [os.path.join(bin_dir, "bench_pcl_lum"), "--threads", threads, "--out", pred_path, data_dir]
    if method in BASELINES:
        return None
    raise ValueError(f"unknown method '{method}' (known: {', '.join(ALL_METHODS)})")


def env_for(method, threads):
    env = dict(os.environ)
    env["OMP_NUM_THREADS"] = str(threads)  # Open3D's and PCL's OpenMP loops
    return env


_ALIGN_LINE = re.compile(r"^method \S+: (\d+) scans, (\d+) pairwise registrations, ([0-9.eE+-]+) s$", re.M)


def parse_output(method, stdout_text):
    """What the method reports about itself: pair registrations and its own registration time."""
    if method in ALIGN_METHODS:
        m = _ALIGN_LINE.search(stdout_text)
        if m:
            return {"num_pair_registrations": int(m.group(2)), "internal_seconds": float(m.group(3))}
        return {}
    for line in reversed(stdout_text.strip().splitlines()):
        try:
            j = json.loads(line)
        except ValueError:
            continue
        return {"num_pair_registrations": j.get("num_pair_registrations"),
                "internal_seconds": j.get("seconds", {}).get("total"), "details": j}
    return {}


def scan_names(folder):
    return sorted(os.path.splitext(f)[0] for f in os.listdir(folder) if f.endswith((".ply", ".pcd")))


def write_baseline(method, data_dir, path):
    """identity: every scan at the identity; odometry: the drifted chain of benchlib/odometry.py."""
    names = scan_names(data_dir)
    if method == "odometry":
        odometry.write_drifted(data_dir, names, path)
        return
    with open(path, "w") as f:
        for name in names:
            f.write(name + " 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n")
