"""Smooth hand-held camera paths through the free space of a synthetic scene.

The path follows geodesic (grid BFS) routes between random waypoints in the free space
(>= ``clearance`` from walls and furniture), smoothed, with a speed profile including pauses.
Orientation: heading of motion + slow look-around + occasional fast turns, small pitch/roll
with occasional tilts; camera height 1-2 m.
"""
import numpy as np

PLAN_CELL = 0.1
DT = 0.1  # s between trajectory samples

_N8 = [(-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)]


def _dilate(mask, k):
    out = mask.copy()
    for _ in range(k):
        p = np.pad(out, 1, constant_values=False)
        acc = out.copy()
        for di, dj in _N8:
            acc |= p[1 + di:1 + di + out.shape[0], 1 + dj:1 + dj + out.shape[1]]
        out = acc
    return out


def free_map(scene, clearance=0.35):
    """(free grid at PLAN_CELL, its world origin): cells at least ``clearance`` from obstacles."""
    b = scene.blocked
    nx, ny = (b.shape[0] + 1) // 2, (b.shape[1] + 1) // 2
    pad = np.ones((2 * nx, 2 * ny), dtype=bool)
    pad[:b.shape[0], :b.shape[1]] = b
    coarse = pad.reshape(nx, 2, ny, 2).any(axis=(1, 3))
    return ~_dilate(coarse, int(np.ceil(clearance / PLAN_CELL))), scene.origin.copy()


def geodesic(free, start):
    """8-connected BFS distance (in steps) from ``start`` over ``free``; -1 unreachable."""
    dist = np.full(free.shape, -1, dtype=np.int32)
    dist[start] = 0
    front = np.zeros(free.shape, dtype=bool)
    front[start] = True
    step = 0
    while front.any():
        step += 1
        p = np.pad(front, 1, constant_values=False)
        nxt = np.zeros_like(front)
        for di, dj in _N8:
            nxt |= p[1 + di:1 + di + free.shape[0], 1 + dj:1 + dj + free.shape[1]]
        nxt &= free & (dist < 0)
        dist[nxt] = step
        front = nxt
    return dist


def _descend(dist, cell):
    """Grid path from ``cell`` down the distance field to its zero."""
    path = [cell]
    i, j = cell
    while dist[i, j] > 0:
        best = None
        for di, dj in _N8:
            a, b = i + di, j + dj
            if 0 <= a < dist.shape[0] and 0 <= b < dist.shape[1] and 0 <= dist[a, b] < dist[i, j]:
                if best is None or dist[a, b] < dist[best] or (dist[a, b] == dist[best] and di * dj == 0):
                    best = (a, b)
        i, j = best
        path.append(best)
    return path


def _smooth(x, sigma_samples):
    if sigma_samples <= 0 or len(x) < 3:
        return x
    r = int(3 * sigma_samples)
    k = np.exp(-0.5 * (np.arange(-r, r + 1) / sigma_samples) ** 2)
    k /= k.sum()
    pad = np.concatenate([np.repeat(x[:1], r, 0), x, np.repeat(x[-1:], r, 0)], 0)
    if x.ndim == 1:
        return np.convolve(pad, k, mode="valid")
    return np.stack([np.convolve(pad[:, c], k, mode="valid") for c in range(x.shape[1])], 1)


def plan_route(scene, rng, n_waypoints, loop):
    """Polyline (K, 2) in world xy through random waypoints in the main free component."""
    free, origin = free_map(scene)
    cells = np.argwhere(free)
    if len(cells) == 0:
        free, origin = free_map(scene, clearance=0.2)
        cells = np.argwhere(free)
        if len(cells) == 0:
            raise RuntimeError("scene has no free space for the camera")
    best = None
    for _ in range(4):  # pick the largest connected free component
        d0 = geodesic(free, tuple(cells[int(rng.integers(0, len(cells)))]))
        size = int((d0 >= 0).sum())
        if best is None or size > best[0]:
            best = (size, d0)
        if size > 0.6 * len(cells):
            break
    comp = np.argwhere(best[1] >= 0)
    cur = tuple(comp[int(rng.integers(0, len(comp)))])
    first = cur
    route = [cur]
    for k in range(n_waypoints):
        if loop and k == n_waypoints - 1:
            target = first
        else:
            dc = geodesic(free, cur)
            reach = np.argwhere(dc >= 0)
            steps = dc[dc >= 0]
            far = reach[(steps >= 10) & (steps <= 45)]  # 1..4.5 m away along the route
            cand = far if len(far) else reach
            target = tuple(cand[int(rng.integers(0, len(cand)))])
        dt_ = geodesic(free, target)
        route += _descend(dt_, cur)[1:]
        cur = target
    xy = origin + (np.array(route, dtype=np.float64) + 0.5) * PLAN_CELL
    return xy, free, origin


