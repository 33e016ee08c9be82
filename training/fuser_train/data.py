"""Scan sequences with ground-truth poses: the Sequence type and loaders for real data.

Conventions (docs/DESIGN.md section 1): each cloud is in its own sensor frame (metres);
``poses[i]`` maps scan i into the world, ``p_world = R p + t``.
"""
import glob
import os
import re
from dataclasses import dataclass, field

import numpy as np

from .pcd_io import read_pcd_xyz
from .ply_io import read_ply_xyz, write_ply_xyz
from .png16 import read_png_gray


@dataclass
class Sequence:
    clouds: list  # list[np.ndarray (M_i, 3) float32], each in its own sensor frame
    poses: np.ndarray  # (N, 4, 4) float64, scan -> world
    names: list = field(default_factory=list)  # list[str]
    meta: dict = field(default_factory=dict)  # provenance (generator settings, seed), optional

    def __post_init__(self):
        self.poses = np.asarray(self.poses, dtype=np.float64)
        if self.poses.ndim != 3 or self.poses.shape[1:] != (4, 4):
            raise ValueError(f"poses must have shape (N, 4, 4), got {self.poses.shape}")
        if len(self.clouds) != len(self.poses):
            raise ValueError(f"{len(self.clouds)} clouds but {len(self.poses)} poses")
        if not self.names:
            self.names = [f"scan_{i:03d}" for i in range(len(self.clouds))]
        if len(self.names) != len(self.clouds):
            raise ValueError(f"{len(self.names)} names but {len(self.clouds)} clouds")

    def __len__(self):
        return len(self.clouds)

    def world_clouds(self):
        """Clouds mapped into the world frame with the GT poses (float64)."""
        return [c.astype(np.float64) @ T[:3, :3].T + T[:3, 3] for c, T in zip(self.clouds, self.poses)]


def read_cloud(path):
    """Read xyz from a .ply or .pcd file."""
    ext = os.path.splitext(path)[1].lower()
    if ext == ".ply":
        return read_ply_xyz(path)
    if ext == ".pcd":
        return read_pcd_xyz(path)
    raise ValueError(f"{path}: unsupported point cloud extension '{ext}' (want .ply or .pcd)")


def read_poses_txt(path):
    """Parse ``poses.txt``: one line per scan, ``name`` + 16 row-major numbers (scan -> world)."""
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{path}: poses file not found")
    names, poses = [], []
    with open(path) as f:
        for lineno, line in enumerate(f, 1):
            tok = line.split()
            if not tok or tok[0].startswith("#"):
                continue
            if len(tok) != 17:
                raise ValueError(f"{path}:{lineno}: expected a name and 16 numbers, got {len(tok)} fields")
            try:
                T = np.array([float(v) for v in tok[1:]], dtype=np.float64).reshape(4, 4)
            except ValueError:
                raise ValueError(f"{path}:{lineno}: non-numeric pose entry") from None
            if not np.isfinite(T).all() or not np.allclose(T[3], [0, 0, 0, 1], atol=1e-6):
                raise ValueError(f"{path}:{lineno}: pose is not a finite rigid 4x4 (last row must be 0 0 0 1)")
            names.append(tok[0])
            poses.append(T)
    if not names:
        raise ValueError(f"{path}: no poses")
    return names, np.stack(poses)


def load_folder(path):
    """Load the section-1 folder layout: scan files (.ply/.pcd) named in ``poses.txt``."""
    path = os.fspath(path)
    if not os.path.isdir(path):
        raise FileNotFoundError(f"{path}: data folder not found")
    names, poses = read_poses_txt(os.path.join(path, "poses.txt"))
    clouds = []
    for name in names:
        fpath = os.path.join(path, name)
        if not os.path.isfile(fpath):
            raise FileNotFoundError(f"{fpath}: scan listed in poses.txt not found")
        clouds.append(read_cloud(fpath))
    return Sequence(clouds, poses, [os.path.splitext(n)[0] for n in names])


