"""Parity between the C++ engine and the PyTorch model (DESIGN section 7, MODEL_SPEC section 8).

  python3 -m fuser_train.parity --model W.safetensors [--bin-dir DIR] scan0.ply scan1.ply ...

Runs `fuser_trace` on the PLY files, runs the PyTorch model (loaded from the same safetensors)
on the same points, and compares every trace tensor: integer tensors exactly, float tensors by
max|cpp - py| / max(max|py|, 1e-6) <= rtol (1e-4) per tensor, poses by max abs difference
(1e-4 rad-ish on the rotation entries, 1e-4 m on the translations)."""
import argparse
import os
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np
import torch

from .batch import batch_from_clouds
from .export import load_model
from .ply_io import read_ply_xyz
from .safetensors_io import load_file

REPO_ROOT = Path(__file__).resolve().parents[2]
POSE_NAMES = ("poses", "world_poses")


def find_bin_dir(explicit: Optional[str] = None) -> Optional[Path]:
    """Directory holding fuser_trace: explicit, env PCL_FUSER_BIN_DIR, or <repo>/build/bin."""
    for cand in (explicit, os.environ.get("PCL_FUSER_BIN_DIR"), str(REPO_ROOT / "build" / "bin")):
        if cand and (Path(cand) / "fuser_trace").is_file():
            return Path(cand)
    return None


def cpp_trace(bin_dir: Path, model: str, plys: List[str], threads: int = 1) -> Dict[str, np.ndarray]:
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "trace.safetensors")
        r = subprocess.run([str(bin_dir / "fuser_trace"), "--model", model, "--out", out, "--threads", str(threads),
                            *plys], capture_output=True, text=True, timeout=600)
        if r.returncode != 0:
            raise RuntimeError(f"fuser_trace failed ({r.returncode}): {r.stderr.strip() or r.stdout.strip()}")
        return load_file(out)[0]


@torch.no_grad()
def python_trace(model_path: str, plys: List[str]) -> Dict[str, np.ndarray]:
    model, _ = load_model(model_path)
    clouds = [read_ply_xyz(p) for p in plys]
    batch = batch_from_clouds([clouds], model.cfg.voxel, model.cfg.levels)
    out = model(batch, want_trace=True)
    return {k: v.cpu().numpy() for k, v in out["trace"].items()}


@dataclass
class Diff:
    name: str
    error: float   # relative for float layers, absolute for poses, mismatches for ints
    ok: bool
    note: str = ""


def compare(cpp: Dict[str, np.ndarray], py: Dict[str, np.ndarray], rtol: float = 1e-4,
            pose_tol: float = 1e-4) -> List[Diff]:
    diffs = []
    for name in sorted(set(cpp) | set(py)):
        if name not in cpp or name not in py:
            diffs.append(Diff(name, float("inf"), False, "only in " + ("C++" if name in cpp else "PyTorch")))
            continue
        a, b = cpp[name], py[name]
        if a.shape != b.shape:
            diffs.append(Diff(name, float("inf"), False, f"shape C++ {list(a.shape)} vs PyTorch {list(b.shape)}"))
            continue
        if np.issubdtype(b.dtype, np.integer) or np.issubdtype(a.dtype, np.integer):
            bad = int(np.sum(a != b))
            diffs.append(Diff(name, float(bad), bad == 0, f"{bad} differing entries" if bad else ""))
            continue
        a64, b64 = a.astype(np.float64), b.astype(np.float64)
        if not np.isfinite(a64).all():
            diffs.append(Diff(name, float("inf"), False, "non-finite values in C++"))
            continue
        err = float(np.abs(a64 - b64).max()) if a.size else 0.0
        if name in POSE_NAMES:
            diffs.append(Diff(name, err, err <= pose_tol))
        else:
            rel = err / max(float(np.abs(b64).max()) if b.size else 0.0, 1e-6)
            diffs.append(Diff(name, rel, rel <= rtol))
    return diffs


def first_divergence(diffs: List[Diff]) -> Optional[Diff]:
    """The earliest failing tensor in network order (for reporting which layer disagrees)."""
    def order(d: Diff):
        n = d.name.split(".", 1)[-1]
        stages = ["voxel_coords", "voxel_feats", "encoder.stem", "encoder.level", "superpoint_coords",
                  "superpoint_pos", "tokens", "pe", "decoder", "pose_feature", "world", "poses", "world_poses"]
        for k, s in enumerate(stages):
            if n.startswith(s) or d.name.startswith(s):
                return (k, d.name)
        return (len(stages), d.name)
    bad = sorted((d for d in diffs if not d.ok), key=order)
    return bad[0] if bad else None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", required=True)
    ap.add_argument("--bin-dir", default=None)
    ap.add_argument("--rtol", type=float, default=1e-4)
    ap.add_argument("scans", nargs="+")
    a = ap.parse_args(argv)
    bin_dir = find_bin_dir(a.bin_dir)
    if bin_dir is None:
        print("error: fuser_trace not found (set --bin-dir or PCL_FUSER_BIN_DIR)", file=sys.stderr)
        sys.exit(2)
    diffs = compare(cpp_trace(bin_dir, a.model, a.scans), python_trace(a.model, a.scans), a.rtol)
    for d in diffs:
        print(f"{'ok ' if d.ok else 'BAD'} {d.name:36s} {d.error:.3e} {d.note}")
    bad = first_divergence(diffs)
    if bad:
        print(f"first divergence: {bad.name} ({bad.error:.3e} {bad.note})")
        sys.exit(1)
    print(f"parity ok: {len(diffs)} tensors")


if __name__ == "__main__":
    main()
