"""Synthetic indoor scenes built from analytic primitives (boxes, yawed and tilted boxes, vertical cylinders).

A scene is one to three rooms (rectangles or L-shapes, joined by doors) on a 5 cm grid:
walls are boxes along the room boundaries, split around door and window openings, with
floor/ceiling slabs and furniture-like solids (cabinets, tables, chairs, shelves, sofas,
bins, lamps, pillars, clutter on top surfaces, pictures and radiators on the walls). With ``tilt``
> 0, surfaces off the room's axes as well: chair and sofa backs that lean back, boards leaning
against walls, slabs (books, screens, frames) leaning on top surfaces, clutter lying askew on them
and boxes and bags strewn askew on the floor.
World frame: z up, floor at z = 0.
"""
from dataclasses import dataclass

import numpy as np

CELL = 0.05        # layout grid (m)
WALL_T = 0.10      # wall thickness (m)


@dataclass
class Scene:
    box_center: np.ndarray   # (B, 3)
    box_half: np.ndarray     # (B, 3) half extents in the box frame
    box_yaw: np.ndarray      # (B,) rotation about z
    box_dropout: np.ndarray  # (B,) extra per-surface dropout probability (dark/shiny material)
    cyl: np.ndarray          # (C, 5): cx, cy, radius, z0, z1
    cyl_dropout: np.ndarray  # (C,)
    height: float            # ceiling height
    origin: np.ndarray       # (2,) world xy of grid cell (0, 0) corner
    room_id: np.ndarray      # (nx, ny) int, -1 outside
    blocked: np.ndarray      # (nx, ny) bool: wall or furniture footprint (walking obstacle)
    layout: str
    box_tilt: np.ndarray = None  # (B, 3, 3) rotation applied before the yaw (None: no box is tilted)


class _Builder:
    def __init__(self, tilter=None):
        self.boxes, self.cyls, self.tilts = [], [], []
        self.tilter = tilter

    def box(self, center, half, yaw=0.0, dropout=0.0, tilt=None):
        self.boxes.append((*center, *half, yaw, dropout))
        self.tilts.append(np.eye(3) if tilt is None else tilt)

    def cyl(self, cx, cy, r, z0, z1, dropout=0.0):
        self.cyls.append((cx, cy, r, z0, z1, dropout))


def _snap(v):
    return np.round(np.asarray(v) / CELL) * CELL


def _rotation(axis, angle):
    """Rotation by ``angle`` (rad) about the unit ``axis`` (Rodrigues)."""
    x, y, z = axis
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


class _Tilter:
    """Where and how far the surfaces off the room's axes lean. It draws from a stream of its own, so a
    scene with ``tilt`` > 0 is the scene of ``tilt`` = 0 (same rooms, furniture and clutter) plus the
    leaning surfaces. ``tilt`` in [0, 1] scales how often each kind appears."""

    def __init__(self, rng, tilt):
        self.rng, self.p = rng, float(tilt)

    def chance(self, share):
        return self.rng.random() < share * self.p

    def lean(self, center, half, angle_deg):
        """A part standing on its bottom face leant back (towards local -y) about its bottom edge
        by U(angle_deg): (centre, rotation)."""
        a = np.radians(self.rng.uniform(*angle_deg))
        rot = _rotation((1.0, 0.0, 0.0), a)
        pivot = np.array([center[0], center[1] - half[1], center[2] - half[2]])
        return pivot + rot @ np.array([0.0, half[1], half[2]]), rot

    def askew(self, half, angle_deg):
        """A random tilt about a horizontal axis and how far it lifts the lowest corner of a box with
        ``half`` extents: (rotation, height of the centre above the supporting surface)."""
        phi = self.rng.uniform(-np.pi, np.pi)
        a = np.radians(self.rng.uniform(*angle_deg)) * (1 if self.rng.random() < 0.5 else -1)
        rot = _rotation((np.cos(phi), np.sin(phi), 0.0), a)
        return rot, float(np.abs(rot[2]) @ np.asarray(half))


