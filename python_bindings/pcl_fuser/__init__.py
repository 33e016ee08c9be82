"""pcl_fuser: multiview point-cloud registration (FUSER, FUSER-DF, classical FPFH/RANSAC/ICP).

    import numpy as np, pcl_fuser
    clouds = [pcl_fuser.read_ply(p) for p in ["scan_000.ply", "scan_001.ply", "scan_002.ply"]]
    result = pcl_fuser.register(clouds, method="classical-full", voxel_size=0.05)
    result.poses          # (N, 4, 4) float64: scan i -> frame of scan `reference`

Clouds are (M, 3) float32 or float64 arrays (or open3d.geometry.PointCloud objects: their
`points` are used) in each scan's own sensor frame, metres. A pose T_i
maps points of scan i into the common frame (p' = R_i p + t_i); the outputs are gauge-fixed so
that T_reference = I. Invalid input (too few clouds, an empty or all-NaN cloud, a wrong shape or
dtype, an unknown method, an unreadable model or file) raises ValueError with a message that
names the problem. The GIL is released while a registration runs.
"""
from __future__ import annotations

import json
import operator
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

import numpy as np

from . import _pcl_fuser

__version__: str = _pcl_fuser.__version__

__all__ = [
    "Edge",
    "Registration",
    "Result",
    "available_methods",
    "default_model_path",
    "evaluate",
    "load_cloud",
    "load_scan_folder",
    "read_ply",
    "read_pose_graph",
    "read_poses",
    "read_tum",
    "register",
    "write_ply",
    "write_kitti",
    "write_poses",
    "write_tum",
    "__version__",
]

_INT32 = (-2**31, 2**31 - 1)
_UINT64 = (0, 2**64 - 1)


def _integer(name: str, value: Any, limits: Tuple[int, int] = _INT32) -> int:
    """value as an int that fits the C++ field (the engine then checks what it means)."""
    try:
        v = operator.index(value)
    except TypeError:
        raise ValueError(f"{name} must be an integer, got {value!r}") from None
    if not limits[0] <= v <= limits[1]:
        raise ValueError(f"{name} must be in {limits[0]}..{limits[1]}, got {v}")
    return v


# Keyword options beyond the named ones, with the conversion each goes through.
_MORE_OPTIONS: Dict[str, Callable[[str, Any], Any]] = {
    "max_points_per_cloud": lambda k, v: _integer(k, v, _UINT64),
    "diffusion_steps": _integer,
    "diffusion_noise": lambda k, v: bool(v),
    "seed": lambda k, v: _integer(k, v, _UINT64),
    "max_iterations": _integer,
    "max_correspondence_distance": lambda k, v: float(v),
}


@dataclass(frozen=True, eq=False)  # array fields: compare with np.allclose, not ==
class Edge:
    """One overlapping pair i < j: T_ij maps scan j into scan i (T_ij = T_i^-1 T_j).

    information is the 6x6 information of a left perturbation Exp(d) T_ij, d = [w, v] in frame i.
    """

    i: int
    j: int
    T_ij: np.ndarray
    information: np.ndarray
    score: float
    fitness: float
    rmse: float
    accepted: bool


@dataclass(frozen=True, eq=False, repr=False)  # array fields: compare with np.allclose, not ==
class Result:
    """What a registration returns.

    poses: (N, 4, 4) float64, scan -> reference frame; NaN-filled for unregistered scans.
    registered: (N,) bool. converged: every scan registered.
    fitness: (N,) fraction of each scan's points with a neighbour in another scan.
    edges: the pose graph's edges; information: {(i, j): 6x6} for the accepted edges.
    num_pairs: pairwise registrations run (the paper's #Pair). seconds: wall time.
    """

    poses: np.ndarray
    registered: np.ndarray
    converged: bool
    fitness: np.ndarray
    edges: List[Edge]
    information: Dict[Tuple[int, int], np.ndarray]
    num_pairs: int
    seconds: float
    warnings: List[str] = field(default_factory=list)

    def __repr__(self) -> str:
        return (f"Result({len(self.poses)} scans, {int(np.sum(self.registered))} registered, "
                f"{len(self.edges)} edges, {self.num_pairs} pairs, {self.seconds:.2f} s, "
                f"{len(self.warnings)} warnings)")

    def relative_pose(self, i: int, j: int) -> np.ndarray:
        """T_{i<-j} = T_i^-1 T_j: maps scan j into scan i."""
        return np.linalg.inv(self.poses[i]) @ self.poses[j]


