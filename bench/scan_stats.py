#!/usr/bin/python3
"""Surface statistics of real scans and of the synthetic generator's, side by side (sim-to-real).

    /usr/bin/python3 bench/scan_stats.py clip10=../shared/data/3dmatch_toolbox_rgbd_clip10 \
        "rooms=/tmp/held/seed9000002??_n8" redkitchen=../shared/data/3dmatch_redkitchen_frag6 \
        "fragments=/tmp/held/seed9000004??_n6_*" [--scans-per-folder 3]

Each NAME=GLOB is a set of data folders (scan files + poses.txt); one markdown row per set, the
mean over its scans. Every scan is first reduced to the centroids of a 2 cm grid (so that sensor
stride and fused density weigh in less), then cut into 10 cm cells; a cell with at least 10
centroids is a patch, its covariance's eigenvalues l1 <= l2 <= l3 give the surface variation
sv = l1 / (l1 + l2 + l3). Columns: 2 cm points and 5 cm voxels (what FUSER sees) per scan; median
range (m); `patches`: the share of occupied cells that are patches (coverage); `planar` (sv < 0.01),
`edge` (sv > 0.05): shares of patches; `thick`: median sqrt(l1) of the patches with sv < 0.05 (mm:
noise and fusion blur of the 2 cm centroids, so lower where more raw points fall in a cell);
`manhattan`: share of planar patches whose normal lies within 10 deg of one of three orthogonal
axes (the commonest normal, the commonest one perpendicular to it, their cross product; boxy
rooms: near 1); `overlap`: median, over ordered pairs of a folder, of the share of scan i's 5 cm
voxels that scan j fills at the ground-truth poses. A column no scan of a set defines (no planar
patch on a small object) is nan.
"""
import argparse
import glob
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "training"))
from fuser_train.data import load_folder  # noqa: E402

GRID, CELL, MIN_PATCH = 0.02, 0.10, 10
PLANAR, EDGE, AXIS_DEG = 0.01, 0.05, 10.0
COLUMNS = ("points", "voxels", "range", "patches", "planar", "edge", "thick", "manhattan")


def cell_means(p, size):
    """Centroids of the occupied cells of a ``size`` grid, and each point's cell index."""
    _, inv, cnt = np.unique(np.floor(p / size).astype(np.int64), axis=0, return_inverse=True, return_counts=True)
    inv = inv.reshape(-1)
    s = np.zeros((cnt.size, 3))
    np.add.at(s, inv, p)
    return s / cnt[:, None], inv, cnt


def patch_stats(p):
    """Surface variation, thickness (m) and normal of every 10 cm patch of the 2 cm centroids ``p``,
    and the share of occupied cells that are patches."""
    mu, inv, cnt = cell_means(p, CELL)
    ok = cnt >= MIN_PATCH
    d = p - mu[inv]
    cov = np.zeros((cnt.size, 3, 3))
    np.add.at(cov, inv, d[:, :, None] * d[:, None, :])
    w, v = np.linalg.eigh(cov[ok] / cnt[ok, None, None])
    w = np.clip(w, 0.0, None)
    sv = w[:, 0] / np.maximum(w.sum(1), 1e-18)
    return sv, np.sqrt(w[:, 0]), v[:, :, 0], float(ok.mean()) if cnt.size else 0.0


def _mode_axis(normals, candidates, cos_tol):
    """The candidate direction that the most ``normals`` lie within the tolerance of (sign-free)."""
    hits = (np.abs(candidates @ normals.T) > cos_tol).sum(1)
    return candidates[int(np.argmax(hits))]