def _make_rects(rng, layout):
    """Return list of (x0, y0, x1, y1, room) rectangles on the grid, in metres."""
    u = rng.uniform
    if layout == "rect":
        w = u(3.0, 10.0)
        d = u(max(3.0, w / 3), min(10.0, w * 3))
        return [(0, 0, w, d, 0)]
    if layout == "L":
        w, d = u(4.0, 10.0), u(4.0, 10.0)
        cw, cd = u(0.3, 0.6) * w, u(0.3, 0.6) * d
        return [(0, 0, w, d - cd, 0), (0, d - cd, w - cw, d, 0)]
    if layout in ("two_rooms", "three_rooms"):
        w1, d1 = u(3.0, 7.0), u(3.0, 7.0)
        w2, d2 = u(3.0, 7.0), u(3.0, 7.0)
        y0 = u(max(-d2 + 1.6, -2.0), d1 - 1.6)
        rects = [(0, 0, w1, d1, 0), (w1, y0, w1 + w2, y0 + d2, 1)]
        if layout == "three_rooms":
            # third room north of room 0 or room 1, sharing >= 1.6 m of wall
            base = rects[int(rng.integers(0, 2))]
            w3, d3 = u(3.0, 6.0), u(3.0, 5.0)
            lo, hi = base[0] - w3 + 1.6, base[2] - 1.6
            x0 = u(lo, hi)
            top = max(r[3] for r in rects if r[0] < x0 + w3 and r[2] > x0)
            if top - base[3] > 1e-6:  # the other room sticks out above: put room 3 on the top
                base_top = top
            else:
                base_top = base[3]
            rects.append((x0, base_top, x0 + w3, base_top + d3, 2))
        return rects
    raise ValueError(f"unknown layout '{layout}' (rect, L, two_rooms, three_rooms)")


def _rasterise(rects):
    rects = [(*_snap(r[:4]), r[4]) for r in rects]
    xs = [v for r in rects for v in (r[0], r[2])]
    ys = [v for r in rects for v in (r[1], r[3])]
    origin = np.array([min(xs) - 1.0, min(ys) - 1.0])
    nx = int(round((max(xs) - origin[0] + 1.0) / CELL))
    ny = int(round((max(ys) - origin[1] + 1.0) / CELL))
    grid = np.full((nx, ny), -1, dtype=np.int32)
    for x0, y0, x1, y1, rid in rects:
        i0, i1 = int(round((x0 - origin[0]) / CELL)), int(round((x1 - origin[0]) / CELL))
        j0, j1 = int(round((y0 - origin[1]) / CELL)), int(round((y1 - origin[1]) / CELL))
        region = grid[i0:i1, j0:j1]
        region[region < 0] = rid  # earlier rooms keep overlapping cells
    return rects, origin, grid


def _boundary_segments(grid):
    """Wall segments between cells of different room id: (axis, line, s0, s1, id_a, id_b) in cells.

    axis 0: wall at x-line ``line`` spanning y cells [s0, s1); axis 1: y-line, x cells."""
    segs = []
    for axis in (0, 1):
        g = grid if axis == 0 else grid.T
        a, b = g[:-1], g[1:]
        diff = a != b
        for line in np.nonzero(diff.any(axis=1))[0]:
            pair = np.where(diff[line], np.minimum(a[line], b[line]) * 1000 + np.maximum(a[line], b[line]), -10**9)
            change = np.nonzero(np.diff(pair) != 0)[0] + 1
            starts = np.concatenate([[0], change])
            ends = np.concatenate([change, [len(pair)]])
            for s0, s1 in zip(starts, ends):
                if pair[s0] == -10**9:
                    continue
                segs.append((axis, int(line) + 1, int(s0), int(s1), int(a[line, s0]), int(b[line, s0])))
    return segs


def _openings(rng, length, internal, height):
    """Openings along a wall of ``length`` m: list of (s0, s1, z_bottom, z_top)."""
    out = []

    def place(width, zb, zt):
        if length - 0.3 < width:
            return
        for _ in range(10):
            s0 = rng.uniform(0.15, length - 0.15 - width)
            if all(s0 + width + 0.2 < o[0] or s0 > o[1] + 0.2 for o in out):
                out.append((s0, s0 + width, zb, zt))
                return

    if internal:
        place(rng.uniform(0.9, 1.2), 0.0, min(rng.uniform(2.0, 2.2), height - 0.1))
        if length > 4.0 and rng.random() < 0.25:
            place(rng.uniform(0.9, 2.0), 0.0, min(rng.uniform(2.0, 2.3), height - 0.1))
        return out
    if length > 1.6 and rng.random() < 0.12:
        place(rng.uniform(0.85, 1.0), 0.0, min(rng.uniform(2.0, 2.2), height - 0.1))
    for _ in range(int(rng.integers(0, 1 + int(length / 2.5)))):
        if rng.random() < 0.6:
            top = min(rng.uniform(1.9, 2.4), height - 0.15)
            place(rng.uniform(0.6, min(2.2, max(0.7, length - 0.6))), rng.uniform(0.6, 1.0), top)
    return out