def _edge(d: Dict[str, Any]) -> Edge:
    return Edge(int(d["i"]), int(d["j"]), d["T_ij"], d["information"], float(d["score"]),
                float(d["fitness"]), float(d["rmse"]), bool(d["accepted"]))


def _result(d: Dict[str, Any]) -> Result:
    edges = [_edge(e) for e in d["edges"]]
    return Result(
        poses=d["poses"],
        registered=np.asarray(d["registered"], dtype=bool),
        converged=bool(d["converged"]),
        fitness=d["fitness"],
        edges=edges,
        information={(e.i, e.j): e.information for e in edges if e.accepted},
        num_pairs=int(d["num_pairs"]),
        seconds=float(d["seconds"]),
        warnings=list(d["warnings"]),
    )


def _check_clouds(clouds: Sequence[np.ndarray]) -> List[np.ndarray]:
    if isinstance(clouds, np.ndarray) or not isinstance(clouds, Sequence):
        raise TypeError("clouds must be a list of (M, 3) arrays, got " + type(clouds).__name__)
    out = []
    for i, cloud in enumerate(clouds):
        if not isinstance(cloud, np.ndarray) and hasattr(cloud, "points"):
            cloud = cloud.points  # open3d.geometry.PointCloud: Vector3dVector -> (M, 3) float64
        a = np.asarray(cloud)
        if a.dtype.kind == "f" and not a.dtype.isnative:  # e.g. read from a big-endian file
            a = a.astype(a.dtype.newbyteorder("="))
        if a.dtype not in (np.float32, np.float64):
            raise ValueError(f"clouds[{i}]: dtype must be float32 or float64, got {a.dtype}")
        if a.ndim != 2 or a.shape[1] != 3:
            raise ValueError(f"clouds[{i}]: expected shape (M, 3), got {a.shape}")
        out.append(a)
    return out


class _StopRegistration(Exception):
    """Raised into the engine after the user's progress callback raised: the run stops at its
    next stage and Registration.register raises the callback's exception instead."""


class _SafeProgress:
    """Calls the user's progress callback (or none: a no-op one still gives Python a chance to
    run its signal handlers, so Ctrl-C stops a long registration). An exception in it is kept,
    the engine is told to stop, and Registration.register re-raises the kept exception."""

    def __init__(self, callback: Optional[Callable[[str, float], Any]]):
        self.callback = callback
        self.error: Optional[BaseException] = None

    def __call__(self, stage: str, fraction: float) -> None:
        if self.error is None:
            try:
                if self.callback is not None:
                    self.callback(stage, fraction)
            except BaseException as e:  # noqa: B036 - re-raised in Registration.register
                self.error = e
        if self.error is not None:
            raise _StopRegistration()


def _options(method: str, reference: int, voxel_size: Optional[float], threads: Optional[int],
             model: Optional[str], surrogate: Optional[str],
             progress: _SafeProgress, more: Dict[str, Any]) -> "_pcl_fuser.Options":
    o = _pcl_fuser.Options()
    o.method = str(method)
    o.reference = _integer("reference", reference)
    o.voxel = 0.0 if voxel_size is None else float(voxel_size)
    o.threads = 0 if threads is None else _integer("threads", threads)
    o.model = "" if model is None else str(model)
    o.surrogate = "" if surrogate is None else str(surrogate)
    for key, value in more.items():
        if key not in _MORE_OPTIONS:
            raise TypeError(f"unexpected keyword argument '{key}' (options: "
                            + ", ".join(sorted(_MORE_OPTIONS)) + ", progress)")
        setattr(o, key, _MORE_OPTIONS[key](key, value))
    o.progress = progress
    return o


