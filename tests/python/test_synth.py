"""Synthetic indoor sequence generator: determinism, GT consistency, overlap mix, sizes, CLI."""
import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from fuser_train.data import load_folder
from fuser_train.overlap import nn_distance, overlap_matrix
from fuser_train.synth import MIN_SCAN_POINTS, generate_sequence

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_same_seed_identical_and_different_seeds_differ():
    a = generate_sequence(7, 4)
    b = generate_sequence(7, 4)
    c = generate_sequence(8, 4)
    assert len(a) == 4 and a.names == ["scan_000", "scan_001", "scan_002", "scan_003"]
    for x, y in zip(a.clouds, b.clouds):
        assert x.dtype == np.float32 and x.shape[1] == 3
        assert np.array_equal(x, y)
    assert np.array_equal(a.poses, b.poses)
    assert a.poses.dtype == np.float64 and a.poses.shape == (4, 4, 4)
    assert not (len(a.clouds[0]) == len(c.clouds[0]) and np.array_equal(a.clouds[0], c.clouds[0]))
    assert not np.allclose(a.poses[1:], c.poses[1:])


def test_poses_rigid_and_world_frames():
    seq = generate_sequence(11, 5)
    assert np.allclose(seq.poses[0], np.eye(4))  # world = first camera by default
    for T in seq.poses:
        R = T[:3, :3]
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-9) and np.isclose(np.linalg.det(R), 1.0)
        assert np.allclose(T[3], [0, 0, 0, 1])
    room = generate_sequence(11, 5, world_frame="room")
    heights = room.poses[:, 2, 3]
    assert np.all((heights >= 1.0 - 1e-9) & (heights <= 2.0 + 1e-9))  # camera 1-2 m above the floor
    # camera convention: y (down) points mostly along -z_world
    assert np.all(room.poses[:, 2, 1] < -0.5)
    rel_room = np.linalg.inv(room.poses[0]) @ room.poses
    assert np.allclose(rel_room, seq.poses, atol=1e-9)
    for x, y in zip(seq.clouds, room.clouds):
        assert np.array_equal(x, y)


def test_frames_that_see_nothing_are_redrawn():
    # Before the re-draw, seed 900000064 (4 video scans) gave a scan of 0 points: its camera passes
    # a wall closer than the minimum range (900000068: 492 points). Re-drawn frames stay nearby in
    # time and the poses still match the scans.
    for seed in (900000064, 900000068):
        seq = generate_sequence(seed, 4, mode="video")
        assert min(len(c) for c in seq.clouds) >= MIN_SCAN_POINTS, seed
        times = seq.meta["frames_time_s"]
        assert all(b > a for a, b in zip(times, times[1:])), times
        assert all(m < 0.05 for m, _ in _gt_residual(seq, [(0, 1), (1, 2), (2, 3)])), seed


def _gt_residual(seq, pairs, radius=0.1):
    world = seq.world_clouds()
    meds = []
    for i, j in pairs:
        d = nn_distance(world[i], world[j], radius)
        ok = np.isfinite(d)
        if ok.mean() > 0.3:
            meds.append((np.median(d[ok]), np.median(np.linalg.norm(seq.clouds[i][ok], axis=1))))
    return meds


def test_gt_poses_put_scans_on_the_same_surfaces():
    # exact depth: residual is only the sampling spacing (stride 4 at ~2-3 m: ~2 cm grid)
    ideal = generate_sequence(3, 6, ideal=True, mode="video")
    meds = _gt_residual(ideal, [(i, i + 1) for i in range(5)])
    assert len(meds) >= 3
    assert max(m for m, _ in meds) < 0.012
    # noisy sensor: within 2x the Kinect noise level at the typical range (plus the same spacing)
    noisy = generate_sequence(3, 6, mode="video", noise_scale=1.0)
    meds = _gt_residual(noisy, [(i, i + 1) for i in range(5)])
    assert len(meds) >= 3
    for med, rng_med in meds:
        sigma = 0.0012 + 0.0019 * (rng_med - 0.4) ** 2
        assert med < 2 * sigma, (med, rng_med, sigma)
    # wrong poses must not fit: the same scans with reversed pose order barely overlap
    wrong = generate_sequence(3, 6, ideal=True, mode="video")
    ov_ok = overlap_matrix(wrong, radius=0.03, max_points=1500)
    wrong.poses = wrong.poses[::-1].copy()
    ov_bad = overlap_matrix(wrong, radius=0.03, max_points=1500)
    adj_ok = np.mean([ov_ok[i, i + 1] for i in range(5)])
    adj_bad = np.mean([ov_bad[i, i + 1] for i in range(5) if i + 1 != 5 - i])
    assert adj_ok > 0.4 and adj_bad < 0.5 * adj_ok, (adj_ok, adj_bad)