def _add_walls(rng, b, grid, origin, height, reserved):
    segs = _boundary_segments(grid)
    door_cells = []
    walls = []  # (axis, fixed, s0, s1) in metres, for wall-mounted items
    for axis, line, c0, c1, ida, idb in segs:
        fixed = origin[axis] + line * CELL
        s_lo = origin[1 - axis] + c0 * CELL
        length = (c1 - c0) * CELL
        internal = ida >= 0 and idb >= 0
        holes = sorted(_openings(rng, length, internal, height))
        # solid pieces along the wall, walls extended by half a thickness to close corners
        edges = [-WALL_T / 2]
        for h0, h1, zb, zt in holes:
            edges += [h0, h1]
        edges.append(length + WALL_T / 2)
        pieces = []
        for k in range(0, len(edges), 2):
            pieces.append((edges[k], edges[k + 1], 0.0, height))
        for h0, h1, zb, zt in holes:
            if zb > 0:
                pieces.append((h0, h1, 0.0, zb))
            pieces.append((h0, h1, zt, height))
            if zb == 0.0:
                door_cells.append((axis, fixed, s_lo + (h0 + h1) / 2, h1 - h0))
        for p0, p1, z0, z1 in pieces:
            if p1 - p0 < 1e-6 or z1 - z0 < 1e-6:
                continue
            mid = s_lo + (p0 + p1) / 2
            center = [fixed, mid, (z0 + z1) / 2] if axis == 0 else [mid, fixed, (z0 + z1) / 2]
            half = [WALL_T / 2, (p1 - p0) / 2, (z1 - z0) / 2] if axis == 0 else \
                [(p1 - p0) / 2, WALL_T / 2, (z1 - z0) / 2]
            b.box(center, half)
        walls.append((axis, fixed, s_lo, s_lo + length, ida, idb, holes))
    # keep a walking corridor through every door
    for axis, fixed, mid, width in door_cells:
        _mark_rect(reserved, origin, axis, fixed, mid, depth=1.0, width=width + 0.3)
    return walls


def _mark_rect(mask, origin, axis, fixed, mid, depth, width):
    if axis == 0:
        x0, x1, y0, y1 = fixed - depth, fixed + depth, mid - width / 2, mid + width / 2
    else:
        x0, x1, y0, y1 = mid - width / 2, mid + width / 2, fixed - depth, fixed + depth
    i0, i1 = [int(np.clip(np.floor((v - origin[0]) / CELL), 0, mask.shape[0])) for v in (x0, x1)]
    j0, j1 = [int(np.clip(np.floor((v - origin[1]) / CELL), 0, mask.shape[1])) for v in (y0, y1)]
    mask[i0:i1 + 1, j0:j1 + 1] = True


def _footprint(origin, shape, x, y, yaw, hx, hy, margin):
    """Boolean mask of grid cells whose centre lies in the yawed rectangle (+ margin)."""
    r = np.hypot(hx, hy) + margin
    i0 = max(0, int((x - r - origin[0]) / CELL)); i1 = min(shape[0], int((x + r - origin[0]) / CELL) + 2)
    j0 = max(0, int((y - r - origin[1]) / CELL)); j1 = min(shape[1], int((y + r - origin[1]) / CELL) + 2)
    if i0 >= i1 or j0 >= j1:
        return None, None
    cx = origin[0] + (np.arange(i0, i1) + 0.5) * CELL - x
    cy = origin[1] + (np.arange(j0, j1) + 0.5) * CELL - y
    c, s = np.cos(yaw), np.sin(yaw)
    lx = c * cx[:, None] + s * cy[None, :]
    ly = -s * cx[:, None] + c * cy[None, :]
    inside = (np.abs(lx) <= hx + margin) & (np.abs(ly) <= hy + margin)
    return (slice(i0, i1), slice(j0, j1)), inside


def _claim(origin, free, blocked, x, y, yaw, hx, hy, margin):
    """Take the floor under a yawed rectangle for an item if all of it is free: True, and the cells
    are no longer free and are walking obstacles; False (nothing changed) where any is taken."""
    win, inside = _footprint(origin, free.shape, x, y, yaw, hx, hy, margin)
    if win is None or not inside.any() or not free[win][inside].all():
        return False
    free[win] &= ~inside
    blocked[win] |= inside
    return True