class Registration:
    """A reusable registration: the model is loaded once and kept between register() calls.

    Arguments are those of pcl_fuser.register(). One object runs one registration at a time
    (concurrent calls from several threads take turns); use one object per thread to run in
    parallel.
    """

    def __init__(self, method: str = "fuser+icp", reference: int = 0,
                 voxel_size: Optional[float] = None, threads: Optional[int] = None,
                 model: Optional[str] = None, surrogate: Optional[str] = None,
                 progress: Optional[Callable[[str, float], Any]] = None, **more: Any):
        self._progress = _SafeProgress(progress)
        self._engine = _pcl_fuser.Engine(
            _options(method, reference, voxel_size, threads, model, surrogate, self._progress,
                     more))

    @property
    def method(self) -> str:
        return self._engine.options.method

    def register(self, clouds: Sequence[np.ndarray], initial_poses: Optional[np.ndarray] = None) -> Result:
        """Registers the clouds (a list of (M, 3) arrays or Open3D point clouds); returns a Result.

        initial_poses: (N, 4, 4), scan -> any common frame (odometry, GPS/INS, an earlier run);
        required by method "icp", which refines them, and rejected by the other methods. A pose
        of all NaN marks a scan whose pose is unknown: icp places it by FPFH + RANSAC.
        """
        checked = _check_clouds(clouds)
        self._progress.error = None
        initial = None if initial_poses is None else np.asarray(initial_poses, dtype=np.float64)
        try:
            raw = self._engine.align(checked, initial)
        except _StopRegistration:
            error = self._progress.error
            if error is None:  # another thread sharing this object reset it: keep what we know
                raise RuntimeError("registration stopped by its progress callback") from None
            raise error from None
        return _result(raw)


def register(clouds: Sequence[np.ndarray], method: str = "fuser+icp", reference: int = 0,
             voxel_size: Optional[float] = None, threads: Optional[int] = None,
             model: Optional[str] = None, surrogate: Optional[str] = None,
             initial_poses: Optional[np.ndarray] = None, **more: Any) -> Result:
    """Registers a list of (M, 3) clouds (arrays or open3d.geometry.PointCloud) in one call.

    method: one of available_methods() ("fuser", "fuser-df", "fuser+icp", "classical-full",
        "classical-sparse", "icp").
    reference: output poses satisfy poses[reference] = I.
    voxel_size: front-end voxel (m); None = the method's default (the model's voxel).
    threads: None = all cores (at most 1024). model / surrogate: weight files; None = the shipped ones.
    initial_poses: (N, 4, 4) poses to refine, scan -> any common frame; method "icp" only (an
        all-NaN pose = unknown, placed by FPFH + RANSAC).
    more: max_points_per_cloud, diffusion_steps (1..1000), diffusion_noise, seed, max_iterations
        (0..10000, 0 = default), max_correspondence_distance, progress (callable(stage: str,
        fraction: float); an exception it raises stops the registration at its next stage and
        reaches the caller; Ctrl-C stops it the same way, with or without a callback).
    """
    return Registration(method, reference, voxel_size, threads, model, surrogate,
                        **more).register(clouds, initial_poses)


def available_methods() -> List[str]:
    """The method names register() accepts."""
    return list(_pcl_fuser.available_methods())


def default_model_path(role: str = "prior") -> str:
    """Path of the shipped model for "prior" or "surrogate" ($PCL_FUSER_MODEL_DIR first);
    ValueError if there is none."""
    return _pcl_fuser.default_model_path(role)


def load_cloud(path: str) -> np.ndarray:
    """Reads the xyz of a .ply or .pcd file: (M, 3) float32 (non-finite points kept).

    Stored doubles are rounded to float32 (a 3 cm step at 5e5 m): centre georeferenced data
    before writing it, or read it with another reader as float64 and pass that to register().
    """
    return _pcl_fuser.load_cloud(str(path))


def read_ply(path: str) -> np.ndarray:
    """Reads the vertex xyz of a PLY file (ascii or binary): (M, 3) float32 (see load_cloud)."""
    if not str(path).lower().endswith(".ply"):
        raise ValueError(f"{path}: not a .ply file (use load_cloud for other formats)")
    return _pcl_fuser.load_cloud(str(path))


def write_ply(path: str, points: np.ndarray) -> None:
    """Writes an (M, 3) float32/float64 array as a binary little-endian float32 PLY.

    Warns when float64 coordinates are large enough for float32 to lose more than a millimetre.
    """
    a = np.asarray(points)
    if a.dtype == np.float64 and a.size:
        far = float(np.nanmax(np.abs(np.where(np.isfinite(a), a, 0.0))))
        step = float(np.spacing(np.float32(far)))
        if step > 1e-3:
            warnings.warn(f"write_ply({path}): coordinates up to {far:.6g} m are stored as float32, "
                          f"{step:.3g} m apart there; subtract a common offset first", stacklevel=2)
    _pcl_fuser.write_ply(str(path), a)


