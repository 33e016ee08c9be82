"""Vectorised ray casting against a Scene's boxes (axis-aligned, yawed, tilted) and vertical cylinders.

All rays of one call share an origin (a camera centre), so per-primitive terms are scalars
and the work is a (rays x primitives) float32 array per primitive class, in ray chunks.
Primitives outside the view cone or beyond the range are culled first. Boxes whose yaw is a
multiple of 90 degrees are converted to world-aligned boxes once (cheaper slab test); boxes with a
tilt (Scene.box_tilt) take a full rotation per ray, the dearest test, so the scene keeps them few.
"""
import numpy as np

_EPS = 1e-5
_CHUNK = 8192


def _prepare(scene):
    cache = getattr(scene, "_raycast_cache", None)
    if cache is not None:
        return cache
    tilt = scene.box_tilt
    tilted = np.zeros(len(scene.box_yaw), dtype=bool) if tilt is None else \
        np.abs(tilt - np.eye(3)).reshape(len(tilt), 9).max(1) > 1e-12
    yaw = np.mod(scene.box_yaw, np.pi / 2)
    aligned = (np.minimum(yaw, np.pi / 2 - yaw) < 1e-9) & ~tilted
    yawed = ~aligned & ~tilted
    c, s = np.cos(scene.box_yaw[tilted]), np.sin(scene.box_yaw[tilted])
    rz = np.zeros((len(c), 3, 3))
    rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1], rz[:, 2, 2] = c, -s, s, c, 1.0
    quarter = np.round(scene.box_yaw / (np.pi / 2)).astype(np.int64) % 2 == 1
    half = scene.box_half.copy()
    half[quarter & aligned] = half[quarter & aligned][:, [1, 0, 2]]
    cyl = scene.cyl
    cache = {
        "aa_idx": np.nonzero(aligned)[0],
        "aa_lo": scene.box_center[aligned] - half[aligned],
        "aa_hi": scene.box_center[aligned] + half[aligned],
        "aa_r": np.linalg.norm(half[aligned], axis=1),
        "yb_idx": np.nonzero(yawed)[0],
        "yb_c": scene.box_center[yawed],
        "yb_h": scene.box_half[yawed],
        "yb_yaw": scene.box_yaw[yawed],
        "yb_r": np.linalg.norm(scene.box_half[yawed], axis=1),
        "ob_idx": np.nonzero(tilted)[0],
        "ob_c": scene.box_center[tilted],
        "ob_h": scene.box_half[tilted],
        "ob_rot": rz @ tilt[tilted] if tilt is not None else np.zeros((0, 3, 3)),  # world from box
        "ob_r": np.linalg.norm(scene.box_half[tilted], axis=1),
        "cy_c": np.stack([cyl[:, 0], cyl[:, 1], (cyl[:, 3] + cyl[:, 4]) / 2], axis=1),
        "cy_r": np.hypot(cyl[:, 2], (cyl[:, 4] - cyl[:, 3]) / 2),
    }
    scene._raycast_cache = cache
    return cache


def _cull(centers, radii, origin, axis, cos_half, max_range):
    if len(centers) == 0:
        return np.zeros(0, dtype=np.int64)
    v = centers - origin
    dist = np.linalg.norm(v, axis=1)
    near = dist - radii < max_range
    inside = dist <= radii
    half = np.arccos(np.clip(cos_half, -1, 1))
    extra = np.arcsin(np.clip(radii / np.maximum(dist, 1e-9), 0.0, 1.0))
    cosang = (v @ axis) / np.maximum(dist, 1e-9)
    return np.nonzero(near & (inside | (cosang > np.cos(np.minimum(np.pi, half + extra)))))[0]


def _slab_t(lo, hi, inv):
    """Entry distance of rays (inverse directions ``inv``: 3 arrays broadcasting to (R, P))
    into boxes [lo, hi] (P, 3) relative to the ray origin; inf where missed."""
    tn = tf = None
    for a in range(3):
        t1 = lo[:, a] * inv[a]
        t2 = hi[:, a] * inv[a]
        near = np.minimum(t1, t2)
        far = np.maximum(t1, t2, out=t1)
        tn = near if tn is None else np.maximum(tn, near, out=tn)
        tf = far if tf is None else np.minimum(tf, far, out=tf)
    miss = (tn > tf) | (tn <= _EPS)
    tn[miss] = np.inf
    return tn


