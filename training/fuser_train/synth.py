"""Synthetic indoor scan sequences with ground-truth poses (training data for FUSER).

``generate_sequence(seed, num_scans, **settings)`` builds a random scene (scene.py), a
hand-held camera trajectory (trajectory.py), picks ``num_scans`` frames by a sampling mode and
renders each with a noisy depth-sensor model (sensor.py). Deterministic given the seed. A frame
that sees (almost) nothing, the camera up against a wall, is replaced by the nearest one that does
(fewer than MIN_SCAN_POINTS points; 900000064 had empty scans before).

Settings (all optional; ``None`` = randomised from the seed):
  mode            'video' (consecutive frames of one clip), 'loop' (a closed circuit walked
                  until the frames run out, so late frames revisit early views) or 'sparse'
                  (frames spread over a long walk); random 0.5 / 0.3 / 0.2. 'scan' (only when
                  asked for): consecutive frames of a slow RGB-D scanning clip, the camera
                  looking at nearby surfaces while it drifts (trajectory.scanning_trajectory).
  layout          'rect', 'L', 'two_rooms', 'three_rooms'.
  height          ceiling height in m (U(2.4, 3.2)).
  furniture_density  items per m^2 of floor (U(0.35, 0.7)).
  stride          pixel subsampling of the 640x480 image (default 4 -> 160x120 rays).
  max_range       sensor range limit in m (U(3.5, 5.0)); a number, or (lo, hi) to draw it per
                  sequence (from a stream of its own, so the rest of the sequence stays that of
                  the fixed value). The real RGB-D sets have almost no returns beyond 3.5 m
                  (bench/scan_stats.py); (2.5, 3.5) makes such short-range scans.
  noise_scale     multiplier of the Kinect axial noise model (U(0.8, 1.3)).
  tilt            in [0, 1]: how often surfaces lean off the room's axes (chair and sofa backs,
                  boards against walls, slabs on tables, clutter askew; scene.py), drawn from a
                  stream of its own: the rooms and furniture are those of tilt 0, the walk avoids
                  the boards (default 0: none, as before).
  ideal           True: exact depth, no dropouts, no flying pixels (default False).
  adjacent_overlap  (lo, hi) target view overlap of consecutive frames for video/loop
                  (default (0.35, 0.85), estimated on coarse renders).
  frame_gap       (lo, hi) seconds between consecutive frames for video/scan, drawn per frame
                  (default None: by adjacent_overlap). An overlap target makes every step lose
                  the same view, which rotation does fastest; a fixed frame rate keeps the
                  translation-to-rotation mix of the trajectory, as a real RGB-D stream does.
  fragment_frames (lo, hi) depth frames fused into each scan, drawn per scan (default None: every
                  scan is one frame). Like a 3DMatch fragment: the frames from the scan's
                  pose over the next ``fragment_span`` seconds, in the frame of the first,
                  averaged in 1 cm voxels (a stand-in for TSDF fusion). The scans' poses and
                  first frames are those of the same settings without fragments.
  fragment_span   (lo, hi) seconds of trajectory a fragment covers (default (1.0, 2.0)).
  max_points      random subsample cap per scan (default None = keep all).
  world_frame     'first' (world = camera frame of scan 0, default) or 'room' (z up, floor z=0).

``settings_generator(spec)`` turns the trainer's ``--synth-settings`` (one settings object, a
weighted list of them, or the name of one of ``SETTINGS_PRESETS``) into ``gen(seed, num_scans)``.
"""
import argparse
import json
import math
import sys
import time

import numpy as np

from .data import Sequence, save_folder
from .scene import generate_scene
from .sensor import DepthSensor
from .sparse import voxelize
from .trajectory import DT, camera_trajectory, scanning_trajectory

MODES = ("video", "loop", "sparse", "scan")
SETTINGS = ("mode", "layout", "height", "furniture_density", "stride", "max_range", "noise_scale",
            "ideal", "adjacent_overlap", "frame_gap", "fragment_frames", "fragment_span", "max_points",
            "world_frame", "tilt")