def save_folder(seq, path, source_md):
    """Write ``scan_XXX.ply`` (binary LE float xyz), ``poses.txt`` and ``SOURCE.md``."""
    path = os.fspath(path)
    os.makedirs(path, exist_ok=True)
    lines = []
    for i, (cloud, T) in enumerate(zip(seq.clouds, seq.poses)):
        fname = f"scan_{i:03d}.ply"
        write_ply_xyz(os.path.join(path, fname), cloud)
        lines.append(fname + " " + " ".join(f"{v:.17g}" for v in T.reshape(-1)))
    with open(os.path.join(path, "poses.txt"), "w") as f:
        f.write("\n".join(lines) + "\n")
    with open(os.path.join(path, "SOURCE.md"), "w") as f:
        f.write(source_md if source_md.endswith("\n") else source_md + "\n")


# ----------------------------------------------------------------------------- RGB-D frames

def read_matrix_txt(path, shape):
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{path}: matrix file not found")
    with open(path) as f:
        vals = f.read().split()
    try:
        arr = np.array([float(v) for v in vals], dtype=np.float64)
    except ValueError:
        raise ValueError(f"{path}: non-numeric matrix entry") from None
    if arr.size != int(np.prod(shape)):
        raise ValueError(f"{path}: expected {int(np.prod(shape))} numbers, got {arr.size}")
    return arr.reshape(shape)


def backproject_depth(depth_m, K, stride=2, min_depth=0.0, max_depth=6.0):
    """Back-project every ``stride``-th pixel (rows and columns from 0) with
    ``min_depth < z < max_depth`` to camera coordinates (x right, y down, z forward)."""
    z = depth_m[::stride, ::stride]
    v, u = np.mgrid[0:depth_m.shape[0]:stride, 0:depth_m.shape[1]:stride]
    keep = (z > min_depth) & (z < max_depth)
    z, u, v = z[keep], u[keep], v[keep]
    x = (u - K[0, 2]) * z / K[0, 0]
    y = (v - K[1, 2]) * z / K[1, 1]
    return np.stack([x, y, z], axis=1).astype(np.float32)


def _depth_to_metres(path, depth_scale):
    raw = read_png_gray(path)
    if raw.dtype != np.uint16:
        raise ValueError(f"{path}: depth PNG must be 16-bit")
    return raw.astype(np.float64) / depth_scale


def load_3dmatch_rgbd(folder, frames=None, stride=2, max_depth=6.0):
    """Load 3DMatch / 7-Scenes RGB-D frames as single-frame scans.

    ``folder`` holds ``camera-intrinsics.txt`` (3x3) and per frame ``frame-XXXXXX.depth.png``
    (16-bit, millimetres) + ``frame-XXXXXX.pose.txt`` (4x4 camera->world); the frame files may
    also sit in ``folder/rgbd-frames/`` or carry a prefix (``rgbd-frames__frame-...``).
    ``frames``: frame numbers to load (default all, sorted). Pixels are taken every
    ``stride``-th row/column from (0, 0) with 0 < z < ``max_depth``.
    """
    folder = os.fspath(folder)
    if not os.path.isdir(folder):
        raise FileNotFoundError(f"{folder}: RGB-D folder not found")
    K = _find_intrinsics(folder)
    found = {}
    for p in glob.glob(os.path.join(folder, "*.depth.png")) + \
            glob.glob(os.path.join(folder, "*", "*.depth.png")):
        m = re.search(r"frame-(\d+)\.depth\.png$", p)
        if m:
            found.setdefault(int(m.group(1)), p)
    if not found:
        raise FileNotFoundError(f"{folder}: no frame-XXXXXX.depth.png files")
    ids = sorted(found) if frames is None else [int(f) for f in frames]
    clouds, poses, names = [], [], []
    for fid in ids:
        if fid not in found:
            raise FileNotFoundError(f"{folder}: frame {fid} (frame-{fid:06d}.depth.png) not found")
        dpath = found[fid]
        ppath = dpath[:-len(".depth.png")] + ".pose.txt"
        T = read_matrix_txt(ppath, (4, 4))
        if not np.isfinite(T).all():
            raise ValueError(f"{ppath}: pose has non-finite entries")
        clouds.append(backproject_depth(_depth_to_metres(dpath, 1000.0), K, stride, 0.0, max_depth))
        poses.append(T)
        names.append(f"frame-{fid:06d}")
    return Sequence(clouds, np.stack(poses), names)