def _median_cm_per_deg(settings, seeds=range(900000300, 900000308)):
    from fuser_train.trajectory import adjacent_motion
    m = np.concatenate([adjacent_motion(generate_sequence(s, 10, **settings).poses) for s in seeds])
    return 100 * np.median(m[:, 0]) / np.median(m[:, 1])


def test_scan_mode_moves_like_rgbd_scanning():
    # Consecutive real RGB-D frames (3DMatch clip10) move ~2.7 cm per degree; the walk-through
    # trajectory turns in place (~1); the scanning trajectory at a fixed frame rate is close to real.
    scan = _median_cm_per_deg({"mode": "scan", "frame_gap": [0.1, 0.3]})
    walk = _median_cm_per_deg({"mode": "video", "frame_gap": [0.1, 0.3]})
    assert scan > 2.0 and scan > 1.5 * walk, (scan, walk)
    seq = generate_sequence(21, 8, mode="scan", frame_gap=[0.1, 0.3], world_frame="room")
    gaps = np.diff(seq.meta["frames_time_s"])
    assert np.all((gaps > 0.05) & (gaps < 0.35)), gaps
    assert np.median(seq.poses[:, 2, 2]) < 0  # it looks down at the surfaces it scans
    depth = np.median(np.concatenate([c[:, 2] for c in seq.clouds]))
    assert 0.8 < depth < 3.5, depth
    meds = _gt_residual(seq, [(i, i + 1) for i in range(7)])
    assert len(meds) >= 5
    for med, rng_med in meds:
        assert med < 2 * (0.0012 + 0.0019 * (rng_med - 0.4) ** 2) + 0.01, (med, rng_med)


def _occupied_cells(pts, cell=0.05):
    return len(np.unique(np.floor(pts / cell).astype(np.int64), axis=0))


def test_fragments_fuse_later_frames_into_the_first_frames_camera():
    settings = dict(mode="video", frame_gap=[1.0, 2.0], ideal=True)
    single = generate_sequence(12, 5, **settings)
    frag = generate_sequence(12, 5, fragment_frames=[8, 12], fragment_span=[1.0, 2.0], **settings)
    assert np.array_equal(single.poses, frag.poses)  # same scene, trajectory and first frames
    assert frag.meta["fragment_frames"] == [8, 12] and single.meta["fragment_frames"] is None
    grew = 0
    for one, many in zip(single.clouds, frag.clouds):
        assert many.dtype == np.float32 and np.isfinite(many).all()
        # the first frame is part of its fragment (within a voxel's half diagonal of the averages)
        d = nn_distance(one.astype(np.float64), many.astype(np.float64), 0.1)
        assert np.median(d) < 0.01, np.median(d)
        grew += _occupied_cells(many) > 1.2 * _occupied_cells(one)
    assert grew >= 4  # the camera moved while the fragment was recorded: it covers more surface
    # the later frames were placed by their true relative poses: fragments meet on the same surfaces
    meds = _gt_residual(frag, [(i, i + 1) for i in range(4)])
    assert len(meds) >= 2
    assert max(m for m, _ in meds) < 0.012, meds


def test_fragment_settings_validation():
    for frames in ([0, 3], [4, 2], [1, 500], [1.5, 3]):
        with pytest.raises(ValueError, match="fragment_frames"):
            generate_sequence(1, 3, fragment_frames=frames)
    with pytest.raises(ValueError, match="fragment_span"):
        generate_sequence(1, 3, fragment_frames=[2, 3], fragment_span=[2, 1])
    with pytest.raises(ValueError, match="fragment_span needs fragment_frames"):
        generate_sequence(1, 3, fragment_span=[1, 2])


def test_long_frame_gaps_fit_in_the_clip():
    seq = generate_sequence(4, 5, mode="scan", frame_gap=[8, 10], max_points=500)
    gaps = np.diff(seq.meta["frames_time_s"])
    assert np.all(gaps > 7.5), gaps  # no frame clipped to the end of a too short clip


def test_frame_gap_validation():
    for gap in ([0, 1], [2, 1], [0.1, 20]):
        with pytest.raises(ValueError, match="frame_gap"):
            generate_sequence(1, 3, mode="scan", frame_gap=gap)