def _bumps(rng, t, rate, amp_lo, amp_hi, dur_lo, dur_hi, step=False):
    """Sum of random smooth events: gaussian bumps, or smoothed persistent steps."""
    out = np.zeros_like(t)
    n = rng.poisson(rate * (t[-1] - t[0] + DT))
    for _ in range(n):
        t0 = rng.uniform(t[0], t[-1])
        a = rng.uniform(amp_lo, amp_hi) * rng.choice([-1, 1])
        w = rng.uniform(dur_lo, dur_hi)
        if step:
            out += a * 0.5 * (1 + np.tanh((t - t0) / (w / 3)))  # logistic step, width ~w
        else:
            out += a * np.exp(-0.5 * ((t - t0) / (w / 4)) ** 2)
    return out


def _route_positions(scene, rng, duration, speed, loop, pause_prob=0.3):
    """Walk along a planned route at ``speed`` (m/s, varied per run) with pauses: sample
    times (K,), route polyline samples ``sm`` with arc lengths ``ss``, and arc length per sample."""
    n_wp = max(2, int(np.ceil(duration * speed / 2.5)))
    xy, free, origin = plan_route(scene, rng, n_wp, loop)
    # arc-length resampling and smoothing (keep raw points where smoothing cuts into obstacles)
    seg = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    s = np.concatenate([[0], np.cumsum(seg)])
    if s[-1] < 1e-6:
        xy = xy[:1] + np.array([[0, 0], [0.01, 0]])
        s = np.array([0, 0.01])
    ss = np.arange(0, s[-1] + 1e-9, 0.05)
    raw = np.stack([np.interp(ss, s, xy[:, 0]), np.interp(ss, s, xy[:, 1])], 1)
    sm = _smooth(raw, 6.0)
    ij = np.floor((sm - origin) / PLAN_CELL).astype(int)
    ij = np.clip(ij, 0, np.array(free.shape) - 1)
    bad = ~free[ij[:, 0], ij[:, 1]]
    sm[bad] = raw[bad]
    # speed profile with pauses: time -> arc length
    times, arc = [0.0], [0.0]
    pos, t = 0.0, 0.0
    while pos < ss[-1]:
        v = speed * rng.uniform(0.5, 1.5)
        run = rng.uniform(1.0, 4.0)
        n = max(1, int(run / DT))
        for _ in range(n):
            pos = min(ss[-1], pos + v * DT)
            t += DT
            times.append(t); arc.append(pos)
        if rng.random() < pause_prob:
            for _ in range(int(rng.uniform(0.8, 3.0) / DT)):
                t += DT
                times.append(t); arc.append(pos)
    while t < duration:  # short route (cramped free space): stand and look around
        t += DT
        times.append(t); arc.append(pos)
    times, arc = np.array(times), _smooth(np.array(arc), 3.0)
    return times, ss, sm, arc


def _camera_height(scene, rng, times):
    return np.clip(rng.uniform(1.2, 1.7) + rng.uniform(0, 0.15) * np.sin(
        2 * np.pi * times / rng.uniform(5, 15) + rng.uniform(0, 6.3)), 1.0, min(2.0, scene.height - 0.3))


