"""The examples run end to end on three real scans (examples/register.py,
examples/replace_pose_graph.py, example_align_folder when built)."""
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

pcl_fuser = pytest.importorskip("pcl_fuser", reason="pcl_fuser module not built (build*/python)")

REPO = Path(__file__).resolve().parents[2]
DATA = Path(os.environ.get("PCL_FUSER_SHARED_DATA", REPO.parent / "shared" / "data"))
CLIP = DATA / "3dmatch_toolbox_rgbd_clip10"
SCANS = [0, 4, 9]

pytestmark = pytest.mark.skipif(not (CLIP / "poses.txt").exists(), reason=f"no data at {CLIP}")


def rotation_error_deg(A, B):
    c = (np.trace(A[:3, :3].T @ B[:3, :3]) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(c, -1.0, 1.0))))


def relative_errors(poses, gt):
    out = []
    for i in range(len(gt)):
        for j in range(i + 1, len(gt)):
            T = np.linalg.inv(poses[i]) @ poses[j]
            G = np.linalg.inv(gt[i]) @ gt[j]
            out.append((rotation_error_deg(T, G), np.linalg.norm(T[:3, 3] - G[:3, 3])))
    return np.array(out)


@pytest.fixture
def folder(tmp_path):
    names, gt = pcl_fuser.read_poses(CLIP / "poses.txt")
    d = tmp_path / "scans"
    d.mkdir()
    for k in SCANS:
        (d / f"scan_{k:03d}.ply").symlink_to(CLIP / f"scan_{k:03d}.ply")
    pcl_fuser.write_poses(d / "poses.txt", [f"scan_{k:03d}" for k in SCANS], gt[SCANS])
    return d, gt[SCANS]


def run(args, **kw):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
    proc = subprocess.run(args, capture_output=True, text=True, env=env, timeout=600, **kw)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc.stdout


def test_register_py(folder, tmp_path):
    d, gt = folder
    out = run([sys.executable, str(REPO / "examples" / "register.py"), str(d),
               "--method", "classical-full", "--voxel", "0.05", "--output", str(tmp_path / "p.txt")])
    assert "converged: True" in out and "RR 100.0%" in out
    names, poses = pcl_fuser.read_poses(tmp_path / "p.txt")
    assert names == ["scan_000", "scan_004", "scan_009"]
    err = relative_errors(poses, gt)
    assert err[:, 0].max() < 5.0 and err[:, 1].max() < 0.1
    # --method icp --init: the classical result, every scan moved 3 cm, is refined back.
    start = poses.copy()
    start[1:, :3, 3] += 0.03
    pcl_fuser.write_poses(tmp_path / "init.txt", names, start)
    out = run([sys.executable, str(REPO / "examples" / "register.py"), str(d), "--method", "icp",
               "--init", str(tmp_path / "init.txt"), "--voxel", "0.05", "--output", str(tmp_path / "q.txt")])
    assert "converged: True" in out and "RR 100.0%" in out
    err = relative_errors(pcl_fuser.read_poses(tmp_path / "q.txt")[1], gt)
    assert err[:, 0].max() < 5.0 and err[:, 1].max() < 0.1


def test_replace_pose_graph_py(folder, tmp_path):
    d, gt = folder
    # A drifting odometry: each scan off by a growing rotation and translation.
    rng = np.random.default_rng(0)
    odometry = gt.copy()
    for k in range(1, len(gt)):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = np.radians(4.0 * k)
        K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        R = np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K
        odometry[k, :3, :3] = odometry[k, :3, :3] @ R
        odometry[k, :3, 3] += 0.08 * k
    stamps = [100.5 + k for k in range(len(gt))]
    pcl_fuser.write_tum(d / "trajectory.tum", odometry, stamps)

    # Global registration (the odometry ignored) and icp (the odometry refined).
    for method in ("classical-full", "icp"):
        out_dir = tmp_path / f"refined_{method}"
        run([sys.executable, str(REPO / "examples" / "replace_pose_graph.py"), str(d),
             "--method", method, "--voxel", "0.05", "--output", str(out_dir)])
        got_stamps, refined = pcl_fuser.read_tum(out_dir / "trajectory.tum")
        np.testing.assert_allclose(got_stamps, stamps)
        np.testing.assert_allclose(refined[0], odometry[0], atol=1e-6)  # the odometry's world frame
        before, after = relative_errors(odometry, gt), relative_errors(refined, gt)
        assert after[:, 0].max() < 5.0 and after[:, 1].max() < 0.1, method
        assert after[:, 0].max() < before[:, 0].max() and after[:, 1].max() < before[:, 1].max(), method
        for name in ("pose_graph.g2o", "pose_graph.json"):
            nodes, edges = pcl_fuser.read_pose_graph(out_dir / name)
            np.testing.assert_allclose(nodes, refined, atol=1e-5)
            assert edges, name
        names, poses = pcl_fuser.read_poses(out_dir / "poses.txt")
        assert names == ["scan_000", "scan_004", "scan_009"]

    # The same odometry as a KISS-ICP / KITTI pose file (12 values a line): refined the same way,
    # written back in that layout.
    pcl_fuser.write_kitti(d / "poses_kitti.txt", odometry)
    out_dir = tmp_path / "refined_kitti"
    run([sys.executable, str(REPO / "examples" / "replace_pose_graph.py"), str(d), "--method", "icp",
         "--trajectory", "poses_kitti.txt", "--voxel", "0.05", "--output", str(out_dir)])
    assert len((out_dir / "trajectory_kitti.txt").read_text().split("\n")[0].split()) == 12
    names, refined_kitti = pcl_fuser.read_poses(out_dir / "trajectory_kitti.txt")
    assert names == []
    np.testing.assert_allclose(refined_kitti, refined, atol=1e-6)  # refined: the icp run's TUM output


def test_align_folder_cpp(folder):
    exe = Path(os.environ.get("PCL_FUSER_BIN_DIR", REPO / "build" / "bin")) / "example_align_folder"
    if not exe.exists():
        pytest.skip(f"{exe} not built")
    d, gt = folder
    out = run([str(exe), str(d), "classical-full", "0.05"])
    lines = [l.split() for l in out.strip().splitlines()]
    assert [l[0] for l in lines] == ["scan_000", "scan_004", "scan_009"]
    poses = np.array([np.array(l[1:], dtype=float).reshape(4, 4) for l in lines])
    err = relative_errors(poses, gt)
    assert err[:, 0].max() < 5.0 and err[:, 1].max() < 0.1