def _find_intrinsics(folder):
    for cand in (os.path.join(folder, "camera-intrinsics.txt"),
                 os.path.join(os.path.dirname(folder.rstrip("/")), "camera-intrinsics.txt")):
        if os.path.isfile(cand):
            return read_matrix_txt(cand, (3, 3))
    raise FileNotFoundError(f"{folder}: camera-intrinsics.txt not found (also looked in the parent)")


# ----------------------------------------------------------------------------- fragments

def read_gt_log(path):
    """Parse a 3DMatch ``gt.log``: dict {(i, j): M} with M mapping fragment j into fragment i."""
    if not os.path.isfile(path):
        raise FileNotFoundError(f"{path}: gt.log not found")
    with open(path) as f:
        rows = [ln.split() for ln in f if ln.strip()]
    if len(rows) % 5 != 0:
        raise ValueError(f"{path}: gt.log must be blocks of 5 lines (header + 4x4), got {len(rows)} lines")
    pairs = {}
    for b in range(0, len(rows), 5):
        head = rows[b]
        if len(head) < 2 or any(len(r) != 4 for r in rows[b + 1:b + 5]):
            raise ValueError(f"{path}: malformed block at line {b + 1}")
        try:
            i, j = int(head[0]), int(head[1])
            M = np.array([[float(v) for v in r] for r in rows[b + 1:b + 5]], dtype=np.float64)
        except ValueError:
            raise ValueError(f"{path}: non-numeric entry in block at line {b + 1}") from None
        pairs[(i, j)] = M
    return pairs


def project_rotation(T):
    """Return T with its rotation block projected onto SO(3) (nearest in Frobenius norm)."""
    U, _, Vt = np.linalg.svd(T[:3, :3])
    R = U @ Vt
    if np.linalg.det(R) < 0:
        U[:, -1] *= -1
        R = U @ Vt
    out = T.copy()
    out[:3, :3] = R
    return out


def load_3dmatch_fragments(folder, gt_log):
    """Load 3DMatch fragments ``cloud_bin_K.ply`` with poses from ``gt.log``.

    World = frame of the lowest-numbered fragment present; other poses are chained through
    the logged pairs (``p_i = M_ij p_j``), preferring direct pairs to that fragment.
    Rotations are projected onto SO(3) (gt.log stores them to ~1e-4).
    """
    folder = os.fspath(folder)
    if not os.path.isdir(folder):
        raise FileNotFoundError(f"{folder}: fragment folder not found")
    files = {}
    for p in glob.glob(os.path.join(folder, "cloud_bin_*.ply")):
        m = re.search(r"cloud_bin_(\d+)\.ply$", p)
        if m:
            files[int(m.group(1))] = p
    if not files:
        raise FileNotFoundError(f"{folder}: no cloud_bin_*.ply fragments")
    pairs = read_gt_log(gt_log)
    ids = sorted(files)
    poses = {ids[0]: np.eye(4)}
    frontier = [ids[0]]
    while frontier:  # breadth-first, so direct pairs to the root win
        nxt = []
        for a in frontier:
            for b in ids:
                if b in poses:
                    continue
                if (a, b) in pairs:
                    poses[b] = poses[a] @ pairs[(a, b)]
                elif (b, a) in pairs:
                    poses[b] = poses[a] @ np.linalg.inv(pairs[(b, a)])
                else:
                    continue
                nxt.append(b)
        frontier = nxt
    missing = [k for k in ids if k not in poses]
    if missing:
        raise ValueError(f"{gt_log}: fragments {missing} are not connected to fragment {ids[0]} by any pair")
    clouds = [read_ply_xyz(files[k]) for k in ids]
    return Sequence(clouds, np.stack([project_rotation(poses[k]) for k in ids]),
                    [f"cloud_bin_{k}" for k in ids])


