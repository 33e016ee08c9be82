#!/usr/bin/python3
"""C++ FUSER engine vs the PyTorch model: the same weights, the same scans, the same thread count.

    bench/engine_vs_pytorch.py [--threads 1] [--scans 10,30] [--model models/fuser_small_prior.safetensors]
                               [--repeats 3] [--out FILE.md] [--note TEXT]

C++: `pcl_fuser.Registration(method="fuser", threads=T, model=W).register(clouds)` from the
Python module of a CMake build (`--python-dir`, default build-integration/python), timed around
the call. PyTorch: `fuser_train` (`load_model`, eval mode, `torch.no_grad`,
`torch.set_num_threads(T)`), timed over `batch_from_clouds` (voxelisation and kernel maps) plus
`model(batch)`. Both sides include voxelisation; model loading is excluded on both (the
Registration loads its model on the first call, which is the warm-up). Every side runs once to
warm up, then `--repeats` rounds of one C++ and one PyTorch run each (interleaved, so a change in
the machine's load hits both alike); the table gives the medians.

The C++ call also does what `fuser` adds around Fuser::predict: non-finite filtering, the gauge
fix to scan 0 and the layout's overlap edges (occupied 0.1 m cells of every placed scan, all
pairs); ~20 ms of ~1.2 s on the 10 real scans at 1 thread, so the C++ column slightly
over-estimates Fuser::predict.

Scans: N <= the real set's size -> its first N scans (`--real`, default
$PCL_FUSER_SHARED_DATA/3dmatch_toolbox_rgbd_clip10); larger N -> the synthetic benchmark
sequence `fuser_train.synth --seed 900000000+N --scans N` (benchmark seeds are >= 9*10^8, never
seen in training), written to a temporary folder. `--synthetic` uses it for every N.

Both sides must agree (the parity contract): the PyTorch pose-head poses, gauge-fixed to scan 0
in float64, are compared with the C++ poses; the run fails (exit 1) if any entry differs by more
than `--pose-tol` (rotation entries and metres).

Run it with Debian's interpreter: /usr/bin/python3 (torch, numpy). The thread environment
variables (OMP/OPENBLAS/MKL_NUM_THREADS) are set to T before torch is imported.
"""
import argparse
import os
import platform
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--threads", type=int, default=1, help="threads for both sides (>= 1)")
    ap.add_argument("--scans", default="10,30", help="comma-separated scan counts")
    ap.add_argument("--model", default=str(REPO / "models" / "fuser_small_prior.safetensors"))
    ap.add_argument("--repeats", type=int, default=3, help="timed runs per side after one warm-up")
    ap.add_argument("--out", help="write the markdown report here (it is printed either way)")
    ap.add_argument("--python-dir", default=str(REPO / "build-integration" / "python"),
                    help="folder holding the pcl_fuser package of a CMake build")
    shared = os.environ.get("PCL_FUSER_SHARED_DATA", str(REPO.parent / "shared" / "data"))
    ap.add_argument("--real", default=str(Path(shared) / "3dmatch_toolbox_rgbd_clip10"),
                    help="real data folder (scan_XXX.ply) for N up to its size")
    ap.add_argument("--synthetic", action="store_true", help="synthetic sequences for every N")
    ap.add_argument("--pose-tol", type=float, default=1e-3)
    ap.add_argument("--note", default="", help="free text for the report (e.g. machine load)")
    a = ap.parse_args(argv)
    if a.threads < 1:
        ap.error("--threads must be >= 1 (the same explicit count is given to both sides)")
    if a.repeats < 1:
        ap.error("--repeats must be >= 1")
    try:
        a.scan_counts = [int(s) for s in a.scans.split(",") if s.strip()]
    except ValueError:
        ap.error(f"--scans must be comma-separated integers, got '{a.scans}'")
    if not a.scan_counts or min(a.scan_counts) < 2:
        ap.error("--scans: every count must be >= 2")
    if not Path(a.model).is_file():
        ap.error(f"--model {a.model}: file not found")
    return a


ARGS = parse_args() if __name__ == "__main__" else None
if ARGS is not None:
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(ARGS.threads)

import numpy as np  # noqa: E402  (after the thread variables)
import torch  # noqa: E402