FRAGMENT_VOXEL = 0.01  # m; fused fragments are averaged on this grid
# Fewer points than this and a scan is re-drawn from a nearby frame: a sensor facing a wall from
# closer than its minimum range returns (almost) nothing, and no method can place such a scan.
MIN_SCAN_POINTS = 500


class _CoarseViews:
    """Lazily rendered low-resolution ideal views (world points) used to estimate overlap."""

    def __init__(self, scene, poses, sensor, rng):
        self.scene, self.poses, self.rng = scene, poses, rng
        self.cam = DepthSensor(fx=sensor.fx / 8, fy=sensor.fy / 8, cx=sensor.cx / 8, cy=sensor.cy / 8,
                               width=80, height=60, stride=4, min_range=sensor.min_range,
                               max_range=sensor.max_range)
        self.cache = {}

    def points(self, k):
        if k not in self.cache:
            T = self.poses[k]
            pts = self.cam.render(self.scene, T, self.rng, ideal=True)
            self.cache[k] = pts.astype(np.float64) @ T[:3, :3].T + T[:3, 3]
        return self.cache[k]

    def overlap(self, a, b):
        pa, pb = self.points(a), self.points(b)
        return 0.5 * (_visible_fraction(pa, self.poses[b], self.cam, pb) +
                      _visible_fraction(pb, self.poses[a], self.cam, pa))