# ---------------------------------------------------------------- furniture in local frames
# Each maker returns (parts, hx, hy, surfaces): parts are ('box', (cx, cy, cz), (hx, hy, hz), yaw[, 'back'])
# or ('cyl', (cx, cy), r, z0, z1); local -y is the back (placed against walls); a 'back' may lean back;
# surfaces are (cx, cy, z, hx, hy) rectangles that can carry clutter.

def _cabinet(rng, height):
    hx, hy, h = rng.uniform(0.2, 1.0), rng.uniform(0.2, 0.45), rng.uniform(0.4, min(2.1, height - 0.2))
    parts = [("box", (0, 0, h / 2), (hx, hy, h / 2), 0.0)]
    if rng.random() < 0.5:  # plinth recess + doors gap make the front less flat
        parts = [("box", (0, -0.02, 0.05), (hx - 0.02, hy - 0.04, 0.05), 0.0),
                 ("box", (0, 0, (h + 0.1) / 2), (hx, hy, (h - 0.1) / 2), 0.0)]
    return parts, hx, hy, [(0, 0, h, hx, hy)] if h < 1.6 else []


def _table(rng, height):
    hx, hy = rng.uniform(0.35, 1.0), rng.uniform(0.3, 0.55)
    h, top, leg = rng.uniform(0.68, 0.78), rng.uniform(0.02, 0.05), rng.uniform(0.02, 0.035)
    parts = [("box", (0, 0, h - top / 2), (hx, hy, top / 2), 0.0)]
    if rng.random() < 0.2:
        parts.append(("cyl", (0, 0), rng.uniform(0.04, 0.08), 0.0, h - top))
    else:
        for sx in (-1, 1):
            for sy in (-1, 1):
                parts.append(("box", (sx * (hx - leg - 0.03), sy * (hy - leg - 0.03), (h - top) / 2),
                              (leg, leg, (h - top) / 2), 0.0))
    return parts, hx, hy, [(0, 0, h, hx, hy)]


def _chair(rng, height):
    hs, seat_h, leg = rng.uniform(0.2, 0.26), rng.uniform(0.42, 0.5), rng.uniform(0.012, 0.025)
    back_h = rng.uniform(0.35, 0.5)
    parts = [("box", (0, 0, seat_h), (hs, hs, 0.025), 0.0),
             ("box", (0, -hs + 0.02, seat_h + back_h / 2), (hs, 0.02, back_h / 2), 0.0, "back")]
    for sx in (-1, 1):
        for sy in (-1, 1):
            parts.append(("box", (sx * (hs - leg), sy * (hs - leg), (seat_h - 0.025) / 2),
                          (leg, leg, (seat_h - 0.025) / 2), 0.0))
    return parts, hs, hs, []


def _shelf(rng, height):
    hx, hy = rng.uniform(0.3, 0.8), rng.uniform(0.14, 0.22)
    h, t = rng.uniform(0.9, min(2.2, height - 0.15)), 0.018
    n = int(rng.integers(3, 7))
    parts = [("box", (sx * (hx - t), 0, h / 2), (t, hy, h / 2), 0.0) for sx in (-1, 1)]
    if rng.random() < 0.7:
        parts.append(("box", (0, -hy + 0.005, h / 2), (hx, 0.005, h / 2), 0.0))
    surfaces = []
    for k in range(n):
        z = 0.05 + k * (h - 0.05) / (n - 1)
        parts.append(("box", (0, 0, z), (hx - 2 * t, hy, t), 0.0))
        if k < n - 1:
            surfaces.append((0, 0, z + t, hx - 2 * t, hy))
    return parts, hx, hy, surfaces


def _sofa(rng, height):
    hx, hy = rng.uniform(0.7, 1.2), rng.uniform(0.4, 0.5)
    seat, back, arm = rng.uniform(0.4, 0.48), rng.uniform(0.75, 0.95), rng.uniform(0.08, 0.15)
    parts = [("box", (0, 0.05, seat / 2), (hx, hy - 0.05, seat / 2), 0.0),
             ("box", (0, -hy + 0.1, back / 2), (hx, 0.1, back / 2), 0.0, "back")]
    for sx in (-1, 1):
        parts.append(("box", (sx * (hx - arm), 0.05, (seat + 0.2) / 2), (arm, hy - 0.05, (seat + 0.2) / 2), 0.0))
    return parts, hx, hy, []


def _bed(rng, height):
    hx, hy = rng.uniform(0.45, 0.9), rng.uniform(1.0, 1.05)
    parts = [("box", (0, 0, 0.25), (hx, hy, 0.25), 0.0),
             ("box", (0, -hy + 0.03, 0.5), (hx, 0.03, 0.5), 0.0),
             ("box", (0, -hy + 0.3, 0.55), (hx * 0.7, 0.15, 0.05), 0.0)]
    return parts, hx, hy, []


