"""Nearest-neighbour distances and overlap ratios between point sets (numpy only).

Uses scipy's cKDTree when available, otherwise a voxel hash with cell = radius: the 27
neighbouring cells of each query are scanned via sorted cell keys + searchsorted.
"""
import numpy as np

try:  # optional acceleration
    from scipy.spatial import cKDTree as _KDTree
except ImportError:  # pragma: no cover - depends on the interpreter
    _KDTree = None


def nn_distance(query, ref, radius, use_scipy=True):
    """Distance from each query point to its nearest ref point, ``inf`` beyond ``radius``."""
    query = np.asarray(query, dtype=np.float64).reshape(-1, 3)
    ref = np.asarray(ref, dtype=np.float64).reshape(-1, 3)
    if radius <= 0:
        raise ValueError(f"radius must be positive, got {radius}")
    if len(query) == 0:
        return np.zeros(0)
    if len(ref) == 0:
        return np.full(len(query), np.inf)
    if use_scipy and _KDTree is not None:
        d, _ = _KDTree(ref).query(query, k=1, distance_upper_bound=radius)
        return d
    return _grid_nn(query, ref, radius)


def _grid_nn(query, ref, radius):
    origin = np.minimum(query.min(0), ref.min(0)) - 2 * radius
    rc = np.floor((ref - origin) / radius).astype(np.int64)
    qc = np.floor((query - origin) / radius).astype(np.int64)
    dims = np.maximum(rc.max(0), qc.max(0)) + 3

    def key(c):
        return (c[:, 0] * dims[1] + c[:, 1]) * dims[2] + c[:, 2]

    order = np.argsort(key(rc), kind="stable")
    rkeys, rsorted = key(rc)[order], ref[order]
    best = np.full(len(query), np.inf)
    for off in np.array(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1], indexing="ij")).reshape(3, -1).T:
        k = key(qc + off)
        lo, hi = np.searchsorted(rkeys, k, "left"), np.searchsorted(rkeys, k, "right")
        count = hi - lo
        active = np.nonzero(count > 0)[0]
        j = 0
        while active.size:
            d = np.linalg.norm(rsorted[lo[active] + j] - query[active], axis=1)
            best[active] = np.minimum(best[active], d)
            j += 1
            active = active[count[active] > j]
    best[best > radius] = np.inf
    return best


def overlap_ratio(src_world, dst_world, radius=0.05, max_points=4000, seed=0):
    """Fraction of (a subsample of) ``src_world`` with a ``dst_world`` point within ``radius``."""
    src = np.asarray(src_world)
    if len(src) == 0:
        return 0.0
    if len(src) > max_points:
        src = src[np.random.default_rng(seed).choice(len(src), max_points, replace=False)]
    return float(np.mean(np.isfinite(nn_distance(src, dst_world, radius))))


def overlap_matrix(seq, radius=0.05, max_points=4000):
    """(N, N) matrix with entry (i, j) = overlap of scan i onto scan j under the GT poses."""
    world = seq.world_clouds()
    n = len(world)
    out = np.eye(n)
    for i in range(n):
        for j in range(n):
            if i != j:
                out[i, j] = overlap_ratio(world[i], world[j], radius, max_points, seed=i * n + j)
    return out