def load_scan_folder(path: str) -> Tuple[List[str], List[np.ndarray]]:
    """The scans of a data folder (scan_*.ply, else every *.ply / *.pcd), sorted by name:
    (names = file stems, clouds)."""
    names, clouds = _pcl_fuser.load_scan_folder(str(path))
    return list(names), list(clouds)


def read_poses(path: str) -> Tuple[List[str], np.ndarray]:
    """Reads a pose file (.txt, .log, .tum, .json, .g2o, .kitti by extension): (names, (N, 4, 4) poses).

    names is empty for formats without names (.tum, .log, .g2o, .kitti, and a .txt in the KITTI
    layout: 12 numbers a line). Missing poses are NaN-filled.
    """
    d = _pcl_fuser.read_poses(str(path))
    return list(d["names"]), d["poses"]


def read_pose_graph(path: str) -> Tuple[np.ndarray, List[Edge]]:
    """Reads the nodes and edges of a .json (Open3D) or .g2o pose graph."""
    d = _pcl_fuser.read_poses(str(path))
    return d["poses"], [_edge(e) for e in d["edges"]]


def write_poses(path: str, names: Sequence[str], poses: np.ndarray,
                edges: Optional[Sequence[Edge]] = None) -> None:
    """Writes poses ((N, 4, 4)) in the format given by the extension (.txt needs one name per
    pose; .json and .g2o also keep edges)."""
    edge_dicts = None
    if edges is not None:
        edge_dicts = [dict(i=e.i, j=e.j, T_ij=e.T_ij, information=e.information, score=e.score,
                           fitness=e.fitness, rmse=e.rmse, accepted=e.accepted) for e in edges]
    _pcl_fuser.write_poses(str(path), [str(n) for n in names], np.asarray(poses, dtype=np.float64),
                           edge_dicts)


def read_tum(path: str) -> Tuple[np.ndarray, np.ndarray]:
    """Reads a TUM RGB-D trajectory (`timestamp tx ty tz qx qy qz qw`, camera -> world):
    (timestamps (N,), poses (N, 4, 4))."""
    if not str(path).lower().endswith(".tum"):
        raise ValueError(f"{path}: not a .tum file")
    d = _pcl_fuser.read_poses(str(path))
    return np.asarray(d["timestamps"], dtype=np.float64), d["poses"]


def write_tum(path: str, poses: np.ndarray, timestamps: Optional[Sequence[float]] = None) -> None:
    """Writes a TUM trajectory; timestamps default to the scan index."""
    _pcl_fuser.write_tum(str(path), np.asarray(poses, dtype=np.float64),
                         [] if timestamps is None else [float(t) for t in timestamps])


def write_kitti(path: str, poses: np.ndarray) -> None:
    """Writes a KITTI odometry pose file (12 row-major values of the 3x4 [R | t] a line, scan ->
    world) under any extension, e.g. KITTI's `poses/00.txt` or a KISS-ICP `*_poses_kitti.txt`
    (read_poses reads it back from `.txt` or `.kitti`)."""
    _pcl_fuser.write_kitti(str(path), np.asarray(poses, dtype=np.float64))


def evaluate(pred_poses: np.ndarray, gt_poses: np.ndarray,
             clouds: Optional[Sequence[np.ndarray]] = None) -> Dict[str, Any]:
    """Registration metrics over all pairs i < j (RR, RE/TE ECDFs, mean/median errors).

    A NaN/missing predicted pose counts as failed pairs. With clouds (in their sensor frames),
    also the scale-aware RR and the same summary over ground-truth-overlapping pairs.
    Returns the report as a dict (see core/metrics.hpp for the keys).

    The errors are those of the relative poses as given (DESIGN's metrics), so they depend on the
    frames: with scan frames far from their points (georeferenced data), a small rotation error
    is a large TE. Give sensor-centred frames; clouds are used at float32 precision.
    """
    if clouds is not None:
        clouds = _check_clouds(clouds)
    return json.loads(_pcl_fuser.evaluate(np.asarray(pred_poses, dtype=np.float64),
                                          np.asarray(gt_poses, dtype=np.float64), clouds))