def _floor_box(rng, height):
    hx, hy, h = rng.uniform(0.1, 0.35), rng.uniform(0.1, 0.3), rng.uniform(0.1, 0.5)
    parts = [("box", (0, 0, h / 2), (hx, hy, h / 2), 0.0)]
    if rng.random() < 0.4:  # a smaller box stacked on top
        hx2, hy2, h2 = hx * rng.uniform(0.4, 0.9), hy * rng.uniform(0.4, 0.9), rng.uniform(0.05, 0.3)
        parts.append(("box", (0, 0, h + h2 / 2), (hx2, hy2, h2 / 2), rng.uniform(-0.5, 0.5)))
    return parts, hx, hy, []


def _bin(rng, height):
    r, h = rng.uniform(0.1, 0.22), rng.uniform(0.25, 0.7)
    return [("cyl", (0, 0), r, 0.0, h)], r, r, []


def _lamp(rng, height):
    h = rng.uniform(1.3, 1.8)
    rs = rng.uniform(0.12, 0.25)
    return [("cyl", (0, 0), rng.uniform(0.12, 0.18), 0.0, 0.03),
            ("cyl", (0, 0), rng.uniform(0.01, 0.02), 0.03, h),
            ("cyl", (0, 0), rs, h, h + rng.uniform(0.15, 0.3))], rs, rs, []


def _pillar(rng, height):
    if rng.random() < 0.5:
        r = rng.uniform(0.12, 0.3)
        return [("cyl", (0, 0), r, 0.0, height)], r, r, []
    h = rng.uniform(0.15, 0.35)
    return [("box", (0, 0, height / 2), (h, h, height / 2), 0.0)], h, h, []


# (maker, probability, probability of standing against a wall)
_MAKERS = [(_cabinet, 0.18, 0.8), (_table, 0.14, 0.2), (_chair, 0.1, 0.1), (_shelf, 0.13, 0.95),
           (_sofa, 0.05, 0.9), (_bed, 0.03, 1.0), (_floor_box, 0.12, 0.4), (_bin, 0.11, 0.6),
           (_lamp, 0.08, 0.5), (_pillar, 0.03, 0.2)]


def _place_item(rng, b, maker, p_wall, room_rects, origin, free, blocked, height, near=None):
    """Place one item without collisions; ``near`` = (x, y, yaw, radius) to put it close to
    another item, facing it. Returns the placed pose (x, y, yaw) or None."""
    parts, hx, hy, surfaces = maker(rng, height)
    dark = rng.uniform(0.3, 0.9) if rng.random() < 0.12 else 0.0
    for _ in range(25 if near is None else 8):
        x0, y0, x1, y1, _rid = room_rects[int(rng.integers(0, len(room_rects)))]
        if near is not None:
            ang = near[2] + np.pi / 2 * int(rng.integers(0, 4)) + rng.normal(0, 0.15)
            x, y = near[0] + near[3] * np.cos(ang), near[1] + near[3] * np.sin(ang)
            yaw = ang - np.pi / 2 + rng.normal(0, 0.2)  # the back (-y) away from the table
        elif rng.random() < p_wall:
            side = int(rng.integers(0, 4))
            gap = WALL_T / 2 + 0.02 + hy
            along = (x0 + hx, x1 - hx) if side < 2 else (y0 + hx, y1 - hx)
            if along[1] <= along[0]:
                continue
            a = rng.uniform(*along)
            # local -y (the back) faces the wall
            x, y, yaw = [(a, y0 + gap, 0.0), (a, y1 - gap, np.pi),
                         (x0 + gap, a, -np.pi / 2), (x1 - gap, a, np.pi / 2)][side]
        else:
            if x1 - x0 < 0.6 or y1 - y0 < 0.6:
                continue
            x, y = rng.uniform(x0 + 0.3, x1 - 0.3), rng.uniform(y0 + 0.3, y1 - 0.3)
            yaw = rng.uniform(-np.pi, np.pi) if rng.random() < 0.6 else np.pi / 2 * int(rng.integers(0, 4))
        if not _claim(origin, free, blocked, x, y, yaw, hx, hy, 0.03):
            continue
        c, s = np.cos(yaw), np.sin(yaw)
        for p in parts:
            if p[0] == "box":
                (lx, ly, lz), half, lyaw = p[1], p[2], p[3]
                rot = None
                if p[4:] == ("back",) and b.tilter is not None and b.tilter.chance(0.7):
                    (lx, ly, lz), rot = b.tilter.lean((lx, ly, lz), half, (4.0, 18.0))
                b.box((x + c * lx - s * ly, y + s * lx + c * ly, lz), half, yaw + lyaw, dark, rot)
            else:
                (lx, ly), r, z0, z1 = p[1], p[2], p[3], p[4]
                b.cyl(x + c * lx - s * ly, y + s * lx + c * ly, r, z0, z1, dark)
        for (sx, sy, z, shx, shy) in surfaces:
            _clutter(rng, b, x + c * sx - s * sy, y + s * sx + c * sy, z, shx, shy, yaw)
        return (x, y, yaw, max(hx, hy))
    return None