def camera_trajectory(scene, rng, duration, loop=False):
    """Camera poses (K, 4, 4) camera->world sampled every DT seconds, about ``duration`` s long."""
    speed = rng.uniform(0.15, 0.45)
    times, ss, sm, arc = _route_positions(scene, rng, duration, speed, loop)
    px = np.interp(arc, ss, sm[:, 0])
    py = np.interp(arc, ss, sm[:, 1])
    # heading of motion, held through pauses
    tx, ty = np.interp(arc + 0.3, ss, sm[:, 0]) - px, np.interp(arc + 0.3, ss, sm[:, 1]) - py
    moving = np.hypot(tx, ty) > 1e-3
    heading = np.unwrap(np.arctan2(ty, tx))
    if moving.any():
        idx = np.maximum.accumulate(np.where(moving, np.arange(len(times)), 0))
        first = int(np.argmax(moving))
        idx[:first] = first
        heading = np.unwrap(np.arctan2(ty, tx)[idx])
    heading = _smooth(heading, 8.0)
    look = sum(rng.uniform(0.2, 0.7) * np.sin(2 * np.pi * times / rng.uniform(5, 20) + rng.uniform(0, 2 * np.pi))
               for _ in range(2))
    turns = _bumps(rng, times, 1 / 12, np.radians(40), np.radians(150), 0.8, 2.0, step=True)
    yaw = heading + look + turns
    yaw = yaw + _open_view_offset(scene, px, py, yaw, rng)
    if loop:  # end the circuit looking as at the start
        ramp = np.clip((times - times[-1] + 4.0) / 4.0, 0, 1)
        yaw += (np.angle(np.exp(1j * (yaw[0] - yaw[-1])))) * ramp
    pitch = (np.radians(rng.uniform(-25, 5)) + np.radians(rng.uniform(2, 8)) * np.sin(
        2 * np.pi * times / rng.uniform(6, 15) + rng.uniform(0, 6.3)) +
        _bumps(rng, times, 1 / 20, np.radians(10), np.radians(30), 1.5, 3.0))
    roll = (np.radians(rng.normal(0, 1.5)) + np.radians(rng.uniform(0, 2.5)) * np.sin(
        2 * np.pi * times / rng.uniform(4, 12) + rng.uniform(0, 6.3)) +
        _bumps(rng, times, 1 / 30, np.radians(3), np.radians(10), 1.0, 2.5))
    z = _camera_height(scene, rng, times)
    return poses_from_angles(np.stack([px, py, z], 1), yaw, pitch, roll)


def _sight(scene, px, py, ang, max_dist=3.5):
    """Free horizontal line of sight (m, in 0.1 m steps from 0.2 m, max_dist + 0.1 if nothing is
    hit) from (px, py) along the angles ``ang``; the inputs broadcast together."""
    steps = np.arange(0.2, max_dist + 0.01, 0.1)
    px, py, ang = np.broadcast_arrays(np.asarray(px, float), np.asarray(py, float), np.asarray(ang, float))
    x = px[..., None] + np.cos(ang)[..., None] * steps
    y = py[..., None] + np.sin(ang)[..., None] * steps
    i = np.clip(((x - scene.origin[0]) / 0.05).astype(int), 0, scene.blocked.shape[0] - 1)
    j = np.clip(((y - scene.origin[1]) / 0.05).astype(int), 0, scene.blocked.shape[1] - 1)
    hit = scene.blocked[i, j]
    first = np.where(hit.any(axis=-1), hit.argmax(axis=-1), len(steps))
    return np.concatenate([steps, [steps[-1] + 0.1]])[first]


def _open_view_offset(scene, px, py, yaw, rng):
    """Yaw correction (K,) turning the camera away from nearby walls/furniture: among offsets
    within +-90 deg, prefer the one with the longest free horizontal line of sight (capped at
    3.5 m), penalising large offsets; smoothed over ~1.5 s."""
    offsets = np.radians(np.arange(-90, 91, 15))
    sight = _sight(scene, px[:, None], py[:, None], yaw[:, None] + offsets[None, :])  # (K, O)
    score = sight - rng.uniform(0.4, 1.2) * np.abs(offsets)[None, :]
    best = offsets[np.argmax(score, axis=1)]
    return _smooth(best, 15.0)


def poses_from_angles(pos, yaw, pitch, roll):
    """Camera->world poses (x right, y down, z forward) from position and yaw/pitch/roll."""
    K = len(pos)
    f = np.stack([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), np.sin(pitch)], 1)
    right = np.stack([np.sin(yaw), -np.cos(yaw), np.zeros(K)], 1)   # f x z_world, normalised
    down = np.cross(f, right)
    cr, sr = np.cos(roll)[:, None], np.sin(roll)[:, None]
    x = cr * right + sr * down
    y = -sr * right + cr * down
    T = np.tile(np.eye(4), (K, 1, 1))
    T[:, :3, 0], T[:, :3, 1], T[:, :3, 2], T[:, :3, 3] = x, y, f, pos
    return T


