"""Synthetic outdoor LiDAR sequences: a street scene scanned by a spinning multi-beam sensor.

The indoor generator (``fuser_train.synth``) covers RGB-D frames and fused fragments; this one
covers the other scans pose-graph users bring: keyframes of a vehicle-mounted spinning LiDAR
(VLP-32 / OS1-like) driving down a street. The scene is a flat road with curbs and sidewalks,
building blocks of varied width, depth, height and set-back on both sides (with gaps, cross
streets and façade details: balconies, steps, bay boxes), parked cars, poles and trees, all as
the ray caster's primitives. It is made to be hard in the ways real streets are: the ground and
two long façades constrain everything but the driving direction (a corridor), and the clutter
that pins the driving direction is sparse and far away at 100 m range.

Sensor: ``beams`` rings evenly spaced in elevation (default -25..+15 deg), ``azimuth_step`` deg
per column over 360 deg, range window, range noise ``sigma = range_noise + 0.001 r``, random and
per-material dropout, and the ego vehicle's roof cut out. Scans are motion-compensated (no
rolling-shutter skew), points in the sensor frame (x forward, y left, z up), metres;
poses are sensor -> world with world = sensor frame of scan 0.

Modes: ``drive`` (one way, keyframes ``spacing`` m apart) and ``loop`` (out and back in the
other lane, facing the other way, so the last scans revisit the first: loop closures).
"""
import argparse
import sys
import time
from dataclasses import dataclass

import numpy as np

from .data import Sequence, save_folder
from .raycast import raycast
from .scene import Scene
from .se3 import so3_exp

MODES = ("drive", "loop")


@dataclass
class SpinningLidar:
    beams: int = 32
    elevation_deg: tuple = (-25.0, 15.0)
    azimuth_step: float = 0.2        # deg per column
    min_range: float = 1.0
    max_range: float = 100.0
    range_noise: float = 0.02        # m, plus 0.1% of the range
    dropout: float = 0.03            # random per-return dropout
    mount_height: float = 1.8        # sensor above the road (m)

    def directions(self):
        """Unit ray directions (R, 3) in the sensor frame, column by column (compact chunks)."""
        el = np.deg2rad(np.linspace(*self.elevation_deg, self.beams))
        az = np.deg2rad(np.arange(0.0, 360.0, self.azimuth_step))
        A, E = np.meshgrid(az, el, indexing="ij")  # (columns, beams)
        d = np.stack([np.cos(E) * np.cos(A), np.cos(E) * np.sin(A), np.sin(E)], axis=-1)
        return d.reshape(-1, 3)

    def render(self, scene, pose, rng, ideal=False):
        """Points (M, 3) float32 in the sensor frame for the sensor -> world ``pose``."""
        d_s = self.directions()
        d_w = d_s @ pose[:3, :3].T
        t, _, drop = raycast(scene, pose[:3, 3], d_w, max_range=self.max_range, chunk=512)
        keep = np.isfinite(t) & (t >= self.min_range) & (t <= self.max_range)
        if not ideal:
            keep &= rng.random(len(t)) >= self.dropout + drop
            t = t + rng.normal(0.0, 1.0, len(t)) * (self.range_noise + 0.001 * np.where(np.isfinite(t), t, 0))
        p = d_s[keep] * t[keep, None]
        # The vehicle's own roof and bonnet (the sensor sits 0.3 m above the roof).
        ego = (p[:, 0] > -3.0) & (p[:, 0] < 2.0) & (np.abs(p[:, 1]) < 1.1) & (p[:, 2] < 0.2)
        return p[~ego].astype(np.float32)


class _Street:
    """Primitive lists of a street along x (road centre y = 0, road surface z = 0)."""

    def __init__(self):
        self.boxes, self.cyls = [], []

    def box(self, lo, hi, yaw=0.0, dropout=0.0):
        lo, hi = np.asarray(lo, float), np.asarray(hi, float)
        self.boxes.append((*((lo + hi) / 2), *((hi - lo) / 2), yaw, dropout))

    def yawed(self, center, half, yaw, dropout=0.0):
        self.boxes.append((*center, *half, yaw, dropout))

    def cyl(self, cx, cy, r, z0, z1, dropout=0.0):
        self.cyls.append((cx, cy, r, z0, z1, dropout))

    def scene(self):
        b = np.array(self.boxes, dtype=np.float64).reshape(-1, 8)
        c = np.array(self.cyls, dtype=np.float64).reshape(-1, 6)
        return Scene(box_center=b[:, 0:3], box_half=b[:, 3:6], box_yaw=b[:, 6], box_dropout=b[:, 7],
                     cyl=c[:, :5], cyl_dropout=c[:, 5], height=0.0, origin=np.zeros(2),
                     room_id=np.zeros((1, 1), dtype=np.int64), blocked=np.zeros((1, 1), dtype=bool),
                     layout="street")