def _clutter(rng, b, x, y, z, hx, hy, yaw):
    """Small objects (boxes, books, cups) standing on a top surface."""
    c, s = np.cos(yaw), np.sin(yaw)
    for _ in range(int(rng.integers(0, 5))):
        if rng.random() < 0.7:
            half = (rng.uniform(0.02, min(0.18, hx)), rng.uniform(0.02, min(0.15, hy)), rng.uniform(0.01, 0.14))
            lx = rng.uniform(-hx + half[0], hx - half[0]) if hx > half[0] else 0.0
            ly = rng.uniform(-hy + half[1], hy - half[1]) if hy > half[1] else 0.0
            rot, lift = None, half[2]
            if b.tilter is not None and b.tilter.chance(0.5):
                rot, lift = b.tilter.askew(half, (8.0, 60.0))
            b.box((x + c * lx - s * ly, y + s * lx + c * ly, z + lift), half,
                  yaw + (rng.uniform(-0.6, 0.6) if rng.random() < 0.5 else 0.0), tilt=rot)
        else:
            r = rng.uniform(0.025, 0.07)
            lx, ly = rng.uniform(-hx + r, hx - r) if hx > r else 0.0, rng.uniform(-hy + r, hy - r) if hy > r else 0.0
            b.cyl(x + c * lx - s * ly, y + s * lx + c * ly, r, z, z + rng.uniform(0.06, 0.3))
    if b.tilter is not None and b.tilter.chance(0.5):
        _leaning_slab(b.tilter, b, x, y, z, hx, hy, yaw)


def _leaning_slab(t, b, x, y, z, hx, hy, yaw):
    """A thin slab (book, screen, picture frame) standing on a top surface, leant back."""
    half = (min(hx, t.rng.uniform(0.06, 0.3)), t.rng.uniform(0.005, 0.02), t.rng.uniform(0.08, 0.22))
    lx = t.rng.uniform(-hx + half[0], hx - half[0]) if hx > half[0] else 0.0
    ly = t.rng.uniform(-hy + half[1], hy - half[1]) if hy > half[1] else 0.0
    syaw = yaw + np.pi * int(t.rng.integers(0, 2)) + t.rng.normal(0.0, 0.3)
    (ox, oy, oz), rot = t.lean((0.0, 0.0, half[2]), half, (5.0, 30.0))
    c, s = np.cos(yaw), np.sin(yaw)
    cs, ss = np.cos(syaw), np.sin(syaw)
    b.box((x + c * lx - s * ly + cs * ox - ss * oy, y + s * lx + c * ly + ss * ox + cs * oy, z + oz), half, syaw,
          tilt=rot)


def _strewn_boxes(t, b, rects, origin, free, blocked):
    """Boxes, bags and cases lying askew on the floor, where the furniture leaves room."""
    for x0, y0, x1, y1, _rid in rects:
        if x1 - x0 < 1.0 or y1 - y0 < 1.0:
            continue
        for _ in range(int(t.rng.poisson(t.p * (x1 - x0) * (y1 - y0)))):
            half = (t.rng.uniform(0.06, 0.3), t.rng.uniform(0.05, 0.22), t.rng.uniform(0.03, 0.2))
            yaw = t.rng.uniform(-np.pi, np.pi)
            rot, lift = t.askew(half, (10.0, 70.0))
            r = float(np.hypot(half[0], half[1]))
            for _ in range(6):
                x, y = t.rng.uniform(x0 + 0.3, x1 - 0.3), t.rng.uniform(y0 + 0.3, y1 - 0.3)
                if _claim(origin, free, blocked, x, y, 0.0, r, r, 0.02):
                    b.box((x, y, lift), half, yaw, tilt=rot)
                    break


