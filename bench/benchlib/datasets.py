"""Benchmark datasets, materialised as section-1 folders (scan_XXX.ply + poses.txt + SOURCE.md).

Names:
  3dmatch_redkitchen_frag6, 3dmatch_toolbox_rgbd_clip10, stanford_bunny
                  the real sets in the shared data folder, used in place (skipped if absent);
  rgbd_every<K>   single-frame scans of 3dmatch_toolbox_rgbd_clip10/raw (frames 8..57), every
                  K-th frame from frame 8 (rgbd_every2 = 25 scans), stride-2 back-projection;
  synth_<N>       N-scan synthetic indoor sequence (fuser_train.synth) with the benchmark seed
                  BENCH_SEED_BASE + N. Training uses seeds below 10^6, so these sequences are
                  never seen in training;
  synthvideo_<N>  the same generator in video mode (a smooth hand-held RGB-D path, adjacent
                  frames overlapping like clip10's raw frames), seed BENCH_SEED_BASE + 10^6 + N:
                  the long frame-rate sequences (60+ scans) that the 50 real raw frames cannot give;
  synthfrag_<N>   N fused fragments of a slow scanning clip, like 3DMatch's (fuser_train.synth
                  --mode scan --frame-gap 1.0 2.5 --fragment-frames 8 20: each scan 8-20 depth
                  frames over 1-2 s), seed BENCH_SEED_BASE + 4 * 10^6 + N;
  lidar_<N>       N keyframes of a 32-beam spinning LiDAR driving down a synthetic street
                  (fuser_train.lidar, 1.5-4 m apart), seed BENCH_SEED_BASE + 2 * 10^6 + N;
  lidarloop_<N>   the same, out and back in the other lane (loop closures), seed + 3 * 10^6.
"""
import os
import re
import subprocess
import sys
from dataclasses import dataclass

BENCH_SEED_BASE = 900_000_000
VIDEO_SEED_OFFSET = 1_000_000
# synth<variant>_<N>: seed offset and generator options
SYNTH_VARIANTS = {"": (0, []), "video": (VIDEO_SEED_OFFSET, ["--mode", "video"]),
                  "frag": (4_000_000, ["--mode", "scan", "--frame-gap", "1.0", "2.5", "--fragment-frames", "8", "20"])}
LIDAR_SEED_OFFSET = {"lidar": 2_000_000, "lidarloop": 3_000_000}
REAL_SETS = ("3dmatch_redkitchen_frag6", "3dmatch_toolbox_rgbd_clip10", "stanford_bunny")
RGBD_FRAMES = range(8, 58)  # the 50 raw frames of the clip


@dataclass
class Dataset:
    name: str
    kind: str            # real | rgbd | synthetic
    path: str = ""       # folder, "" when skipped
    num_scans: int = 0
    note: str = ""       # provenance, or why it was skipped


def _count_scans(folder):
    return sum(1 for f in os.listdir(folder) if f.endswith((".ply", ".pcd")))


def _ready(folder):
    return os.path.isfile(os.path.join(folder, "poses.txt")) and os.path.isfile(os.path.join(folder, "SOURCE.md"))


def synth_seed(n):
    return BENCH_SEED_BASE + int(n)


def prepare(name, shared_data, work_dir, repo_root, python="/usr/bin/python3"):
    """Returns a Dataset; generated sets are written under work_dir/<name> (reused if present)."""
    if name in REAL_SETS:
        folder = os.path.join(shared_data, name)
        if not os.path.isfile(os.path.join(folder, "poses.txt")):
            return Dataset(name, "real", note=f"skipped: {folder} not found")
        return Dataset(name, "real", folder, _count_scans(folder), f"real data, {folder}")
    m = re.fullmatch(r"rgbd_every(\d+)", name)
    if m:
        k = int(m.group(1))
        raw = os.path.join(shared_data, "3dmatch_toolbox_rgbd_clip10", "raw")
        if k < 1 or not os.path.isdir(raw):
            return Dataset(name, "rgbd", note=f"skipped: {raw} not found" if k >= 1 else "skipped: K must be >= 1")
        frames = list(RGBD_FRAMES)[::k]
        folder = os.path.join(work_dir, name)
        if not _ready(folder):
            # The raw pose.txt rotations are orthonormal to ~1e-4 only; as for the shared clip10
            # folder, they are projected onto SO(3) (otherwise RE of near-perfect poses depends on
            # the arccos / atan2 formula by up to ~0.08 deg).
            code = ("import sys, numpy as np; from fuser_train.data import load_3dmatch_rgbd, save_folder, project_rotation;"
                    "frames=[int(f) for f in sys.argv[2].split(',')];"
                    "seq=load_3dmatch_rgbd(sys.argv[1], frames=frames, stride=2);"
                    "seq.poses=np.stack([project_rotation(T) for T in seq.poses]);"
                    "save_folder(seq, sys.argv[3], '# ' + sys.argv[4] + '\\n- Origin: single RGB-D frames '"
                    " + sys.argv[2] + ' of ' + sys.argv[1] + ' (fuser_train.data.load_3dmatch_rgbd, stride 2, 0<z<6 m; rotations projected onto SO(3)).\\n"
                    "- Names: scan_XXX in frame order; poses.txt = camera -> world from frame-*.pose.txt.\\n')")
            _run_python(python, repo_root, ["-c", code, raw, ",".join(map(str, frames)), folder, name])
        return Dataset(name, "rgbd", folder, len(frames), f"3DMatch toolbox RGB-D frames {frames[0]}..{frames[-1]} every {k}")
    m = re.fullmatch(r"synth(video|frag)?_(\d+)", name)
    if m:
        n = int(m.group(2))
        offset, options = SYNTH_VARIANTS[m.group(1) or ""]
        return _generated(name, n, python, repo_root, work_dir, "fuser_train.synth",
                          ["--seed", str(synth_seed(n) + offset), "--scans", str(n), *options])
    m = re.fullmatch(r"(lidar|lidarloop)_(\d+)", name)
    if m:
        n = int(m.group(2))
        return _generated(name, n, python, repo_root, work_dir, "fuser_train.lidar",
                          ["--seed", str(synth_seed(n) + LIDAR_SEED_OFFSET[m.group(1)]), "--scans", str(n),
                           "--mode", "loop" if m.group(1) == "lidarloop" else "drive"])
    raise ValueError(f"unknown dataset '{name}' (known: {', '.join(REAL_SETS)}, rgbd_every<K>, synth_<N>, "
                     "synthvideo_<N>, synthfrag_<N>, lidar_<N>, lidarloop_<N>)")


def _generated(name, n, python, repo_root, work_dir, module, args):
    """A sequence written by a training-package generator (`python -m module args --out DIR`)."""
    if n < 2:
        return Dataset(name, "synthetic", note="skipped: need at least 2 scans")
    folder = os.path.join(work_dir, name)
    if not _ready(folder):
        _run_python(python, repo_root, ["-m", module, *args, "--out", folder])
    return Dataset(name, "synthetic", folder, n, " ".join([module, *args]))


def _run_python(python, repo_root, args):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.path.join(repo_root, "training") + os.pathsep + env.get("PYTHONPATH", "")
    r = subprocess.run([python] + args, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    if r.returncode != 0:
        sys.stderr.write(r.stdout)
        raise RuntimeError(f"dataset generation failed: {python} {' '.join(args[:2])} ... (exit {r.returncode})")