def _building_row(rng, s, x0, x1, side, front, cross_streets):
    """Buildings on one side (side = +1 left / -1 right) with façades at |y| >= front."""
    x = x0
    while x < x1:
        width = rng.uniform(6.0, 22.0)
        if any(abs(x + width / 2 - c) < w / 2 + width / 2 for c, w in cross_streets):
            x += width
            continue
        if rng.random() < 0.12:           # a gap: alley, car park, empty lot
            x += rng.uniform(3.0, 12.0)
            continue
        setback = rng.uniform(0.0, 3.0) if rng.random() < 0.4 else 0.0
        depth = rng.uniform(8.0, 16.0)
        height = rng.uniform(4.0, 22.0)
        y_in = front + setback
        y_lo, y_hi = sorted((side * y_in, side * (y_in + depth)))
        s.box((x, y_lo, 0.0), (x + width, y_hi, height), dropout=rng.uniform(0.0, 0.25))
        face = side * y_in
        for _ in range(rng.integers(0, 4)):   # balconies, bay boxes, steps, shop awnings
            w = rng.uniform(1.0, 4.0)
            cx = rng.uniform(x + 0.5, x + width - 0.5 - w)
            z0 = rng.choice([0.0, rng.uniform(2.5, max(2.6, height - 1.5))])
            h = rng.uniform(0.3, 1.2) if z0 == 0.0 else rng.uniform(0.15, 1.5)
            out = rng.uniform(0.4, 1.5)
            y_a, y_b = sorted((face, face - side * out))
            s.box((cx, y_a, z0), (cx + w, y_b, z0 + h))
        x += width + (rng.uniform(0.0, 1.5) if rng.random() < 0.5 else 0.0)


def street_scene(rng, x0, x1):
    """Random street spanning x in [x0, x1]; returns (Scene, lane offset of the right lane)."""
    s = _Street()
    road = rng.uniform(3.6, 7.0)           # half width of the road
    walk = rng.uniform(2.0, 5.0)           # sidewalk width
    front = road + walk
    s.box((x0 - 20, -front - 60, -0.3), (x1 + 20, front + 60, 0.0))              # road and ground
    cross = [(c, rng.uniform(8.0, 16.0)) for c in np.arange(x0 + rng.uniform(20, 60), x1, rng.uniform(60, 140))]
    for side in (1, -1):
        y_a, y_b = sorted((side * road, side * front))
        segments, x = [], x0 - 20
        for c, w in cross:
            segments.append((x, c - w / 2))
            x = c + w / 2
        segments.append((x, x1 + 20))
        for a, b in segments:
            if b > a:
                s.box((a, y_a, 0.0), (b, y_b, 0.15))                              # raised sidewalk
        _building_row(rng, s, x0 - 20, x1 + 20, side, front, cross)
        for c, w in cross:   # buildings along the cross street, set back from the corner
            for sgn in (-1, 1):
                bx = c + sgn * (w / 2 + rng.uniform(8.0, 20.0))
                y0 = side * (front + rng.uniform(3.0, 10.0))
                lo, hi = sorted((y0, y0 + side * rng.uniform(10.0, 30.0)))
                s.box((bx - 5.0, lo, 0.0), (bx + 5.0, hi, rng.uniform(5.0, 18.0)))
        x = x0 + rng.uniform(0.0, 10.0)
        while x < x1:                      # parked cars at the kerb
            if rng.random() < 0.55 and not any(abs(x - c) < w / 2 + 3 for c, w in cross):
                half = (rng.uniform(1.9, 2.5), rng.uniform(0.85, 1.0), rng.uniform(0.7, 0.95))
                cy = side * (road - 1.2 + rng.uniform(-0.15, 0.15))
                s.yawed((x, cy, half[2] + 0.15), half, rng.normal(0.0, 0.04), dropout=rng.uniform(0.0, 0.3))
                x += 2 * half[0] + rng.uniform(0.6, 2.0)
            else:
                x += rng.uniform(3.0, 15.0)
        x = x0 + rng.uniform(0.0, 10.0)
        while x < x1:                      # poles (street lights, signs) and trees on the sidewalk
            y = side * (road + rng.uniform(0.4, 1.0))
            if rng.random() < 0.5:
                s.cyl(x, y, rng.uniform(0.06, 0.15), 0.15, rng.uniform(3.0, 8.0))
            else:
                trunk = rng.uniform(2.0, 3.5)
                s.cyl(x, y, rng.uniform(0.12, 0.3), 0.15, trunk)
                s.cyl(x, y, rng.uniform(1.2, 2.8), trunk, trunk + rng.uniform(2.0, 5.0), dropout=0.4)
            x += rng.uniform(6.0, 25.0)
    # Lane centre: the ego vehicle (1 m half width, 0.3 m drift) stays clear of the parked cars.
    return s.scene(), min(rng.uniform(0.3, 0.55) * road, road - 3.4)


def _pose(x, y, z, yaw, roll, pitch):
    T = np.eye(4)
    T[:3, :3] = so3_exp(np.array([0.0, 0.0, yaw])) @ so3_exp(np.array([0.0, pitch, 0.0])) @ so3_exp(np.array([roll, 0.0, 0.0]))
    T[:3, 3] = (x, y, z)
    return T


