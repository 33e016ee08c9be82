"""Method icp from initial poses that turned a whole stretch of a sequence (an odometry jump, a
wrong loop closure): the stretch is one rigid block, tied internally by its ICP edges but to the
rest by none, and it must be placed back as a whole. Placing it by one pairwise RANSAC edge put it
120-180 deg off here: in a room, single scans match turned corners well, and the edge's few-degree
error swings the far end of a 10-scan block into free space another scan saw."""
import numpy as np
import pytest

pcl_fuser = pytest.importorskip("pcl_fuser", reason="pcl_fuser module not built (build*/python)")
from fuser_train.synth import generate_sequence  # noqa: E402


def rotation_error_deg(A, B):
    c = (np.trace(A[:3, :3].T @ B[:3, :3]) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def turned(poses, first, deg, shift):
    """poses with scans first.. moved as one block: turned by deg about the camera's vertical
    (y) axis through their centroid, then shifted."""
    a = np.radians(deg)
    R = np.array([[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]])
    c = poses[first:, :3, 3].mean(axis=0)
    G = np.eye(4)
    G[:3, :3] = R
    G[:3, 3] = c - R @ c + np.asarray(shift)
    out = poses.copy()
    out[first:] = G @ poses[first:]
    return out


def test_turned_stretch_of_a_sequence_is_placed_back_as_one_block():
    seq = generate_sequence(900000700, 20, mode="video")  # held-out seed (training uses < 10^6)
    gt = seq.poses
    init = turned(gt, 10, 120.0, [0.5, 0.0, 0.3])
    r = pcl_fuser.register(seq.clouds, method="icp", initial_poses=init, threads=2)
    assert any(w.startswith("scan(s) 10 11 12 13 14 15 16 17 18 19 were misplaced by the initial poses")
               for w in r.warnings), r.warnings
    g0 = np.linalg.inv(gt[0])
    for k in range(10, 20):  # in scan 0's gauge, like the result
        truth = g0 @ gt[k]
        assert rotation_error_deg(r.poses[k], truth) < 15.0, k
        assert np.linalg.norm(r.poses[k][:3, 3] - truth[:3, 3]) < 0.5, k