def _box_normal(lo, hi, p):
    """Outward normal of the box face nearest to the surface points ``p`` (all (R, 3))."""
    dist = np.concatenate([np.abs(p - lo), np.abs(p - hi)], axis=1)
    k = np.argmin(dist, axis=1)
    n = np.zeros_like(p)
    n[np.arange(len(p)), k % 3] = np.where(k < 3, -1.0, 1.0)
    return n


def raycast(scene, origin, dirs, max_range=np.inf, chunk=512):
    """Cast unit rays ``dirs`` (R, 3) from ``origin`` (3,), world coordinates.

    Returns (t (R,) hit distance or inf, normal (R, 3) unit outward normal of the hit surface,
    dropout (R,) the hit primitive's material dropout). Rays are processed in consecutive
    chunks of ``chunk``; each chunk culls primitives against its own view cone, so callers
    should order rays in compact image tiles. ``max_range`` culls farther primitives.
    """
    cache = _prepare(scene)
    origin = np.asarray(origin, dtype=np.float64)
    dirs = np.asarray(dirs, dtype=np.float64)
    R = len(dirs)
    t_best = np.full(R, np.inf)
    normal = np.zeros((R, 3))
    drop = np.zeros(R)
    aa_c = (cache["aa_lo"] + cache["aa_hi"]) / 2
    for k0 in range(0, R, chunk):
        sl = slice(k0, min(R, k0 + chunk))
        t_best[sl], normal[sl], drop[sl] = _cast_chunk(scene, cache, aa_c, origin, dirs[sl], max_range)
    return t_best, normal, drop


