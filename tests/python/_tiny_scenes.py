"""Test-only scene generator (small rooms seen by a cone sensor), independent of fuser_train.synth."""
import numpy as np

from fuser_train.data import Sequence
from fuser_train.se3 import so3_exp


def _room_points(rng, n=12000):
    L, W, H = rng.uniform(4, 6), rng.uniform(3.5, 5), 2.6
    pts = []
    for _ in range(n):
        f = rng.integers(6)
        u, v = rng.uniform(0, 1, 2)
        p = [(u * L, v * W, 0.0), (u * L, v * W, H), (0.0, u * W, v * H), (L, u * W, v * H),
             (u * L, 0.0, v * H), (u * L, W, v * H)][f]
        pts.append(p)
    pts = np.array(pts)
    for _ in range(4):  # box furniture on the floor
        c = rng.uniform([0.5, 0.5, 0], [L - 0.5, W - 0.5, 0])
        s = rng.uniform(0.3, 0.9, 3)
        q = rng.uniform(-0.5, 0.5, (1500, 3)) * s
        ax = rng.integers(3, size=1500)
        q[np.arange(1500), ax] = np.sign(q[np.arange(1500), ax]) * 0.5 * s[ax]
        pts = np.vstack([pts, q + c + [0, 0, s[2] / 2]])
    return pts, (L, W)


def tiny_sequence(seed: int, num_scans: int, points_per_scan: int = 2500, max_range: float = 4.0) -> Sequence:
    rng = np.random.default_rng(seed)
    world, (L, W) = _room_points(rng)
    clouds, poses = [], []
    centre = np.array([L / 2, W / 2, 1.3])
    yaw0 = rng.uniform(0, 2 * np.pi)
    for k in range(num_scans):
        yaw = yaw0 + 0.5 * k + rng.normal(0, 0.1)
        pos = centre + rng.normal(0, 0.3, 3) * [1, 1, 0.2]
        R = so3_exp(np.array([0, 0, yaw])) @ so3_exp(np.array([0, rng.normal(0, 0.1), 0]))
        rel = (world - pos) @ R  # sensor frame, x forward
        d = np.linalg.norm(rel, axis=1)
        keep = (rel[:, 0] > 0.4 * d) & (d < max_range)
        p = rel[keep]
        p = p[rng.choice(len(p), min(points_per_scan, len(p)), replace=False)]
        p = p + rng.normal(0, 0.005, p.shape)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, pos
        clouds.append(p.astype(np.float32))
        poses.append(T)
    return Sequence(clouds, np.stack(poses), [f"scan_{k:03d}" for k in range(num_scans)])