def _visible_fraction(world_pts, T, cam, depth_world_pts):
    """Fraction of ``world_pts`` that camera ``T`` sees (inside the image and range and not
    hidden behind the surface it observes, approximated by its own coarse points)."""
    if len(world_pts) == 0:
        return 0.0
    p = (world_pts - T[:3, 3]) @ T[:3, :3]
    z = p[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = cam.fx * p[:, 0] / z + cam.cx
        v = cam.fy * p[:, 1] / z + cam.cy
    ok = (z > cam.min_range) & (z < cam.max_range) & (u >= 0) & (u < cam.width) & (v >= 0) & (v < cam.height)
    if not ok.any():
        return 0.0
    # occlusion test against the other view's own depth at the same coarse pixel
    q = (depth_world_pts - T[:3, 3]) @ T[:3, :3]
    zq = q[:, 2]
    uq = np.floor(cam.fx * q[:, 0] / zq + cam.cx).astype(int) // cam.stride
    vq = np.floor(cam.fy * q[:, 1] / zq + cam.cy).astype(int) // cam.stride
    gw, gh = cam.width // cam.stride + 1, cam.height // cam.stride + 1
    zbuf = np.full(gw * gh, np.inf)
    good = (uq >= 0) & (uq < gw) & (vq >= 0) & (vq < gh)
    np.minimum.at(zbuf, vq[good] * gw + uq[good], zq[good])
    ui = np.floor(u[ok]).astype(int) // cam.stride
    vi = np.floor(v[ok]).astype(int) // cam.stride
    zb = zbuf[vi * gw + ui]
    seen = z[ok] <= zb + 0.1 + 0.05 * zb
    return float(seen.sum()) / len(world_pts)


def _next_frame(views, cur, target, K, direction=1):
    """First frame after (direction 1) or before (-1) ``cur`` whose estimated overlap with
    ``cur`` drops to ``target``: exponential search over the offset, then bisection (overlap
    falls roughly monotonically with the time offset)."""
    def idx(off):
        return cur + direction * off
    limit = K - 1 - cur if direction > 0 else cur
    if limit < 1:
        return None
    good, off = 0, 1
    while off <= limit and views.overlap(cur, idx(off)) > target:
        good, off = off, off * 2
    if off > limit:
        if views.overlap(cur, idx(limit)) > target:
            return None
        off = limit
    while off - good > 1:
        mid = (good + off) // 2
        if views.overlap(cur, idx(mid)) > target:
            good = mid
        else:
            off = mid
    return idx(off)


def _walk(rng, views, start, n, K, lo, hi, direction=1):
    """``n`` frames from ``start`` stepping forward (or backward) in time by overlap targets.
    Frames that see nothing (the camera up against a wall) are stepped over: every frame after one
    overlaps it by zero, so the walk would otherwise take them one by one."""
    frames = [_seeing_frame(views, start, K, direction)]
    while len(frames) < n:
        cur = frames[-1]
        nxt = _next_frame(views, cur, rng.uniform(lo, hi), K, direction)
        if nxt is None:  # ran off the end of the clip: jump back to a random earlier frame
            nxt = int(rng.integers(0, K))
        frames.append(_seeing_frame(views, nxt, K, direction))
    return frames


def _seeing_frame(views, k, K, direction):
    """``k``, or the nearest frame in ``direction`` (failing that, the other way) whose coarse view
    has points; ``k`` if there is none."""
    for step in (direction, -direction):
        j = k
        while 0 <= j < K:
            if len(views.points(j)):
                return j
            j += step
    return k


def _timed_walk(rng, n, K, gap):
    """``n`` frames ``gap`` (lo, hi) seconds apart from a start early in the clip."""
    steps = np.maximum(1, np.round(rng.uniform(gap[0], gap[1], n - 1) / DT)).astype(int)
    start = int(rng.integers(0, max(1, min(K // 6, K - int(steps.sum()) - 1))))
    return np.minimum(start + np.concatenate([[0], np.cumsum(steps)]), K - 1)


def _fragment_range(settings):
    """(frames, span) ranges of the fragment settings, or None for single-frame scans."""
    frames = settings.get("fragment_frames")
    if frames is None:
        if settings.get("fragment_span") is not None:
            raise ValueError("fragment_span needs fragment_frames")
        return None
    if not (len(frames) == 2 and all(isinstance(f, int) and not isinstance(f, bool) for f in frames)
            and 1 <= frames[0] <= frames[1] <= 100):
        raise ValueError(f"fragment_frames must be (lo, hi) integers with 1 <= lo <= hi <= 100, got {frames}")
    span = settings.get("fragment_span") or (1.0, 2.0)
    if not (len(span) == 2 and 0 <= span[0] <= span[1] <= 10):
        raise ValueError(f"fragment_span must be (lo, hi) seconds with 0 <= lo <= hi <= 10, got {span}")
    return (int(frames[0]), int(frames[1])), (float(span[0]), float(span[1]))


def _fuse_fragment(scene, sensor, traj, anchor, pts, frag_rng, fragment, ideal):
    """Scan ``pts`` (the frame of trajectory sample ``anchor``, in its camera frame) alone, or
    fused with later frames as a fragment; the extra frames draw from ``frag_rng``."""
    if fragment is None:
        return pts
    (f_lo, f_hi), (s_lo, s_hi) = fragment
    n = int(frag_rng.integers(f_lo, f_hi + 1))
    span = float(frag_rng.uniform(s_lo, s_hi))
    idx = np.unique(np.minimum(anchor + np.round(np.linspace(0.0, span, n) / DT).astype(int), len(traj) - 1))
    inv = np.linalg.inv(traj[anchor])
    parts = [pts.astype(np.float64)]
    for k in idx[idx != anchor]:
        rel = inv @ traj[k]
        q = sensor.render(scene, traj[k], frag_rng, ideal=ideal).astype(np.float64)
        parts.append(q @ rel[:3, :3].T + rel[:3, 3])
    return voxelize(np.concatenate(parts), FRAGMENT_VOXEL)[1][:, 1:].copy()  # the voxels' mean points


def _nearest_seeing(scene, sensor, traj, anchor, rng, ideal, pts, max_offset=50):
    """The trajectory sample nearest ``anchor`` (within ``max_offset`` samples, later first) whose
    frame has at least MIN_SCAN_POINTS points, and those points; (anchor, pts) if there is none."""
    for off in range(1, max_offset + 1):
        for k in (anchor + off, anchor - off):
            if 0 <= k < len(traj):
                q = sensor.render(scene, traj[k], rng, ideal=ideal)
                if len(q) >= MIN_SCAN_POINTS:
                    return k, q
    return anchor, pts


def _select_frames(rng, mode, n, views, K, lo, hi, gap=None):
    if gap is not None and mode in ("video", "scan"):
        return _timed_walk(rng, n, K, gap)
    if mode == "sparse":
        return np.sort(rng.choice(K, size=min(n, K), replace=False))
    if mode in ("video", "scan"):
        return np.array(_walk(rng, views, int(rng.integers(0, max(1, K // 6))), n, K, lo, hi))
    # loop: walk out from the start, and back from the end of the closed circuit, which
    # returns to the start position and heading; the late frames revisit the early ones
    n_out = max(1, int(round(n * rng.uniform(0.4, 0.7))))
    out = _walk(rng, views, 0, n_out, K, lo, hi)
    back = _walk(rng, views, K - 1, n - n_out, K, lo, hi, direction=-1) if n > n_out else []
    return np.array(out + back[::-1])


def _max_range(seed, spec):
    """The sensor range limit (m) of setting ``spec``: a number, or drawn from (lo, hi)."""
    number = isinstance(spec, (int, float)) and not isinstance(spec, bool)
    pair = isinstance(spec, (list, tuple)) and len(spec) == 2
    lo, hi = (spec, spec) if number else tuple(spec) if pair else (None, None)
    if lo is None or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (lo, hi)) \
            or not 1.0 <= lo <= hi <= 10.0:
        raise ValueError(f"max_range must be metres in [1, 10] or (lo, hi) with 1 <= lo <= hi <= 10, got {spec}")
    return float(spec) if number else float(np.random.default_rng([int(seed), 0x4A46]).uniform(lo, hi))


def generate_sequence(seed: int, num_scans: int, **settings) -> Sequence:
    """Random indoor scan sequence; see the module docstring for ``settings``."""
    unknown = set(settings) - set(SETTINGS)
    if unknown:
        raise ValueError(f"unknown settings {sorted(unknown)}; known: {sorted(SETTINGS)}")
    if num_scans < 1:
        raise ValueError(f"num_scans must be >= 1, got {num_scans}")
    rng = np.random.default_rng(seed)
    u = rng.random()
    mode = settings.get("mode") or ("video" if u < 0.5 else "loop" if u < 0.8 else "sparse")
    if mode not in MODES:
        raise ValueError(f"unknown mode '{mode}' (want one of {MODES})")
    world_frame = settings.get("world_frame", "first")
    if world_frame not in ("first", "room"):
        raise ValueError(f"world_frame must be 'first' or 'room', got '{world_frame}'")
    lo, hi = settings.get("adjacent_overlap") or (0.35, 0.85)
    gap = settings.get("frame_gap")
    if gap is not None and not (len(gap) == 2 and 0 < gap[0] <= gap[1] <= 10):
        raise ValueError(f"frame_gap must be (lo, hi) seconds with 0 < lo <= hi <= 10, got {gap}")
    fragment = _fragment_range(settings)
    max_range = None if settings.get("max_range") is None else _max_range(seed, settings["max_range"])
    tilt = settings.get("tilt") or 0.0
    scene = generate_scene(rng, settings.get("layout"), settings.get("height"), settings.get("furniture_density"),
                           tilt=tilt, tilt_rng=np.random.default_rng([int(seed), 0x7117]))
    sensor = DepthSensor.random(rng, stride=settings.get("stride") or 4, max_range=max_range,
                                noise_scale=settings.get("noise_scale"))
    duration = {"video": 4.0, "loop": 2.5, "sparse": 6.0, "scan": 4.0}[mode] * num_scans + 6.0
    if gap is not None:  # long enough for every frame gap at its longest
        duration = max(duration, gap[1] * (num_scans - 1) + 6.0)
    if mode == "scan":
        traj = scanning_trajectory(scene, rng, duration)
    else:
        traj = camera_trajectory(scene, rng, duration, loop=(mode == "loop"))
    views = _CoarseViews(scene, traj, sensor, np.random.default_rng(rng.integers(1 << 62)))
    frames = _select_frames(rng, mode, num_scans, views, len(traj), lo, hi, gap)
    ideal = bool(settings.get("ideal", False))
    max_points = settings.get("max_points")
    frag_rng = np.random.default_rng([int(seed), 0xF4A6])
    frames = np.array(frames)
    clouds = []
    for i, f in enumerate(frames):
        pts = sensor.render(scene, traj[f], rng, ideal=ideal)
        if len(pts) < MIN_SCAN_POINTS:  # a frame of the timed or sparse pick that sees (almost) nothing
            frames[i], pts = _nearest_seeing(scene, sensor, traj, int(f), rng, ideal, pts)
        pts = _fuse_fragment(scene, sensor, traj, int(frames[i]), pts, frag_rng, fragment, ideal)
        if max_points is not None and len(pts) > max_points:
            pts = pts[np.sort(rng.choice(len(pts), int(max_points), replace=False))]
        clouds.append(pts)
    poses = traj[frames]
    if world_frame == "first":
        poses = np.linalg.inv(poses[0]) @ poses
    seq = Sequence(clouds, poses, [f"scan_{i:03d}" for i in range(num_scans)])
    seq.meta = {"seed": int(seed), "num_scans": int(num_scans), "mode": mode, "layout": scene.layout,
                "ceiling_height": round(scene.height, 3), "frames_time_s": [round(float(f) * DT, 2) for f in frames],
                "sensor": {k: (round(v, 4) if isinstance(v, float) else v) for k, v in vars(sensor).items()},
                "ideal": ideal, "max_points": max_points, "world_frame": world_frame,
                "max_range": settings.get("max_range"), "tilt": tilt,
                "adjacent_overlap": [lo, hi], "frame_gap": None if gap is None else list(gap),
                "fragment_frames": None if fragment is None else list(fragment[0]),
                "fragment_span": None if fragment is None else list(fragment[1]), "boxes": int(len(scene.box_center)),
                "cylinders": int(len(scene.cyl))}
    return seq


# Named mixtures for --synth-settings. "lineage" is the mix of the shipped prior's line (p15, p16,
# p29-p31; MODEL_CARD.md sessions 30-45): plain video sequences, small-motion clips like consecutive
# RGB-D frames, and hand-held scan sequences with short and long frame gaps. "lineage_near" (session
# 47) gives 30% of each of them a short-range sensor (2.5-3.5 m), as the real RGB-D sets have:
# plain FUSER loses 7 RR points on held-out rooms whose scans are cut at 3.5 m.
# "lineage_cluttered" (session 48) gives half of lineage_near's sequences rooms with leaning and
# strewn surfaces (tilt 1), which real rooms have more of than tilt-0 ones (bench/scan_stats.py).
_LINEAGE = [{"weight": 0.45},
            {"mode": "video", "adjacent_overlap": [0.8, 0.97], "weight": 0.1},
            {"mode": "scan", "frame_gap": [0.1, 0.5], "weight": 0.2},
            {"mode": "scan", "frame_gap": [0.3, 2.0], "weight": 0.25}]
_LINEAGE_NEAR = [dict(e, weight=0.7 * e["weight"]) for e in _LINEAGE] \
    + [dict(e, max_range=[2.5, 3.5], weight=0.3 * e["weight"]) for e in _LINEAGE]
SETTINGS_PRESETS = {
    "lineage": _LINEAGE,
    "lineage_near": _LINEAGE_NEAR,
    "lineage_cluttered": [dict(e, weight=0.5 * e["weight"]) for e in _LINEAGE_NEAR]
                         + [dict(e, tilt=1.0, weight=0.5 * e["weight"]) for e in _LINEAGE_NEAR],
}


def settings_generator(spec):
    """``gen(seed, num_scans)`` for a ``--synth-settings`` value (JSON text or parsed, or a name
    in ``SETTINGS_PRESETS``): one settings object, or a list of them, each with an optional
    ``"weight"`` (default 1). In a list, each sequence's settings are drawn from its own seed, so
    the data stay deterministic; e.g.
    ``[{"mode": "video"}, {"mode": "video", "adjacent_overlap": [0.85, 0.98], "weight": 0.5}]``
    adds small-motion clips like consecutive RGB-D frames to the usual video sequences."""
    if isinstance(spec, str) and spec.strip() in SETTINGS_PRESETS:
        spec = SETTINGS_PRESETS[spec.strip()]
    if isinstance(spec, str):
        try:
            parsed = json.loads(spec)
        except json.JSONDecodeError as e:
            raise ValueError(f"--synth-settings: {spec[:60]!r} is neither JSON ({e.msg}) nor a preset "
                             f"name ({', '.join(sorted(SETTINGS_PRESETS))})") from None
    else:
        parsed = spec
    entries = parsed if isinstance(parsed, list) else [parsed]
    if not entries:
        raise ValueError("--synth-settings: an empty list")
    mixture, weights = [], []
    for i, entry in enumerate(entries):
        if not isinstance(entry, dict):
            raise ValueError(f"--synth-settings: entry {i} must be a JSON object, got {entry!r}")
        entry = dict(entry)
        w = entry.pop("weight", 1.0)
        if isinstance(w, bool) or not isinstance(w, (int, float)) or not math.isfinite(w) or w <= 0:
            raise ValueError(f"--synth-settings: entry {i} has weight {w!r}; want a finite number > 0")
        unknown = set(entry) - set(SETTINGS)
        if unknown:
            raise ValueError(f"--synth-settings: entry {i} has unknown settings {sorted(unknown)}; "
                             f"known: {sorted(SETTINGS)} and weight")
        mixture.append(entry)
        weights.append(float(w))
    cumulative = np.cumsum(weights) / sum(weights)

    def gen(seed, num_scans):
        pick = 0
        if len(mixture) > 1:
            u = np.random.default_rng([int(seed), 0x5E77]).random()
            pick = min(int(np.searchsorted(cumulative, u, side="right")), len(mixture) - 1)
        return generate_sequence(seed, num_scans, **mixture[pick])
    return gen


def source_markdown(seq):
    m = seq.meta
    lines = [f"# synthetic indoor sequence (seed {m['seed']})",
             "- Origin: generated by `PYTHONPATH=training /usr/bin/python3 -m fuser_train.synth "
             f"--seed {m['seed']} --scans {m['num_scans']} --mode {m['mode']}" +
             (f" --stride {m['sensor']['stride']}" if m['sensor']['stride'] != 4 else "") +
             (f" --frame-gap {m['frame_gap'][0]} {m['frame_gap'][1]}" if m['frame_gap'] else "") +
             (f" --fragment-frames {m['fragment_frames'][0]} {m['fragment_frames'][1]}"
              f" --fragment-span {m['fragment_span'][0]} {m['fragment_span'][1]}" if m['fragment_frames'] else "") +
             (" --max-range {0} {1}".format(*(m['max_range'] if isinstance(m['max_range'], (list, tuple))
                                               else (m['max_range'],) * 2)) if m.get('max_range') is not None else "") +
             (f" --tilt {m['tilt']}" if m.get('tilt') else "") +
             (" --ideal" if m['ideal'] else "") +
             (f" --max-points {m['max_points']}" if m['max_points'] else "") + "` (pcl_fuser).",
             "- License: same as pcl_fuser (generated data).",
             "- Scans: simulated depth-sensor frames" +
             (f" fused into fragments ({m['fragment_frames'][0]}-{m['fragment_frames'][1]} frames over "
              f"{m['fragment_span'][0]}-{m['fragment_span'][1]} s, {FRAGMENT_VOXEL * 100:g} cm voxel average)"
              if m['fragment_frames'] else "") +
             ", points in the camera frame" + (" of each fragment's first frame" if m['fragment_frames'] else "") +
             " (x right, y down, z forward), metres; poses.txt = camera -> world (world = " +
             ("camera of scan 0" if m["world_frame"] == "first" else "room, z up, floor z = 0") + ").",
             f"- Scene: layout {m['layout']}, ceiling {m['ceiling_height']} m, {m['boxes']} boxes, "
             f"{m['cylinders']} cylinders; sampling mode {m['mode']}; frame times (s) {m['frames_time_s']}.",
             f"- Sensor: {m['sensor']}; ideal={m['ideal']}.",
             f"- Points per scan: {[len(c) for c in seq.clouds]}."]
    return "\n".join(lines) + "\n"


def _main(argv=None):
    ap = argparse.ArgumentParser(description="Generate a synthetic indoor scan sequence.")
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--scans", type=int, default=8)
    ap.add_argument("--out", help="output folder (scan_XXX.ply, poses.txt, SOURCE.md)")
    ap.add_argument("--mode", choices=MODES)
    ap.add_argument("--layout", choices=["rect", "L", "two_rooms", "three_rooms"])
    ap.add_argument("--stride", type=int)
    ap.add_argument("--max-points", type=int, help="random subsample cap per scan")
    ap.add_argument("--frame-gap", type=float, nargs=2, metavar=("LO", "HI"),
                    help="seconds between consecutive frames (video/scan) instead of overlap targets")
    ap.add_argument("--fragment-frames", type=int, nargs=2, metavar=("LO", "HI"),
                    help="fuse LO..HI depth frames into each scan (a 3DMatch-style fragment)")
    ap.add_argument("--fragment-span", type=float, nargs=2, metavar=("LO", "HI"),
                    help="seconds of trajectory each fragment covers (default 1 2)")
    ap.add_argument("--max-range", type=float, nargs=2, metavar=("LO", "HI"),
                    help="sensor range limit (m) drawn from LO..HI (default 3.5..5.0 from the seed)")
    ap.add_argument("--tilt", type=float, help="0..1: how often surfaces lean off the room's axes (default 0)")
    ap.add_argument("--ideal", action="store_true", help="no noise or dropouts")
    ap.add_argument("--stats", action="store_true", help="print per-pair overlap (GT poses, 5 cm)")
    args = ap.parse_args(argv)
    settings = {k: v for k, v in (("mode", args.mode), ("layout", args.layout), ("stride", args.stride),
                                  ("max_points", args.max_points), ("frame_gap", args.frame_gap),
                                  ("fragment_frames", args.fragment_frames),
                                  ("fragment_span", args.fragment_span), ("max_range", args.max_range),
                                  ("tilt", args.tilt))
                if v is not None}
    if args.ideal:
        settings["ideal"] = True
    t0 = time.time()
    try:
        seq = generate_sequence(args.seed, args.scans, **settings)
    except ValueError as e:
        print(f"fuser_train.synth: {e}", file=sys.stderr)
        return 2
    dt = time.time() - t0
    print(f"seed {args.seed}: {len(seq)} scans, mode {seq.meta['mode']}, layout {seq.meta['layout']}, "
          f"points {[len(c) for c in seq.clouds]}, {dt:.2f} s")
    if args.out:
        save_folder(seq, args.out, source_markdown(seq))
        print(f"wrote {args.out}")
    if args.stats:
        from .overlap import overlap_matrix
        ov = overlap_matrix(seq)
        print("overlap (row i: fraction of scan i within 5 cm of scan j):")
        for i in range(len(seq)):
            print(" ".join(f"{v:5.2f}" for v in ov[i]))
    return 0


if __name__ == "__main__":
    sys.exit(_main())