def _cast_chunk(scene, cache, aa_c, origin, dirs, max_range):
    axis = dirs.sum(axis=0)
    axis /= max(np.linalg.norm(axis), 1e-12)
    cos_half = float(np.min(dirs @ axis)) - 1e-6
    aa = _cull(aa_c, cache["aa_r"], origin, axis, cos_half, max_range)
    yb = _cull(cache["yb_c"], cache["yb_r"], origin, axis, cos_half, max_range)
    ob = _cull(cache["ob_c"], cache["ob_r"], origin, axis, cos_half, max_range)
    cy = _cull(cache["cy_c"], cache["cy_r"], origin, axis, cos_half, max_range)
    d = dirs.astype(np.float32)
    d[np.abs(d) < 1e-12] = 1e-12  # no inf * 0
    R = len(d)
    rows = np.arange(R)
    inv = 1.0 / d
    t_all = np.full((R, 4), np.inf, dtype=np.float32)   # best t per primitive class
    j_all = np.zeros((R, 4), dtype=np.int64)
    aa_lo = (cache["aa_lo"][aa] - origin).astype(np.float32)
    aa_hi = (cache["aa_hi"][aa] - origin).astype(np.float32)
    if aa.size:
        t = _slab_t(aa_lo, aa_hi, (inv[:, :1], inv[:, 1:2], inv[:, 2:3]))
        j_all[:, 0] = np.argmin(t, axis=1)
        t_all[:, 0] = t[rows, j_all[:, 0]]
    yb_rel = cache["yb_c"][yb] - origin
    yc, ys = np.cos(cache["yb_yaw"][yb]), np.sin(cache["yb_yaw"][yb])
    yb_o = np.stack([yc * yb_rel[:, 0] + ys * yb_rel[:, 1], -ys * yb_rel[:, 0] + yc * yb_rel[:, 1], yb_rel[:, 2]], 1)
    yb_lo = (yb_o - cache["yb_h"][yb]).astype(np.float32)
    yb_hi = (yb_o + cache["yb_h"][yb]).astype(np.float32)
    if yb.size:
        yc32, ys32 = yc.astype(np.float32), ys.astype(np.float32)
        dx = yc32 * d[:, :1] + ys32 * d[:, 1:2]
        dy = -ys32 * d[:, :1] + yc32 * d[:, 1:2]
        with np.errstate(divide="ignore"):
            t = _slab_t(yb_lo, yb_hi, (1.0 / dx, 1.0 / dy, inv[:, 2:3]))
        j_all[:, 1] = np.argmin(t, axis=1)
        t_all[:, 1] = t[rows, j_all[:, 1]]
    cyl = scene.cyl[cy]
    ccx = (cyl[:, 0] - origin[0]).astype(np.float32)
    ccy = (cyl[:, 1] - origin[1]).astype(np.float32)
    cr2 = (cyl[:, 2] ** 2).astype(np.float32)
    cz0 = (cyl[:, 3] - origin[2]).astype(np.float32)
    cz1 = (cyl[:, 4] - origin[2]).astype(np.float32)
    if cy.size:
        cq = ccx * ccx + ccy * ccy - cr2
        dx, dy, dz = d[:, :1], d[:, 1:2], d[:, 2:3]
        a = dx * dx + dy * dy
        hb = ccx * dx + ccy * dy            # ray p = t d; |p_xy - c|^2 = r^2
        disc = hb * hb - a * cq
        with np.errstate(invalid="ignore", divide="ignore"):
            ts = (hb - np.sqrt(disc)) / a
        zs = ts * dz
        t = np.where((disc >= 0) & (ts > _EPS) & (zs >= cz0) & (zs <= cz1), ts, np.inf)
        for zc in (cz0, cz1):
            tc = zc * inv[:, 2:3]
            px, py = tc * dx - ccx, tc * dy - ccy
            ok = (tc > _EPS) & (px * px + py * py <= cr2)
            t = np.minimum(t, np.where(ok, tc, np.inf))
        j_all[:, 2] = np.argmin(t, axis=1)
        t_all[:, 2] = t[rows, j_all[:, 2]]

    ob_rot = cache["ob_rot"][ob]
    ob_o = np.einsum("pji,pj->pi", ob_rot, cache["ob_c"][ob] - origin)  # centres in the box frames
    ob_lo = (ob_o - cache["ob_h"][ob]).astype(np.float32)
    ob_hi = (ob_o + cache["ob_h"][ob]).astype(np.float32)
    if ob.size:
        dl = np.einsum("rj,pji->rpi", d, ob_rot.astype(np.float32))  # ray directions in the box frames
        dl[np.abs(dl) < 1e-12] = 1e-12
        t = _slab_t(ob_lo, ob_hi, (1.0 / dl[:, :, 0], 1.0 / dl[:, :, 1], 1.0 / dl[:, :, 2]))
        j_all[:, 3] = np.argmin(t, axis=1)
        t_all[:, 3] = t[rows, j_all[:, 3]]

    cls = np.argmin(t_all, axis=1)
    t_best = t_all[rows, cls].astype(np.float64)
    jb = j_all[rows, cls]
    hit = np.isfinite(t_best)
    normal = np.zeros((R, 3))
    drop = np.zeros(R)
    p = t_best[:, None] * dirs  # relative to the origin
    m = hit & (cls == 0)
    if m.any():
        normal[m] = _box_normal(aa_lo[jb[m]], aa_hi[jb[m]], p[m])
        drop[m] = scene.box_dropout[cache["aa_idx"][aa[jb[m]]]]
    m = hit & (cls == 1)
    if m.any():
        j = jb[m]
        c, s = yc[j], ys[j]
        pl = np.stack([c * p[m, 0] + s * p[m, 1], -s * p[m, 0] + c * p[m, 1], p[m, 2]], 1)
        nl = _box_normal(yb_lo[j], yb_hi[j], pl)
        normal[m] = np.stack([c * nl[:, 0] - s * nl[:, 1], s * nl[:, 0] + c * nl[:, 1], nl[:, 2]], 1)
        drop[m] = scene.box_dropout[cache["yb_idx"][yb[j]]]
    m = hit & (cls == 2)
    if m.any():
        j = jb[m]
        q = p[m]
        rx, ry = q[:, 0] - ccx[j], q[:, 1] - ccy[j]
        rr = np.hypot(rx, ry)
        on_side = np.abs(rr - np.sqrt(cr2[j])) < np.minimum(np.abs(q[:, 2] - cz0[j]), np.abs(q[:, 2] - cz1[j]))
        n = np.zeros((len(q), 3))
        n[:, 0] = np.where(on_side, rx / np.maximum(rr, 1e-12), 0)
        n[:, 1] = np.where(on_side, ry / np.maximum(rr, 1e-12), 0)
        n[:, 2] = np.where(on_side, 0.0, np.where(np.abs(q[:, 2] - cz1[j]) < np.abs(q[:, 2] - cz0[j]), 1.0, -1.0))
        normal[m] = n
        drop[m] = scene.cyl_dropout[cy[j]]
    m = hit & (cls == 3)
    if m.any():
        rot = ob_rot[jb[m]]
        nl = _box_normal(ob_lo[jb[m]], ob_hi[jb[m]], np.einsum("rji,rj->ri", rot, p[m]))
        normal[m] = np.einsum("rij,rj->ri", rot, nl)
        drop[m] = scene.box_dropout[cache["ob_idx"][ob[jb[m]]]]
    return t_best, normal, drop
