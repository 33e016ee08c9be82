"""Bad input through the Python module: every case is a ValueError naming the problem, or a
documented sensible result with a warning -- never a crash or silent garbage. (Cases already in
test_bindings.py -- wrong shapes/dtypes, empty/all-NaN clouds, unknown method -- are not repeated.)

Huge coordinates: a float64 cloud farther than 1 km from the origin is centred on its own rounded
mean in double precision before the float32 conversion, and the poses are mapped back exactly
(T_i <- Translate(o_ref) T_i Translate(-o_i)); float32 input beyond 1e5 m has lost precision
already, and the result warns about it."""
import math
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

pcl_fuser = pytest.importorskip("pcl_fuser", reason="pcl_fuser module not built (build*/python)")

REPO = Path(__file__).resolve().parents[2]


def room(seed=0, n=4000, extent=2.0):
    """Floor, two walls and a box top, like engine_test::synthetic_scan."""
    rng = np.random.default_rng(seed)
    a, b = rng.uniform(0, extent, n), rng.uniform(0, extent, n)
    k = np.arange(n) % 4
    p = np.zeros((n, 3))
    p[k == 0] = np.c_[a, b, np.zeros(n)][k == 0]
    p[k == 1] = np.c_[a, np.zeros(n), 0.5 * b][k == 1]
    p[k == 2] = np.c_[np.zeros(n), b, 0.5 * a][k == 2]
    p[k == 3] = np.c_[0.5 * a + 0.8, 0.3 * b + 0.7, np.full(n, 0.4)][k == 3]
    return p + rng.normal(0, 0.003, p.shape)


def rot_z(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def pair():
    """Scan A and scan B = A seen from a pose moved by (Rz(0.3), t): T_{A<-B} = motion."""
    a = room(1)
    motion = np.eye(4)
    motion[:3, :3] = rot_z(0.3)
    motion[:3, 3] = [0.2, -0.1, 0.05]
    inv = np.linalg.inv(motion)
    b = a @ inv[:3, :3].T + inv[:3, 3]
    return a, b, motion


def rotation_deg(A, B):
    c = (np.trace(A[:3, :3].T @ B[:3, :3]) - 1) / 2
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


@pytest.fixture(scope="module")
def tiny_model(tmp_path_factory):
    tool = Path(os.environ.get("PCL_FUSER_BIN_DIR", REPO / "build" / "bin")) / "fuser_random_weights"
    if not tool.exists():
        pytest.skip("fuser_random_weights not built")
    out = tmp_path_factory.mktemp("model") / "tiny.safetensors"
    subprocess.run([str(tool), "--config", "tiny", "--out", str(out)], check=True, capture_output=True)
    return str(out)


def test_float64_far_away_clouds_are_centred_without_precision_loss():
    a, b, motion = pair()
    near = pcl_fuser.register([a, b], method="classical-full", voxel_size=0.05, threads=2)
    assert near.converged
    offset = np.array([5.0e6, 1.0e7, 120.0])  # UTM-like: float32 spacing here is 1 m
    far = pcl_fuser.register([a + offset, b + offset], method="classical-full", voxel_size=0.05, threads=2)
    assert far.converged, far.warnings
    assert not any("float32 resolution" in w for w in far.warnings), far.warnings
    np.testing.assert_array_equal(far.poses[0], np.eye(4))
    # In the far frame the relative pose is Translate(o) T_near Translate(-o).
    shift = np.eye(4)
    shift[:3, 3] = offset
    expected = shift @ near.poses[1] @ np.linalg.inv(shift)
    assert rotation_deg(far.poses[1], expected) < 0.2
    # Compared on the points (the translations carry the 1e7 m lever arm of any rotation difference).
    q = b[::97] + offset
    got = q @ far.poses[1][:3, :3].T + far.poses[1][:3, 3]
    want = q @ expected[:3, :3].T + expected[:3, 3]
    assert np.abs(got - want).max() < 0.01
    # ... and it really maps B onto A at the far location (1e7 m, double precision check).
    moved = (b + offset) @ far.poses[1][:3, :3].T + far.poses[1][:3, 3]
    assert np.median(np.linalg.norm(moved - (a + offset), axis=1)) < 0.02
    assert rotation_deg(near.poses[1], motion) < 1.0


def test_far_away_clouds_warn_the_learned_methods_only(tiny_model):
    # FUSER reads translation from sensor-frame coordinates; a centred scan has none to give.
    a, b, _ = pair()
    offset = np.array([31000.0, -27000.0, 420.0])
    far = [a + offset, b + offset]
    learned = pcl_fuser.register(far, method="fuser", model=tiny_model, threads=2)
    assert any("not in a sensor frame" in w and "scans 0 1" in w for w in learned.warnings), learned.warnings
    near = pcl_fuser.register([a, b], method="fuser", model=tiny_model, threads=2)
    assert not any("sensor frame" in w for w in near.warnings), near.warnings
    classical = pcl_fuser.register(far, method="classical-sparse", voxel_size=0.1, threads=2)
    assert not any("sensor frame" in w for w in classical.warnings), classical.warnings


def test_float32_far_away_clouds_warn_about_lost_precision():
    a, b, _ = pair()
    offset = np.array([5.0e6, 1.0e7, 0.0])
    try:
        r = pcl_fuser.register([(a + offset).astype(np.float32), (b + offset).astype(np.float32)],
                               method="classical-sparse", voxel_size=0.1, threads=2)
    except ValueError as e:  # the points collapsed onto a 1 m grid: the method's error + the note
        assert "float32 resolution" in str(e)
        return
    assert any("float32 resolution" in w for w in r.warnings), r.warnings
    assert r.poses.shape == (2, 4, 4)
    np.testing.assert_array_equal(r.poses[0], np.eye(4))


def test_some_non_finite_points_are_dropped_and_counted():
    a, b, _ = pair()
    dirty = b.copy()
    dirty[[5, 50, 500]] = [np.nan, 0, 0]
    dirty[7] = [np.inf, -np.inf, 1]
    r = pcl_fuser.register([a, dirty], method="classical-full", voxel_size=0.05, threads=2)
    clean = pcl_fuser.register([a, np.delete(b, [5, 7, 50, 500], axis=0)], method="classical-full",
                               voxel_size=0.05, threads=2)
    assert any("scan 1: dropped 4 non-finite points" in w for w in r.warnings), r.warnings
    np.testing.assert_array_equal(r.poses, clean.poses)


@pytest.mark.parametrize("method", ["classical-sparse", "fuser"])
def test_degenerate_clouds_give_a_sane_result(method, tiny_model):
    a = room(2)
    model = tiny_model if method == "fuser" else None
    for degenerate in (np.array([[0.3, 0.2, 1.0]]), np.tile([1.0, -2.0, 3.0], (300, 1))):
        try:
            r = pcl_fuser.register([a, degenerate], method=method, voxel_size=0.1, threads=2, model=model)
        except ValueError as e:  # documented alternative: a clear error naming the scan
            assert "scan 1" in str(e), e
            continue
        assert r.poses.shape == (2, 4, 4)
        np.testing.assert_array_equal(r.poses[0], np.eye(4))
        if np.isfinite(r.poses[1]).all():
            R = r.poses[1][:3, :3]
            np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-5)
        else:
            assert not r.registered[1]
        if method == "fuser":
            assert any("scan 1: extent" in w for w in r.warnings), r.warnings