# ----------------------------------------------------------------------------- exports

def load_frames_export(folder, stride=2, max_depth=6.0, depth_scale=1000.0, frames=None, every=1):
    """Load per-frame depth + pose exports (ScanNet SensReader, ARKitScenes converted the same way).

    Expected layout::

        folder/
          intrinsic/intrinsic_depth.txt   4x4 (ScanNet) -- or folder/intrinsics.txt: 3x3, 4x4,
                                          or one line "fx fy cx cy"
          depth/<stem>.png                16-bit depth, value / depth_scale = metres (1000: mm)
          pose/<stem>.txt                 4x4 camera->world, camera x right, y down, z forward

    Frames are matched by file stem and sorted numerically when the stems are numbers.
    Frames whose pose has non-finite entries (ScanNet marks lost tracking with -inf) are skipped.
    ``frames``: stems (str) or positions in the sorted list (int) to load; ``every``: keep
    every k-th frame of the selection. Back-projection as :func:`backproject_depth`.
    """
    folder = os.fspath(folder)
    if not os.path.isdir(folder):
        raise FileNotFoundError(f"{folder}: export folder not found")
    K = _export_intrinsics(folder)
    depth_dir, pose_dir = os.path.join(folder, "depth"), os.path.join(folder, "pose")
    for d in (depth_dir, pose_dir):
        if not os.path.isdir(d):
            raise FileNotFoundError(f"{d}: folder not found (expected depth/ and pose/ in the export)")
    stems = [os.path.splitext(os.path.basename(p))[0] for p in glob.glob(os.path.join(depth_dir, "*.png"))]
    if not stems:
        raise FileNotFoundError(f"{depth_dir}: no depth PNGs")
    stems.sort(key=lambda s: (0, int(s), s) if s.isdigit() else (1, 0, s))
    if frames is not None:
        stems = [stems[f] if isinstance(f, (int, np.integer)) else str(f) for f in frames]
    stems = stems[::max(1, int(every))]
    clouds, poses, names = [], [], []
    for s in stems:
        dpath, ppath = os.path.join(depth_dir, s + ".png"), os.path.join(pose_dir, s + ".txt")
        if not os.path.isfile(dpath):
            raise FileNotFoundError(f"{dpath}: depth frame not found")
        T = read_matrix_txt(ppath, (4, 4))
        if not np.isfinite(T).all():
            continue
        clouds.append(backproject_depth(_depth_to_metres(dpath, depth_scale), K, stride, 0.0, max_depth))
        poses.append(T)
        names.append(s)
    if not clouds:
        raise ValueError(f"{folder}: no frame with a valid pose")
    return Sequence(clouds, np.stack(poses), names)


def _export_intrinsics(folder):
    p = os.path.join(folder, "intrinsic", "intrinsic_depth.txt")
    if os.path.isfile(p):
        return read_matrix_txt(p, (4, 4))[:3, :3]
    p = os.path.join(folder, "intrinsics.txt")
    if not os.path.isfile(p):
        raise FileNotFoundError(f"{folder}: no intrinsic/intrinsic_depth.txt or intrinsics.txt")
    with open(p) as f:
        vals = f.read().split()
    try:
        arr = np.array([float(v) for v in vals])
    except ValueError:
        raise ValueError(f"{p}: non-numeric intrinsics") from None
    if arr.size == 4:
        return np.array([[arr[0], 0, arr[2]], [0, arr[1], arr[3]], [0, 0, 1.0]])
    if arr.size in (9, 16):
        n = 3 if arr.size == 9 else 4
        return arr.reshape(n, n)[:3, :3]
    raise ValueError(f"{p}: expected 4 (fx fy cx cy), 9 or 16 numbers, got {arr.size}")