def test_overlap_mix_over_seeds():
    adjacent, far = [], []
    for seed in range(100, 110):
        seq = generate_sequence(seed, 6)
        ov = overlap_matrix(seq, radius=0.05, max_points=1500)
        ov = 0.5 * (ov + ov.T)
        if seq.meta["mode"] != "sparse":
            adjacent += [ov[i, i + 1] for i in range(len(seq) - 1)]
        far.append(ov[0, len(seq) // 2:].min())
    adjacent = np.array(adjacent)
    in_range = np.mean((adjacent >= 0.25) & (adjacent <= 0.95))
    assert in_range >= 0.7, np.round(adjacent, 2)
    assert np.mean(np.array(far) < 0.05) >= 0.3, np.round(far, 2)  # some far pairs ~ 0 overlap


def test_point_counts_and_ranges():
    counts = []
    for seed in (200, 201, 202):
        seq = generate_sequence(seed, 4)
        for c in seq.clouds:
            counts.append(len(c))
            z = c[:, 2]
            assert z.min() > 0.29 and z.max() < 5.0 + 1e-3  # sensor range window, camera frame
            assert np.isfinite(c).all()
    counts = np.array(counts)
    assert np.median(counts) > 5000 and np.median(counts) < 20000, counts
    assert counts.min() > 500


def test_speed_8_scans():
    generate_sequence(0, 2)  # warm-up imports / caches
    t0 = time.time()
    generate_sequence(300, 8)
    assert time.time() - t0 < 5.0  # ~0.5 s on an idle core; generous for a loaded CI box


def test_settings_validation():
    with pytest.raises(ValueError, match="unknown settings"):
        generate_sequence(1, 3, colour=True)
    with pytest.raises(ValueError, match="mode"):
        generate_sequence(1, 3, mode="teleport")
    with pytest.raises(ValueError, match="num_scans"):
        generate_sequence(1, 0)


def test_settings_mixture_draws_each_sequence_from_its_seed():
    from fuser_train.synth import settings_generator
    small = {"mode": "video", "adjacent_overlap": [0.85, 0.98], "max_points": 500}
    gen = settings_generator(json.dumps([{"mode": "video", "max_points": 500, "weight": 3}, small]))
    picks = [tuple(gen(s, 2).meta["adjacent_overlap"]) for s in range(12)]
    assert set(picks) == {(0.35, 0.85), (0.85, 0.98)}, picks
    again = settings_generator([{"mode": "video", "max_points": 500, "weight": 3}, small])
    for s in (0, 5):
        assert np.array_equal(gen(s, 2).clouds[1], again(s, 2).clouds[1])
    # One object is the plain settings, as before.
    one = settings_generator('{"mode": "video", "max_points": 500}')(4, 2)
    assert np.array_equal(one.clouds[1], generate_sequence(4, 2, mode="video", max_points=500).clouds[1])


def test_settings_preset_is_its_mixture():
    from fuser_train.synth import SETTINGS_PRESETS, settings_generator
    named, spelled = settings_generator("lineage"), settings_generator(json.dumps(SETTINGS_PRESETS["lineage"]))
    for s in (3, 8):
        a, b = named(s, 2), spelled(s, 2)
        assert a.meta["mode"] == b.meta["mode"] and np.array_equal(a.clouds[1], b.clouds[1])
    with pytest.raises(ValueError, match="neither JSON.*lineage"):
        settings_generator("lineag")
    near = SETTINGS_PRESETS["lineage_near"]
    assert sum(e["weight"] for e in near) == pytest.approx(1.0)
    assert sum(e["weight"] for e in near if e.get("max_range") == [2.5, 3.5]) == pytest.approx(0.3)
    gen = settings_generator("lineage_near")
    ranges = [gen(s, 1).meta["sensor"]["max_range"] for s in range(10)]
    assert any(r <= 3.5 for r in ranges) and any(r > 3.5 for r in ranges), ranges
    cluttered = SETTINGS_PRESETS["lineage_cluttered"]
    assert sum(e["weight"] for e in cluttered) == pytest.approx(1.0)
    assert sum(e["weight"] for e in cluttered if e.get("tilt") == 1.0) == pytest.approx(0.5)
    assert sum(e["weight"] for e in cluttered if e.get("max_range")) == pytest.approx(0.3)


def test_settings_mixture_validation():
    from fuser_train.synth import settings_generator
    for spec, msg in (("[]", "empty"), ('[{"mode": "video"}, 3]', "entry 1 must be a JSON object"),
                      ('[{"weight": 0}]', "weight"), ('[{"weight": "x"}]', "weight"), ('[{"weight": true}]', "weight"),
                      ('[{"mode": "video", "colour": 1}]', "unknown settings")):
        with pytest.raises(ValueError, match=msg):
            settings_generator(spec)


def test_cli_writes_loadable_folder(tmp_path):
    out = tmp_path / "seq"
    env = dict(os.environ, PYTHONPATH=os.path.join(REPO, "training"))
    res = subprocess.run([sys.executable, "-m", "fuser_train.synth", "--seed", "5", "--scans", "3",
                          "--max-points", "2000", "--out", str(out), "--stats"],
                         env=env, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "overlap" in res.stdout
    seq = load_folder(out)
    ref = generate_sequence(5, 3, max_points=2000)
    assert len(seq) == 3 and all(len(c) <= 2000 for c in seq.clouds)
    for a, b in zip(seq.clouds, ref.clouds):
        assert np.array_equal(a, b)
    assert np.allclose(seq.poses, ref.poses, atol=1e-12)
    text = (out / "SOURCE.md").read_text()
    assert "seed 5" in text and "Sensor" in text


@pytest.mark.parametrize("extra", [[], ["--fragment-frames", "3", "5", "--fragment-span", "0.5", "1.0"]])
def test_source_md_command_reproduces_the_folder(tmp_path, extra):
    env = dict(os.environ, PYTHONPATH=os.path.join(REPO, "training"))
    first = tmp_path / "a"
    res = subprocess.run([sys.executable, "-m", "fuser_train.synth", "--seed", "6", "--scans", "3", "--mode", "scan",
                          "--frame-gap", "0.1", "0.4", "--max-points", "1500", "--out", str(first)] + extra,
                         env=env, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    line = next(l for l in (first / "SOURCE.md").read_text().splitlines() if l.startswith("- Origin"))
    command = line.split("`")[1].split()
    assert command[:3] == ["PYTHONPATH=training", "/usr/bin/python3", "-m"] and "--frame-gap" in command
    assert all(flag in command for flag in extra if flag.startswith("--"))
    again = tmp_path / "b"
    res = subprocess.run([sys.executable] + command[2:] + ["--out", str(again)],
                         env=env, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert (first / "poses.txt").read_bytes() == (again / "poses.txt").read_bytes()
    assert (first / "scan_002.ply").read_bytes() == (again / "scan_002.ply").read_bytes()


def test_max_range_fixed_or_drawn_per_sequence(tmp_path):
    """max_range: a fixed limit bounds every return; a (lo, hi) range is drawn per seed from a
    stream of its own (lo == hi is the fixed value, point for point); bad values are refused, on
    the command line too, by name; SOURCE.md's command reproduces a drawn one."""
    fixed = generate_sequence(7, 3, max_range=2.5, max_points=3000)
    assert all(np.linalg.norm(c, axis=1).max() < 2.5 / 0.8 and c[:, 2].max() < 2.5 + 1e-3 for c in fixed.clouds)
    pair = generate_sequence(7, 3, max_range=[2.5, 2.5], max_points=3000)
    assert all(np.array_equal(a, b) for a, b in zip(fixed.clouds, pair.clouds))
    drawn = {generate_sequence(s, 1, max_range=(2.5, 3.5), max_points=100).meta["sensor"]["max_range"] for s in range(6)}
    assert len(drawn) == 6 and all(2.5 <= r <= 3.5 for r in drawn), drawn
    for bad in (0.5, 11.0, (3.0, 2.0), (2.0,), True, "3"):
        with pytest.raises(ValueError, match="max_range must be"):
            generate_sequence(1, 2, max_range=bad)
    env = dict(os.environ, PYTHONPATH=os.path.join(REPO, "training"))
    res = subprocess.run([sys.executable, "-m", "fuser_train.synth", "--seed", "1", "--max-range", "0.5", "3"],
                         env=env, capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "max_range must be" in res.stderr and "Traceback" not in res.stderr
    out = tmp_path / "near"
    res = subprocess.run([sys.executable, "-m", "fuser_train.synth", "--seed", "8", "--scans", "2", "--max-points", "800",
                          "--max-range", "2.5", "3.5", "--out", str(out)], env=env, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "--max-range 2.5 3.5" in (out / "SOURCE.md").read_text()
    ref = generate_sequence(8, 2, max_points=800, max_range=(2.5, 3.5))
    assert all(np.array_equal(a, b) for a, b in zip(load_folder(out).clouds, ref.clouds))


def _rotz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _one_box_scene(yaw, tilt):
    from fuser_train.scene import Scene
    return Scene(box_center=np.array([[2.0, 0.3, 0.1]]), box_half=np.array([[0.4, 0.25, 0.6]]), box_yaw=np.array([yaw]),
                 box_dropout=np.zeros(1), cyl=np.zeros((0, 5)), cyl_dropout=np.zeros(0), height=3.0,
                 origin=np.zeros(2), room_id=np.zeros((1, 1), dtype=np.int32), blocked=np.zeros((1, 1), dtype=bool),
                 layout="test", box_tilt=None if tilt is None else tilt[None])


def test_tilted_boxes_raycast_on_their_faces():
    """A tilt that is a yaw hits where the yawed box does; a general tilt puts every hit on a face of
    the rotated box with that face's normal, facing the ray."""
    from fuser_train.raycast import raycast
    rng = np.random.default_rng(3)
    dirs = rng.normal(size=(4000, 3)) * [0.15, 0.3, 0.4] + [1.0, 0.0, 0.0]
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    t_yaw, n_yaw, _ = raycast(_one_box_scene(0.5, None), np.zeros(3), dirs)
    t_tilt, n_tilt, _ = raycast(_one_box_scene(0.0, _rotz(0.5)), np.zeros(3), dirs)
    hit = np.isfinite(t_yaw)
    assert 1000 < hit.sum() < 3900 and np.array_equal(hit, np.isfinite(t_tilt))
    assert np.allclose(t_yaw[hit], t_tilt[hit], atol=1e-4) and np.allclose(n_yaw[hit], n_tilt[hit], atol=1e-6)
    from fuser_train.scene import _rotation
    tilt = _rotation(np.array([0.3, -0.8, 0.5]) / np.linalg.norm([0.3, -0.8, 0.5]), 0.9)
    rot = _rotz(0.4) @ tilt
    t, n, _ = raycast(_one_box_scene(0.4, tilt), np.zeros(3), dirs)
    hit = np.isfinite(t)
    assert hit.sum() > 1000
    local = ((t[hit, None] * dirs[hit]) - [2.0, 0.3, 0.1]) @ rot / [0.4, 0.25, 0.6]
    assert np.all(np.abs(local) < 1 + 1e-4) and np.allclose(np.abs(local).max(1), 1.0, atol=1e-4)
    face = np.argmax(np.abs(local), axis=1)
    expect = rot[:, face].T * np.sign(local[np.arange(len(face)), face])[:, None]
    assert np.allclose(n[hit], expect, atol=1e-6)
    assert np.all(np.einsum("ij,ij->i", n[hit], dirs[hit]) < 0)
    # the same box without its tilt is hit elsewhere: the tilt is not ignored
    t_flat, _, _ = raycast(_one_box_scene(0.4, None), np.zeros(3), dirs)
    assert np.mean(np.abs(t_flat[hit] - t[hit]) > 0.01) > 0.3


def test_tilt_adds_leaning_surfaces_to_the_same_rooms(tmp_path):
    """tilt 0 is the scene of before (no tilted box); tilt > 0 keeps its rooms and furniture (the
    cylinders, drawn from the main stream, are the same) and adds boxes off the room's axes, more
    at tilt 1; SOURCE.md's command reproduces it; bad values are refused by name."""
    from fuser_train.scene import generate_scene
    def scene(tilt, seed=13):
        return generate_scene(np.random.default_rng(seed), tilt=tilt, tilt_rng=np.random.default_rng([seed, 1]))
    flat, half, full = scene(0.0), scene(0.5), scene(1.0)
    assert flat.box_tilt is None and np.array_equal(flat.cyl, full.cyl) and np.array_equal(flat.cyl, half.cyl)
    def tilted(s):
        return int((np.abs(s.box_tilt - np.eye(3)).reshape(-1, 9).max(1) > 1e-9).sum())
    assert 10 < tilted(half) < tilted(full), (tilted(half), tilted(full))
    assert len(full.box_center) >= len(flat.box_center)
    for bad in (-0.1, 1.5, True, "1"):
        with pytest.raises(ValueError, match="tilt must be"):
            generate_sequence(1, 2, tilt=bad)
    env = dict(os.environ, PYTHONPATH=os.path.join(REPO, "training"))
    res = subprocess.run([sys.executable, "-m", "fuser_train.synth", "--seed", "1", "--tilt", "2"],
                         env=env, capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "tilt must be" in res.stderr and "Traceback" not in res.stderr
    out = tmp_path / "tilted"
    res = subprocess.run([sys.executable, "-m", "fuser_train.synth", "--seed", "8", "--scans", "2", "--max-points", "800",
                          "--tilt", "0.7", "--out", str(out)], env=env, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert "--tilt 0.7" in (out / "SOURCE.md").read_text()
    ref = generate_sequence(8, 2, max_points=800, tilt=0.7)
    assert all(np.array_equal(a, b) for a, b in zip(load_folder(out).clouds, ref.clouds))
    assert not all(np.array_equal(a, b) for a, b in zip(ref.clouds, generate_sequence(8, 2, max_points=800).clouds))