def test_scale_far_outside_training_range_warns(tiny_model):
    r = pcl_fuser.register([room(3), 0.075 * room(4)], method="fuser", model=tiny_model, threads=2)
    assert any("scan 1: extent" in w and "training range" in w for w in r.warnings), r.warnings
    r = pcl_fuser.register([room(3, extent=70.0), room(4)], method="fuser", model=tiny_model, threads=2)
    assert any("scan 0: extent" in w for w in r.warnings), r.warnings
    assert not any("scan 1: extent" in w for w in r.warnings), r.warnings


@pytest.mark.parametrize("kwargs, message", [
    (dict(voxel_size=-0.1), "voxel size"),
    (dict(voxel_size=float("nan")), "voxel size"),
    (dict(threads=-2), "thread count"),
    (dict(reference=-1), "reference index"),
    (dict(reference=2), "reference index 2 is out of range for 2 scans"),
    (dict(method="classical"), "unknown method 'classical'"),
    (dict(diffusion_steps=0), "diffusion steps"),
    (dict(max_correspondence_distance=-1.0), "correspondence"),
])
def test_bad_parameters_raise_value_error_naming_them(kwargs, message):
    clouds = [room(5, n=500), room(6, n=500)]
    args = dict(method="classical-sparse", voxel_size=0.1)
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        pcl_fuser.register(clouds, **args)


def test_surrogate_given_as_prior_is_rejected(tmp_path):
    tool = Path(os.environ.get("PCL_FUSER_BIN_DIR", REPO / "build" / "bin")) / "fuser_random_weights"
    if not tool.exists():
        pytest.skip("fuser_random_weights not built")
    sur = tmp_path / "sur.safetensors"
    subprocess.run([str(tool), "--config", "tiny", "--role", "surrogate", "--out", str(sur)], check=True,
                   capture_output=True)
    with pytest.raises(ValueError, match="surrogate"):
        pcl_fuser.register([room(1, n=500), room(2, n=500)], method="fuser", model=str(sur))


def test_damaged_files_raise_value_error_naming_the_file(tmp_path):
    ply = tmp_path / "cut.ply"
    pcl_fuser.write_ply(ply, room(1, n=100))
    data = ply.read_bytes()
    ply.write_bytes(data[:-50])
    with pytest.raises(ValueError, match="cut.ply.*truncated"):
        pcl_fuser.read_ply(ply)
    pcd = tmp_path / "bad.pcd"
    pcd.write_text("# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
                   "WIDTH 5\nHEIGHT 1\nPOINTS 5\nDATA ascii\n1 2 3\n")
    with pytest.raises(ValueError, match="bad.pcd"):
        pcl_fuser.load_cloud(pcd)
    with pytest.raises(ValueError, match="scan.xyz"):
        (tmp_path / "scan.xyz").write_text("1 2 3\n")
        pcl_fuser.load_cloud(tmp_path / "scan.xyz")
    poses = tmp_path / "poses.txt"
    poses.write_text("a 1 0 0 0 0 1 0 0 0 0 1 0 0 0 0\n")
    with pytest.raises(ValueError, match="poses.txt.*line 1"):
        pcl_fuser.read_poses(poses)
    poses.write_text("a 1 0 0 0 0 1 0 0 0 0 1 zero 0 0 0 1\n")
    with pytest.raises(ValueError, match="'zero'"):
        pcl_fuser.read_poses(poses)
    poses.write_text("a 2 0 0 0 0 1 0 0 0 0 1 0 0 0 0 1\n")
    with pytest.raises(ValueError, match="not a rotation"):
        pcl_fuser.read_poses(poses)


def test_failed_write_leaves_no_partial_file(tmp_path):
    target = tmp_path / "out.ply"
    target.mkdir()
    with pytest.raises(ValueError, match="out.ply"):
        pcl_fuser.write_ply(target, room(1, n=50))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.ply"]
    assert list(target.iterdir()) == []