def _leaning_boards(t, b, walls, origin, free, blocked, height):
    """Boards, mirrors and frames standing on the floor, their tops leant against a wall, where the
    furniture leaves room (a few tries each)."""
    for axis, fixed, s0, s1, ida, idb, holes in walls:
        length = s1 - s0
        for side, rid in ((-1, ida), (1, idb)):
            if rid < 0:
                continue
            for _ in range(int(t.rng.poisson(t.p * length / 5.0))):
                w, h, depth = t.rng.uniform(0.3, 1.2), t.rng.uniform(0.4, min(1.8, height - 0.3)), t.rng.uniform(0.01, 0.04)
                a = np.radians(t.rng.uniform(5.0, 25.0))
                for _ in range(6 if length > w + 0.3 else 0):
                    mid = t.rng.uniform(s0 + w / 2 + 0.1, s1 - w / 2 - 0.1)
                    if not any(zb == 0.0 and s0 + h0 - w / 2 - 0.1 < mid < s0 + h1 + w / 2 + 0.1 for h0, h1, zb, _ in holes) \
                            and _place_board(b, axis, fixed, side, mid, w, h, depth, a, origin, free, blocked):
                        break


def _place_board(b, axis, fixed, side, mid, w, h, depth, a, origin, free, blocked):
    """One board of width ``w``, height ``h``, thickness ``depth`` leant by ``a`` (rad) against the wall
    at ``fixed`` on its ``side``, centred at ``mid`` along it; False where the floor is taken."""
    e_u = np.zeros(3); e_u[axis] = side  # from the wall into the room
    e_v = np.zeros(3); e_v[1 - axis] = 1.0
    e_w = np.array([0.0, 0.0, 1.0])
    # the floor it covers, from clear of the wall's own cells to 2 cm beyond its foot
    u0, u1 = WALL_T / 2 + 0.01, WALL_T / 2 + h * np.sin(a) + depth + 0.02
    foot = fixed * np.eye(3)[axis] + mid * e_v + (u0 + u1) / 2 * e_u
    hxy = ((u1 - u0) / 2, w / 2) if axis == 0 else (w / 2, (u1 - u0) / 2)
    if not _claim(origin, free, blocked, foot[0], foot[1], 0.0, *hxy, 0.0):
        return False
    bx, bz = np.cos(a) * e_u + np.sin(a) * e_w, -np.sin(a) * e_u + np.cos(a) * e_w
    u = WALL_T / 2 + h / 2 * np.sin(a) + depth / 2 * np.cos(a)
    center = fixed * np.eye(3)[axis] + mid * e_v + u * e_u + (h / 2 * np.cos(a) + depth / 2 * np.sin(a)) * e_w
    b.box(center, (depth / 2, w / 2, h / 2), 0.0, tilt=np.stack([bx, np.cross(bz, bx), bz], axis=1))
    return True


def _wall_items(rng, b, walls, origin, room_id, height):
    """Pictures, radiators under windows, switches: thin boxes on the room side of walls."""
    for axis, fixed, s0, s1, ida, idb, holes in walls:
        length = s1 - s0
        for side, rid in ((-1, ida), (1, idb)):
            if rid < 0:
                continue
            face = fixed + side * WALL_T / 2
            for h0, h1, zb, zt in holes:
                if zb > 0.3 and rng.random() < 0.5:
                    w = (h1 - h0) * rng.uniform(0.5, 0.9)
                    _wall_box(b, axis, face, side, s0 + (h0 + h1) / 2, w, 0.12, 0.1, min(zb - 0.1, 0.7))
            for _ in range(int(rng.integers(0, 1 + int(length / 3)))):
                w, hgt = rng.uniform(0.25, 1.2), rng.uniform(0.2, 0.9)
                mid = rng.uniform(s0 + w / 2 + 0.1, s1 - w / 2 - 0.1) if length > w + 0.3 else None
                if mid is None or any(s0 + h0 - w / 2 - 0.1 < mid < s0 + h1 + w / 2 + 0.1 for h0, h1, _, _ in holes):
                    continue
                zc = rng.uniform(1.0, min(2.0, height - hgt / 2 - 0.1))
                _wall_box(b, axis, face, side, mid, w, rng.uniform(0.01, 0.05), zc - hgt / 2, zc + hgt / 2)


def _wall_box(b, axis, face, side, mid, width, depth, z0, z1):
    if z1 <= z0:
        return
    off = face + side * depth / 2
    if axis == 0:
        b.box((off, mid, (z0 + z1) / 2), (depth / 2, width / 2, (z1 - z0) / 2))
    else:
        b.box((mid, off, (z0 + z1) / 2), (width / 2, depth / 2, (z1 - z0) / 2))