sys.path.insert(0, str(REPO / "training"))
from fuser_train.batch import batch_from_clouds  # noqa: E402
from fuser_train.export import load_model  # noqa: E402
from fuser_train.model import pose_matrices  # noqa: E402
from fuser_train.ply_io import read_ply_xyz  # noqa: E402


def scan_files(folder: Path):
    files = sorted(folder.glob("scan_*.ply"))
    if not files:
        raise FileNotFoundError(f"{folder}: no scan_*.ply")
    return files


def load_scans(n: int, a, tmp: Path):
    """(clouds, description) for n scans."""
    real = Path(a.real)
    if not a.synthetic and real.is_dir() and len(scan_files(real)) >= n:
        files = scan_files(real)[:n]
        return [read_ply_xyz(f) for f in files], f"{real.name} scans 0-{n - 1} (real)"
    seed = 900000000 + n
    out = tmp / f"synth_{n}"
    env = dict(os.environ, PYTHONPATH=str(REPO / "training"))
    subprocess.run([sys.executable, "-m", "fuser_train.synth", "--seed", str(seed), "--scans", str(n),
                    "--out", str(out)], check=True, capture_output=True, text=True, env=env, timeout=600)
    return [read_ply_xyz(f) for f in scan_files(out)], f"fuser_train.synth --seed {seed} --scans {n}"


def time_interleaved(fns, repeats: int):
    """One warm-up call of every fn, then `repeats` rounds calling each once in turn (so a change
    in the machine's load hits both sides alike): per fn (wall seconds, CPU seconds, last result).
    CPU time is this process's user+sys time, all threads."""
    results = [fn() for fn in fns]
    wall, cpu = [[] for _ in fns], [[] for _ in fns]
    for _ in range(repeats):
        for k, fn in enumerate(fns):
            c0, t0 = time.process_time(), time.perf_counter()
            results[k] = fn()
            wall[k].append(time.perf_counter() - t0)
            cpu[k].append(time.process_time() - c0)
    return list(zip(wall, cpu, results))


def cpp_runner(pcl_fuser, model: str, threads: int, clouds):
    reg = pcl_fuser.Registration(method="fuser", threads=threads, model=model)
    return lambda: reg.register(clouds)


def torch_runner(model, clouds):
    cfg = model.cfg

    def run():
        with torch.no_grad():
            batch = batch_from_clouds([clouds], cfg.voxel, cfg.levels)
            out = model(batch)
            return pose_matrices(out["rot"], out["t"]).numpy()
    return run


def gauge_fix(poses: np.ndarray, ref: int = 0) -> np.ndarray:
    return np.linalg.inv(poses[ref]) @ poses