def _pick_target(scene, rng, x, y, z, yaw_now):
    """A gaze target: the first obstacle (wall or furniture) 0.8-3 m away along a horizontal
    bearing, preferring bearings near the current one, at a height below the camera's."""
    bearings = np.radians(np.arange(0.0, 360.0, 10.0))
    sight = _sight(scene, x, y, bearings)
    hit = (sight >= 0.8) & (sight <= 3.0)
    ok = hit if hit.any() else sight >= 0.8
    if not ok.any():
        ok = sight >= sight.max()
    turn = np.abs(np.angle(np.exp(1j * (bearings - yaw_now)))) if yaw_now is not None else np.zeros_like(bearings)
    score = np.where(ok, -turn / np.radians(rng.uniform(30, 90)) + rng.gumbel(size=len(bearings)), -np.inf)
    b = bearings[int(np.argmax(score))]
    dist = sight[int(np.argmax(score))] - 0.05 if hit.any() else rng.uniform(1.5, 3.0)
    return np.array([x + dist * np.cos(b), y + dist * np.sin(b), rng.uniform(0.3, min(1.4, z - 0.1))])


def _hand_sway(rng, times, amp_lo, amp_hi, per_lo, per_hi):
    return rng.uniform(amp_lo, amp_hi) * np.sin(2 * np.pi * times / rng.uniform(per_lo, per_hi) + rng.uniform(0, 6.3))


def scanning_trajectory(scene, rng, duration):
    """Camera poses (K, 4, 4) of a slow hand-held scan, as recorded for RGB-D reconstruction: the
    camera drifts along a short route (0.08-0.35 m/s, few pauses) while looking at surface points
    0.8-3 m away and below it (tables, shelves, walls), switching target every 5-20 s, with hand
    sway. Frame-to-frame motion is mostly translation plus the rotation that keeps the target in
    view (a few cm per degree, as between consecutive real RGB-D frames), where the walk-through
    trajectory turns and looks around (under 1 cm per degree)."""
    speed = rng.uniform(0.08, 0.35)
    times, ss, sm, arc = _route_positions(scene, rng, duration, speed, loop=False, pause_prob=0.1)
    px = np.interp(arc, ss, sm[:, 0]) + _hand_sway(rng, times, 0.0, 0.02, 1.0, 4.0)
    py = np.interp(arc, ss, sm[:, 1]) + _hand_sway(rng, times, 0.0, 0.02, 1.0, 4.0)
    z = _camera_height(scene, rng, times) + _hand_sway(rng, times, 0.0, 0.015, 1.0, 4.0)
    K = len(times)
    yaw_raw, pitch_raw = np.zeros(K), np.zeros(K)
    target, switch_at, yaw_now = None, 0.0, None
    for k in range(K):
        if target is not None:
            dx, dy = target[0] - px[k], target[1] - py[k]
            d = np.hypot(dx, dy)
            visible = 0.8 <= d <= 4.0 and _sight(scene, px[k], py[k], np.arctan2(dy, dx)) >= min(d, 3.5) - 0.3
        if target is None or times[k] >= switch_at or not visible:
            target = _pick_target(scene, rng, px[k], py[k], z[k], yaw_now)
            switch_at = times[k] + rng.uniform(5.0, 20.0)
        g = target - np.array([px[k], py[k], z[k]])
        yaw_raw[k] = np.arctan2(g[1], g[0])
        pitch_raw[k] = np.arctan2(g[2], np.hypot(g[0], g[1]))
        yaw_now = yaw_raw[k]
    settle = rng.uniform(8.0, 15.0)  # samples: a target switch turns the camera over ~1-2 s
    yaw = _smooth(np.unwrap(yaw_raw), settle) + np.radians(_hand_sway(rng, times, 0.1, 0.8, 2.0, 6.0))
    pitch = np.clip(_smooth(pitch_raw, settle) + np.radians(_hand_sway(rng, times, 0.1, 0.8, 2.0, 6.0)),
                    np.radians(-60), np.radians(15))
    roll = np.radians(rng.normal(0, 1.5) + _hand_sway(rng, times, 0.0, 1.0, 3.0, 10.0))
    return poses_from_angles(np.stack([px, py, z], 1), yaw, pitch, roll)


def adjacent_motion(poses):
    """Motion between consecutive poses (N, 4, 4): (N-1, 2) array of translation (m) and
    rotation angle (deg) of T_k^-1 T_k+1."""
    poses = np.asarray(poses, dtype=np.float64)
    rel = np.linalg.inv(poses[:-1]) @ poses[1:]
    cos = np.clip((np.trace(rel[:, :3, :3], axis1=1, axis2=2) - 1.0) / 2.0, -1.0, 1.0)
    return np.stack([np.linalg.norm(rel[:, :3, 3], axis=1), np.degrees(np.arccos(cos))], 1)