def generate_scene(rng, layout=None, height=None, furniture_density=None, tilt=0.0, tilt_rng=None):
    """Random scene. ``layout`` in rect, L, two_rooms, three_rooms (random if None);
    ``height`` ceiling (U(2.4, 3.2) if None); ``furniture_density`` items per m^2
    (U(0.35, 0.7) if None); ``tilt`` in [0, 1] how often surfaces lean off the room's axes, drawn
    from ``tilt_rng`` (0: none, and the scene of earlier versions)."""
    if isinstance(tilt, bool) or not isinstance(tilt, (int, float)) or not 0.0 <= tilt <= 1.0:
        raise ValueError(f"tilt must be a number in [0, 1], got {tilt!r}")
    if tilt > 0 and tilt_rng is None:
        raise ValueError("tilt > 0 needs a tilt_rng")
    if layout is None:
        layout = ["rect", "L", "two_rooms", "three_rooms"][int(rng.choice(4, p=[0.35, 0.25, 0.25, 0.15]))]
    height = float(rng.uniform(2.4, 3.2) if height is None else height)
    density = float(rng.uniform(0.35, 0.7) if furniture_density is None else furniture_density)
    rects, origin, grid = _rasterise(_make_rects(rng, layout))
    b = _Builder(_Tilter(tilt_rng, tilt) if tilt > 0 else None)
    for x0, y0, x1, y1, _ in rects:
        b.box(((x0 + x1) / 2, (y0 + y1) / 2, -0.05), ((x1 - x0) / 2, (y1 - y0) / 2, 0.05))
        b.box(((x0 + x1) / 2, (y0 + y1) / 2, height + 0.05), ((x1 - x0) / 2, (y1 - y0) / 2, 0.05))
    reserved = np.zeros(grid.shape, dtype=bool)
    walls = _add_walls(rng, b, grid, origin, height, reserved)
    # cells next to walls are blocked for walking; free = room interior for furniture placement
    inside = grid >= 0
    near_wall = ~inside
    for axis in (0, 1):
        for sh in (1, -1):
            near_wall = near_wall | (np.roll(grid, sh, axis=axis) != grid)
    blocked = near_wall.copy()
    free = inside & ~near_wall & ~reserved
    _wall_items(rng, b, walls, origin, grid, height)
    probs = np.array([m[1] for m in _MAKERS])
    for rid in sorted(set(r[4] for r in rects)):
        room_rects = [r for r in rects if r[4] == rid]
        area = sum((r[2] - r[0]) * (r[3] - r[1]) for r in room_rects)
        n_items = int(np.clip(round(area * density), 5, 45))
        for _ in range(n_items):
            k = int(rng.choice(len(_MAKERS), p=probs / probs.sum()))
            maker, _, p_wall = _MAKERS[k]
            pose = _place_item(rng, b, maker, p_wall, room_rects, origin, free, blocked, height)
            if pose is not None and maker is _table:  # chairs around the table
                for _ in range(int(rng.integers(0, 5))):
                    _place_item(rng, b, _chair, 0.0, room_rects, origin, free, blocked, height,
                                near=(pose[0], pose[1], pose[2], pose[3] * 0.8 + 0.3))
        for _ in range(int(rng.integers(0, 3))):  # ceiling lamps
            x0, y0, x1, y1, _ = room_rects[0]
            r = rng.uniform(0.1, 0.3)
            b.cyl(rng.uniform(x0 + 0.5, x1 - 0.5), rng.uniform(y0 + 0.5, y1 - 0.5), r,
                  height - rng.uniform(0.05, 0.6), height)
    if b.tilter is not None:  # after the furniture, so that it stands where it does without them
        _leaning_boards(b.tilter, b, walls, origin, free, blocked, height)
        _strewn_boxes(b.tilter, b, rects, origin, free, blocked)
    boxes = np.array(b.boxes, dtype=np.float64).reshape(-1, 8)
    cyls = np.array(b.cyls, dtype=np.float64).reshape(-1, 6)
    return Scene(box_center=boxes[:, 0:3], box_half=boxes[:, 3:6], box_yaw=boxes[:, 6],
                 box_dropout=boxes[:, 7], cyl=cyls[:, :5], cyl_dropout=cyls[:, 5], height=height,
                 origin=origin, room_id=grid, blocked=blocked | ~inside, layout=layout,
                 box_tilt=np.array(b.tilts).reshape(-1, 3, 3) if b.tilter is not None else None)