def keyframe_x(rng, num_scans, mode, spacing):
    """Distances along the street (m) of the outbound keyframes."""
    n_out = num_scans if mode == "drive" else max(1, (num_scans + 1) // 2)
    return np.concatenate([[0.0], np.cumsum(rng.uniform(*spacing, size=n_out - 1))])


def vehicle_path(rng, xs, num_scans, mode, spacing, lane, mount_height):
    """Keyframe poses (N, 4, 4): the right lane (y = -lane) with a slow drift and steering wobble;
    in ``loop`` mode back in the other lane facing -x, ending near the start."""
    poses, y = [], -lane
    for x in xs:
        y = np.clip(y + rng.normal(0.0, 0.08), -lane - 0.3, -lane + 0.3)
        poses.append(_pose(x, y, mount_height + rng.normal(0, 0.01), rng.normal(0, 0.02),
                           rng.normal(0, 0.01), rng.normal(0, 0.01)))
    n_back = num_scans - len(xs)
    if n_back > 0:
        back = np.linspace(xs[-1], 0.0, n_back + 1)[1:] + rng.uniform(-0.3, 0.3, n_back) * spacing[0]
        for x in back:
            poses.append(_pose(x, lane + np.clip(rng.normal(0, 0.1), -0.3, 0.3), mount_height + rng.normal(0, 0.01),
                               np.pi + rng.normal(0, 0.02), rng.normal(0, 0.01), rng.normal(0, 0.01)))
    return np.array(poses)


def generate_lidar_sequence(seed, num_scans, mode="drive", spacing=(1.5, 4.0), beams=32, ideal=False):
    if num_scans < 1:
        raise ValueError(f"num_scans must be >= 1, got {num_scans}")
    if mode not in MODES:
        raise ValueError(f"unknown mode '{mode}' (want one of {MODES})")
    if not (0 < spacing[0] <= spacing[1]):
        raise ValueError(f"spacing must be 0 < lo <= hi, got {spacing}")
    if beams < 2:
        raise ValueError(f"beams must be >= 2, got {beams}")
    rng = np.random.default_rng(seed)
    sensor = SpinningLidar(beams=beams)
    path_rng, scene_rng = np.random.default_rng(rng.integers(1 << 62)), np.random.default_rng(rng.integers(1 << 62))
    xs = keyframe_x(path_rng, num_scans, mode, spacing)
    scene, lane = street_scene(scene_rng, -sensor.max_range, xs[-1] + sensor.max_range)
    poses = vehicle_path(path_rng, xs, num_scans, mode, spacing, lane, sensor.mount_height)
    clouds = [sensor.render(scene, T, rng, ideal=ideal) for T in poses]
    world = np.linalg.inv(poses[0]) @ poses
    seq = Sequence(clouds, world, [f"scan_{i:03d}" for i in range(num_scans)])
    seq.meta = {"seed": int(seed), "num_scans": int(num_scans), "mode": mode, "spacing": list(spacing),
                "beams": beams, "ideal": bool(ideal), "boxes": int(len(scene.box_center)),
                "cylinders": int(len(scene.cyl)), "path_length_m": round(float(xs[-1]), 1)}
    return seq


def source_markdown(seq):
    m = seq.meta
    return "\n".join([
        f"# synthetic street LiDAR sequence (seed {m['seed']})",
        "- Origin: generated by `PYTHONPATH=training /usr/bin/python3 -m fuser_train.lidar "
        f"--seed {m['seed']} --scans {m['num_scans']} --mode {m['mode']}` (pcl_fuser).",
        "- License: same as pcl_fuser (generated data).",
        f"- Scans: {m['beams']}-beam spinning LiDAR keyframes {m['spacing'][0]}-{m['spacing'][1]} m apart "
        f"(mode {m['mode']}, path {m['path_length_m']} m), points in the sensor frame (x forward, y left, z up), "
        "metres, range 1-100 m; poses.txt = sensor -> world (world = sensor of scan 0).",
        f"- Scene: street with buildings, cars, poles and trees: {m['boxes']} boxes, {m['cylinders']} cylinders; "
        f"ideal={m['ideal']}.",
        f"- Points per scan: {[len(c) for c in seq.clouds]}.", ""])


def _main(argv=None):
    ap = argparse.ArgumentParser(description="Generate a synthetic street LiDAR sequence.")
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--scans", type=int, default=10)
    ap.add_argument("--mode", choices=MODES, default="drive")
    ap.add_argument("--spacing", type=float, nargs=2, default=(1.5, 4.0), metavar=("LO", "HI"),
                    help="keyframe spacing range (m)")
    ap.add_argument("--beams", type=int, default=32)
    ap.add_argument("--ideal", action="store_true", help="no noise or dropouts")
    ap.add_argument("--out", help="output folder (scan_XXX.ply, poses.txt, SOURCE.md)")
    args = ap.parse_args(argv)
    t0 = time.time()
    seq = generate_lidar_sequence(args.seed, args.scans, args.mode, tuple(args.spacing), args.beams, args.ideal)
    print(f"seed {args.seed}: {len(seq)} scans, mode {args.mode}, points {[len(c) for c in seq.clouds]}, "
          f"{time.time() - t0:.1f} s")
    if args.out:
        save_folder(seq, args.out, source_markdown(seq))
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(_main())