def manhattan_share(normals, max_candidates=400):
    """Share of ``normals`` within AXIS_DEG of one of three orthogonal axes: the most common normal
    direction, the most common one perpendicular to it, and their cross product."""
    if len(normals) == 0:
        return float("nan")
    cos_tol = np.cos(np.radians(AXIS_DEG))
    step = max(1, len(normals) // max_candidates)
    a1 = _mode_axis(normals, normals[::step], cos_tol)
    side = normals - np.outer(normals @ a1, a1)
    norm = np.linalg.norm(side, axis=1)
    perp = side[norm > cos_tol] / norm[norm > cos_tol, None]  # normals within AXIS_DEG of the plane
    a2 = _mode_axis(normals, perp[::max(1, len(perp) // max_candidates)], cos_tol) if len(perp) else \
        np.linalg.svd(np.eye(3) - np.outer(a1, a1))[0][:, 0]
    axes = np.stack([a1, a2, np.cross(a1, a2)], 1)
    return float((np.abs(normals @ axes).max(1) > cos_tol).mean())


def scan_row(points):
    p = np.asarray(points, dtype=np.float64)
    p = p[np.isfinite(p).all(1)]
    if len(p) == 0:
        raise ValueError("scan has no finite points")
    q = cell_means(p, GRID)[0]
    sv, thick, normals, coverage = patch_stats(q)
    smooth = sv < EDGE
    return {"points": len(q), "voxels": len(np.unique(np.floor(p / 0.05).astype(np.int64), axis=0)),
            "range": float(np.median(np.linalg.norm(p, axis=1))), "patches": coverage,
            "planar": float((sv < PLANAR).mean()) if len(sv) else float("nan"),
            "edge": float((sv > EDGE).mean()) if len(sv) else float("nan"),
            "thick": float(np.median(thick[smooth]) * 1000) if smooth.any() else float("nan"),
            "manhattan": manhattan_share(normals[sv < PLANAR])}


def pair_overlaps(clouds, poses, voxel=0.05):
    """Per ordered pair (i, j): the share of scan i's world voxels that scan j also fills."""
    keys = []
    for c, T in zip(clouds, poses):
        w = np.asarray(c, dtype=np.float64) @ T[:3, :3].T + T[:3, 3]
        keys.append({tuple(k) for k in np.unique(np.floor(w[np.isfinite(w).all(1)] / voxel).astype(np.int64), axis=0)})
    return [len(keys[i] & keys[j]) / max(len(keys[i]), 1)
            for i in range(len(keys)) for j in range(len(keys)) if i != j]


def set_row(folders, scans_per_folder):
    rows, overlaps = [], []
    for f in folders:
        seq = load_folder(f)
        clouds, poses = seq.clouds[:scans_per_folder], seq.poses[:scans_per_folder]
        rows += [scan_row(c) for c in clouds]
        overlaps += pair_overlaps(clouds, poses)
    defined = {k: [r[k] for r in rows if not np.isnan(r[k])] for k in COLUMNS}
    out = {k: float(np.mean(v)) if v else float("nan") for k, v in defined.items()}
    out["overlap"] = float(np.median(overlaps)) if overlaps else float("nan")
    out["folders"], out["scans"] = len(folders), len(rows)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("sets", nargs="+", metavar="NAME=GLOB")
    ap.add_argument("--scans-per-folder", type=int, default=3, help="the first K scans of each folder (default 3)")
    a = ap.parse_args(argv)
    if a.scans_per_folder < 2:
        raise SystemExit(f"scan_stats.py: --scans-per-folder must be >= 2 (pairs give the overlap), got {a.scans_per_folder}")
    lines = ["| set | folders | scans | 2 cm points | 5 cm voxels | range (m) | patches | planar | edge | thick (mm) "
             "| manhattan | overlap |", "|---|" + "---|" * 11]
    for spec in a.sets:
        name, eq, pattern = spec.partition("=")
        if not eq or not name:
            raise SystemExit(f"scan_stats.py: expected NAME=GLOB, got '{spec}'")
        folders = sorted(f for f in glob.glob(pattern) if os.path.isdir(f))
        if not folders:
            raise SystemExit(f"scan_stats.py: {name}: no data folder matches '{pattern}'")
        try:
            r = set_row(folders, a.scans_per_folder)
        except (OSError, ValueError) as e:
            raise SystemExit(f"scan_stats.py: {name}: {e}") from None
        lines.append(f"| {name} | {r['folders']} | {r['scans']} | {r['points']:.0f} | {r['voxels']:.0f} | "
                     f"{r['range']:.2f} | {r['patches']:.2f} | {r['planar']:.2f} | {r['edge']:.2f} | "
                     f"{r['thick']:.1f} | {r['manhattan']:.2f} | {r['overlap']:.2f} |")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
