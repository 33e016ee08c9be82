"""A drifting odometry for the datasets that have none: the true frame-to-frame motions, each
with a random error, chained, so the error grows along the sequence the way a SLAM front end's
does. It is the `odometry` baseline and the initial poses of the `icp` method (deterministic)."""
import numpy as np
from fuser_train.se3 import so3_exp

from .scoring import read_pose_text

SIGMA_DEG = 2.0   # per-frame rotation error (per axis)
SIGMA_M = 0.05    # per-frame translation error (per axis)
SEED = 0


def drifted(gt, sigma_deg=SIGMA_DEG, sigma_m=SIGMA_M, seed=SEED):
    """gt: (N, 4, 4) scan -> world in frame order; returns the drifted chain (starts at gt[0])."""
    rng = np.random.default_rng(seed)
    out = [gt[0].copy()]
    for i in range(1, len(gt)):
        noise = np.eye(4)
        noise[:3, :3] = so3_exp(rng.normal(0.0, np.radians(sigma_deg), 3))
        noise[:3, 3] = rng.normal(0.0, sigma_m, 3)
        out.append(out[-1] @ np.linalg.inv(gt[i - 1]) @ gt[i] @ noise)
    return np.array(out)


def write_drifted(data_dir, scan_names, path, missing_every=0, exact=False):
    """Writes the drifted odometry of a dataset folder (its poses.txt, scans in name order);
    missing_every=k > 0 leaves out scans k-1, 2k-1, ... (gaps in the odometry); exact: the
    ground truth itself, without drift."""
    gt = read_pose_text(f"{data_dir}/poses.txt")
    poses = np.array([gt[n] for n in scan_names])
    if not exact:
        poses = drifted(poses)
    with open(path, "w") as f:
        for k, (name, T) in enumerate(zip(scan_names, poses)):
            if missing_every > 0 and k % missing_every == missing_every - 1:
                continue
            f.write(name + " " + " ".join(f"{v:.10g}" for v in T.reshape(-1)) + "\n")
