"""Synthetic street LiDAR generator (fuser_train.lidar) and the classical pipeline on its scans."""
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from fuser_train.data import load_folder, read_poses_txt, save_folder
from fuser_train.lidar import generate_lidar_sequence, source_markdown

REPO = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("PCL_FUSER_BIN_DIR", REPO / "build" / "bin"))


def test_same_seed_identical_and_scans_look_like_a_spinning_lidar():
    a = generate_lidar_sequence(5, 3)
    b = generate_lidar_sequence(5, 3)
    c = generate_lidar_sequence(6, 3)
    for x, y in zip(a.clouds, b.clouds):
        assert np.array_equal(x, y)
    assert np.array_equal(a.poses, b.poses)
    assert not np.array_equal(a.clouds[0][:100], c.clouds[0][:100])
    assert np.allclose(a.poses[0], np.eye(4))
    for pts, T in zip(a.clouds, a.poses):
        assert pts.dtype == np.float32 and 20000 < len(pts) < 57600
        r = np.linalg.norm(pts, axis=1)
        assert r.min() >= 0.9 and r.max() <= 100.5
        # The road is 1.8 m below the sensor, all around it.
        near = (r < 15) & (pts[:, 2] < -1.5)
        assert np.abs(np.median(pts[near, 2]) + 1.8) < 0.05
        az = np.degrees(np.arctan2(pts[near, 1], pts[near, 0]))
        assert np.histogram(az, bins=12, range=(-180, 180))[0].min() > 0
        # No returns from the ego vehicle's roof.
        assert not np.any((np.abs(pts[:, 0]) < 1.5) & (np.abs(pts[:, 1]) < 0.8) & (pts[:, 2] < 0.2) & (pts[:, 2] > -1.5))
        R = T[:3, :3]
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-9)
    steps = np.linalg.norm(np.diff(a.poses[:, :3, 3], axis=0), axis=1)
    assert np.all((steps > 1.2) & (steps < 4.5))


def test_scans_agree_under_the_ground_truth():
    seq = generate_lidar_sequence(8, 2, ideal=True)
    world = seq.world_clouds()
    # Exact returns of one scene: the road near scan 0, seen by both scans, lies on one plane in
    # the world frame (most points: the selection also catches a few kerb and car faces).
    road = []
    for pts, w in zip(seq.clouds, world):
        m = (pts[:, 2] < -1.72) & (np.linalg.norm(w[:, :2] - seq.poses[0][:2, 3], axis=1) < 6)
        road.append(w[m])
    assert min(len(r) for r in road) > 500
    A = np.c_[road[0][:, :2], np.ones(len(road[0]))]
    plane, *_ = np.linalg.lstsq(A, road[0][:, 2], rcond=None)
    on = np.abs(A @ plane - road[0][:, 2]) < 0.01
    plane, *_ = np.linalg.lstsq(A[on], road[0][on, 2], rcond=None)
    for r in road:
        residual = np.abs(np.c_[r[:, :2], np.ones(len(r))] @ plane - r[:, 2])
        assert np.percentile(residual, 80) < 1e-3


def test_loop_mode_comes_back_in_the_other_lane():
    seq = generate_lidar_sequence(9, 8, mode="loop")
    x = seq.poses[:, 0, 3]
    assert np.argmax(x) in (3, 4) and x[-1] < x[1]
    heading = np.degrees(np.arctan2(seq.poses[:, 1, 0], seq.poses[:, 0, 0]))
    assert np.all(np.abs(heading[:4]) < 5) and np.all(np.abs(np.abs(heading[4:]) - 180) < 5)
    assert abs(seq.poses[-1, 1, 3] - seq.poses[0, 1, 3]) > 1.0  # the other lane


@pytest.mark.parametrize("kwargs, message", [
    (dict(num_scans=0), "num_scans"), (dict(num_scans=2, mode="spiral"), "mode"),
    (dict(num_scans=2, spacing=(3.0, 1.0)), "spacing"), (dict(num_scans=2, beams=1), "beams")])
def test_bad_settings_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        generate_lidar_sequence(1, **kwargs)


def _pair_errors(pred, gt):
    re, te = [], []
    for i in range(len(gt)):
        for j in range(i + 1, len(gt)):
            P = np.linalg.inv(pred[i]) @ pred[j]
            G = np.linalg.inv(gt[i]) @ gt[j]
            c = (np.trace(P[:3, :3].T @ G[:3, :3]) - 1) / 2
            re.append(np.degrees(np.arccos(np.clip(c, -1, 1))))
            te.append(np.linalg.norm(P[:3, 3] - G[:3, 3]))
    return np.array(re), np.array(te)


@pytest.mark.skipif(not (BIN / "fuser_align").exists(), reason=f"fuser_align not built in {BIN}")
def test_classical_sparse_registers_a_street_drive(tmp_path):
    """Keyframes 1.5-4 m apart, 32 beams, 100 m range: every pair of the
    8-scan drive within 0.3 deg / 6 cm."""
    seq = generate_lidar_sequence(902000008, 8)
    save_folder(seq, tmp_path / "drive", source_markdown(seq))
    out = tmp_path / "poses.txt"
    p = subprocess.run([str(BIN / "fuser_align"), "--method", "classical-sparse", "--threads", "2", "--quiet",
                        "--out", str(out), str(tmp_path / "drive")], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    names, pred = read_poses_txt(out)
    assert names == seq.names
    re, te = _pair_errors(pred, load_folder(tmp_path / "drive").poses)
    assert re.max() < 0.3 and te.max() < 0.06, (re.max(), te.max(), np.median(re), np.median(te))