def pose_difference(cpp: np.ndarray, py: np.ndarray):
    """(max |rotation entry| diff, max translation diff in m, max rotation angle in deg)."""
    d_rot = float(np.abs(cpp[:, :3, :3] - py[:, :3, :3]).max())
    d_t = float(np.abs(cpp[:, :3, 3] - py[:, :3, 3]).max())
    rel = np.einsum("nji,njk->nik", cpp[:, :3, :3], py[:, :3, :3])
    cos = np.clip((np.trace(rel, axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    return d_rot, d_t, float(np.degrees(np.arccos(cos)).max())


def machine_lines():
    cpu = "unknown"
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return os.cpu_count(), cpu


def git_commit():
    try:
        return subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, timeout=10).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def main(a):
    sys.path.insert(0, a.python_dir)
    try:
        import pcl_fuser
    except ImportError as e:
        sys.exit(f"error: cannot import pcl_fuser from {a.python_dir} ({e}); build the _pcl_fuser target")
    torch.set_num_threads(a.threads)
    torch.set_num_interop_threads(1)
    model, role = load_model(a.model)
    if role != "prior":
        sys.exit(f"error: {a.model} is a '{role}' model; the fuser method needs a prior")
    load_start = os.getloadavg()
    rows, bad = [], []
    with tempfile.TemporaryDirectory(prefix="engine_vs_pytorch_") as tmp:
        for n in a.scan_counts:
            clouds, source = load_scans(n, a, Path(tmp))
            (cpp_t, cpp_c, cpp_res), (py_t, py_c, py_poses) = time_interleaved(
                [cpp_runner(pcl_fuser, a.model, a.threads, clouds), torch_runner(model, clouds)], a.repeats)
            diff = pose_difference(np.asarray(cpp_res.poses, np.float64), gauge_fix(py_poses))
            if max(diff[0], diff[1]) > a.pose_tol:
                bad.append(n)
            rows.append(dict(n=n, source=source, points=int(np.mean([len(c) for c in clouds])),
                             cpp=statistics.median(cpp_t), py=statistics.median(py_t), cpp_t=cpp_t, py_t=py_t,
                             cpp_cpu=statistics.median(cpp_c), py_cpu=statistics.median(py_c),
                             cpp_own=cpp_res.seconds, diff=diff))
            print(f"N={n}: C++ {rows[-1]['cpp']:.3f} s, PyTorch {rows[-1]['py']:.3f} s, "
                  f"pose diff {diff[0]:.1e} / {diff[1]:.1e} m", file=sys.stderr, flush=True)
    load_end = os.getloadavg()

    ncpu, cpu = machine_lines()
    cmd = " ".join(shlex.quote(x) for x in [sys.executable, *sys.argv])
    md = [f"# C++ engine vs PyTorch (FUSER forward pass, {a.threads} thread{'s' if a.threads > 1 else ''})", "",
          f"- Command: `{cmd}`",
          f"- Machine: {platform.node()}, nproc {ncpu}, CPU `{cpu}`; load average {load_start[0]:.2f} at the "
          f"start, {load_end[0]:.2f} at the end",
          f"- Model: `{os.path.relpath(a.model, REPO)}`; commit {git_commit()}; torch {torch.__version__}, "
          f"numpy {np.__version__}; pcl_fuser module from `{os.path.relpath(a.python_dir, REPO)}`",
          f"- Timing: wall clock, one warm-up then the median of {a.repeats} runs per side (C++ and PyTorch "
          "runs interleaved); model loading "
          "excluded, voxelisation included. C++: `Registration(method='fuser').register` "
          "(also the gauge fix and layout overlap edges, ~2% of it). PyTorch: `batch_from_clouds` + "
          "`model(batch)` under `torch.no_grad`, eval mode, `torch.set_num_threads(T)`.",
          f"- Agreement: gauge-fixed pose-head poses, max abs difference of rotation entries / translations "
          f"(tolerance {a.pose_tol:g})"]
    if a.note:
        md.append(f"- Note: {a.note}")
    md += ["", "| N | C++ s | PyTorch s | ratio (PyTorch / C++) |", "|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['n']} | {r['cpp']:.3f} | {r['py']:.3f} | {r['py'] / r['cpp']:.2f} |")
    md += ["", "Details (wall = the table above; CPU = user+sys of this process, less sensitive to other "
           "jobs on a shared machine):", "",
           "| N | scans | points/scan | C++ CPU s | PyTorch CPU s | CPU ratio | pose diff R / t (m) |",
           "|---|---|---|---|---|---|---|"]
    for r in rows:
        md.append(f"| {r['n']} | {r['source']} | {r['points']} | {r['cpp_cpu']:.3f} | {r['py_cpu']:.3f} | "
                  f"{r['py_cpu'] / r['cpp_cpu']:.2f} | {r['diff'][0]:.1e} / {r['diff'][1]:.1e} |")
    md += ["", "Individual runs (wall s):", ""]
    for r in rows:
        md.append(f"- N={r['n']}: C++ {', '.join(f'{t:.3f}' for t in r['cpp_t'])} (last run's own timer "
                  f"{r['cpp_own']:.3f}); PyTorch {', '.join(f'{t:.3f}' for t in r['py_t'])}")
    if bad:
        md += ["", f"**Poses disagree beyond {a.pose_tol:g} for N = {', '.join(map(str, bad))}: the two sides "
               "did not compute the same thing; the timings are not comparable.**"]
    text = "\n".join(md) + "\n"
    print(text)
    if a.out:
        Path(a.out).parent.mkdir(parents=True, exist_ok=True)
        Path(a.out).write_text(text)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(ARGS))
