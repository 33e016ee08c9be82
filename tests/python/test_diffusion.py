"""FUSER-DF in Python (training/fuser_train/diffusion.py): schedule, reverse chain with oracle
denoisers, forward process, agreement with the C++ schedule (tools/fuser_schedule)."""
import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from fuser_train import diffusion as df
from fuser_train.se3 import se3_exp, se3_inv, se3_log, so3_exp, weighted_kabsch

ROOT = Path(__file__).resolve().parents[2]


def random_pose(rng, max_angle, max_trans):
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    d = rng.normal(size=3)
    d /= np.linalg.norm(d)
    T = np.eye(4)
    T[:3, :3] = so3_exp(axis * rng.uniform(0, max_angle))
    T[:3, 3] = d * rng.uniform(0, max_trans)
    return T


def make_scene(seed, n=5, max_angle_deg=20.0, max_trans=0.5, points=120):
    rng = np.random.default_rng(seed)
    scans = [(rng.uniform(-1, 1, (points, 3)) * [1.0, 2.0, 0.5]).astype(np.float32) for _ in range(n)]
    gt = np.stack([random_pose(rng, np.pi, 3.0) for _ in range(n)])
    gauge = random_pose(rng, np.pi, 10.0)
    prior = np.stack([gauge @ random_pose(rng, np.deg2rad(max_angle_deg), max_trans) @ T for T in gt])
    return scans, gt, prior


class Oracle:
    """Recovers T_t from the moved scans by Kabsch and returns T0 T_t^-1 (GT in its own gauge),
    optionally damped (only part of the way) or disturbed by a fresh random pose per scan."""

    def __init__(self, scans, gt, damping=1.0, noise_rng=None, noise=(0.0, 0.0)):
        self.scans, self.gt, self.damping = scans, gt, damping
        self.noise_rng, self.noise = noise_rng, noise
        self.calls = 0

    def __call__(self, moved, t):
        self.calls += 1
        out = []
        for scan, m, T0 in zip(self.scans, moved, self.gt):
            f = T0 @ se3_inv(weighted_kabsch(scan, m))
            if self.damping != 1.0:
                f = se3_exp(self.damping * se3_log(f))
            if self.noise_rng is not None:
                f = random_pose(self.noise_rng, *self.noise) @ f
            out.append(f)
        return np.stack(out)


def rel_errors(est, gt):
    re, te = [], []
    for i in range(len(gt)):
        for j in range(i + 1, len(gt)):
            a = se3_inv(est[i]) @ est[j]
            b = se3_inv(gt[i]) @ gt[j]
            c = np.clip((np.trace(a[:3, :3].T @ b[:3, :3]) - 1) / 2, -1, 1)
            re.append(np.degrees(np.arccos(c)))
            te.append(np.linalg.norm(a[:3, 3] - b[:3, 3]))
    return np.array(re), np.array(te)


# ----------------------------------------------------------------------------- schedule
@pytest.mark.parametrize("T", [1, 2, 3, 10, 50, 200, 1000])
def test_schedule_coefficients(T):
    s = df.cosine_schedule(T)
    assert s.steps == T
    np.testing.assert_allclose(s.l0 + s.l1 + s.l2, 1.0, atol=1e-12)
    paper_l2 = 1 + (np.sqrt(s.abar) - 1) * (np.sqrt(s.alpha) + np.sqrt(s.abar_prev)) / (1 - s.abar)
    assert np.all(np.abs(s.l2 - paper_l2) <= 1e-12 + 1e-16 / (1 - s.abar))
    assert np.all(s.beta > 0) and np.all(s.beta <= 0.999)
    assert s.beta[-1] == 0.999
    assert np.all(np.diff(np.concatenate([[1.0], s.abar])) < 0)
    np.testing.assert_array_equal(s.abar_prev[1:], s.abar[:-1])
    assert s.l0[0] == pytest.approx(1.0, abs=1e-12) and s.l1[0] == 0.0 and s.beta_tilde[0] == 0.0
    assert np.all(s.l0 >= 0) and np.all(s.l1 >= 0) and np.all(s.l2 >= -1e-12)


def test_schedule_end_and_hand_values():
    s = df.cosine_schedule(10)
    assert s.l2[-1] > 0.8
    f = lambda t: np.cos((t / 10 + 0.008) / 1.008 * np.pi / 2) ** 2
    assert s.beta[0] == pytest.approx(1 - f(1) / f(0), abs=1e-15)
    assert s.abar[4] == pytest.approx(f(5) / f(0), abs=1e-12)


def test_schedule_rejects_bad_arguments():
    for bad in (0, -1, 2.5):
        with pytest.raises(ValueError):
            df.cosine_schedule(bad)
    with pytest.raises(ValueError):
        df.cosine_schedule(10, s=0.0)
    with pytest.raises(ValueError):
        df.cosine_schedule(10, max_beta=1.0)
    with pytest.raises(ValueError):
        df.cosine_schedule(10).step(11)


def _fuser_schedule_binary():
    candidates = []
    if os.environ.get("PCL_FUSER_BIN_DIR"):
        candidates.append(Path(os.environ["PCL_FUSER_BIN_DIR"]) / "fuser_schedule")
    candidates.append(ROOT / "build" / "bin" / "fuser_schedule")
    for c in candidates:
        if c.is_file() and os.access(c, os.X_OK):
            return c
    return None


@pytest.mark.parametrize("T", [1, 10, 200])
def test_schedule_matches_cpp(T):
    exe = _fuser_schedule_binary()
    if exe is None:
        pytest.skip("fuser_schedule not built (set PCL_FUSER_BIN_DIR)")
    out = subprocess.run([str(exe), "--steps", str(T)], check=True, capture_output=True, text=True).stdout
    cpp = json.loads(out)
    py = df.cosine_schedule(T)
    assert cpp["steps"] == T
    for key in ("alpha", "abar", "abar_prev", "beta", "l0", "l1", "l2", "beta_tilde"):
        np.testing.assert_allclose(np.array(cpp[key]), getattr(py, key), rtol=0, atol=1e-12, err_msg=key)


def test_cpp_schedule_tool_rejects_bad_steps():
    exe = _fuser_schedule_binary()
    if exe is None:
        pytest.skip("fuser_schedule not built (set PCL_FUSER_BIN_DIR)")
    r = subprocess.run([str(exe), "--steps", "0"], capture_output=True, text=True)
    assert r.returncode == 2 and "steps" in r.stderr


# ----------------------------------------------------------------------------- reverse chain
@pytest.mark.parametrize("seed", [3, 4, 5])
def test_oracle_reaches_ground_truth(seed):
    scans, gt, prior = make_scene(seed)
    assert rel_errors(prior, gt)[0].max() > 5.0
    oracle = Oracle(scans, gt)
    out = df.refine(scans, prior, oracle)
    assert oracle.calls == df.INFER_STEPS == 5  # one denoiser call per reverse step
    re, te = rel_errors(out, gt)
    assert re.max() < 0.01 and te.max() < 1e-4


def test_exact_prior_is_returned_in_its_gauge():
    scans, gt, prior = make_scene(6, max_angle_deg=0.0, max_trans=0.0)
    out = df.refine(scans, prior, Oracle(scans, gt))
    np.testing.assert_allclose(out, prior, atol=1e-5)


@pytest.mark.parametrize("damping", [1.0, 0.5])
def test_gauge_equivariance(damping):
    scans, gt, prior = make_scene(7, n=4)
    rng = np.random.default_rng(70)
    out = df.refine(scans, prior, Oracle(scans, gt, damping))
    for _ in range(3):
        G = random_pose(rng, np.pi, 20.0)
        out_g = df.refine(scans, G @ prior, Oracle(scans, gt, damping))
        np.testing.assert_allclose(out_g, G @ out, atol=1e-6)


@pytest.mark.parametrize("seed", [8, 9, 10])
def test_noisy_oracle_improves_on_prior(seed):
    scans, gt, prior = make_scene(seed, n=6)
    oracle = Oracle(scans, gt, noise_rng=np.random.default_rng(seed * 31), noise=(np.deg2rad(2.0), 0.05))
    out = df.refine(scans, prior, oracle)
    re0, te0 = rel_errors(prior, gt)
    re1, te1 = rel_errors(out, gt)
    assert re1.mean() < re0.mean() and te1.mean() < te0.mean()
    assert re1.max() < 4.0 + 1e-9


def test_noise_is_seeded_and_deterministic():
    scans, gt, prior = make_scene(11, n=4)
    run = lambda noise, seed: df.refine(scans, prior, Oracle(scans, gt, 0.5), noise=noise, seed=seed)
    a, b, c, off = run(True, 42), run(True, 42), run(True, 43), run(False, 42)
    np.testing.assert_array_equal(a, b)
    assert np.abs(a - c).max() > 1e-6
    assert np.abs(a - off).max() > 1e-6
    np.testing.assert_array_equal(off, run(False, 7))


def test_three_step_chain_follows_the_formula():
    scans, gt, prior = make_scene(13, n=3)
    out = df.refine(scans, prior, Oracle(scans, gt, 0.5), steps=3)
    sched = df.cosine_schedule(3)
    P, C = df.canonical_gauge(prior)
    oracle = Oracle(scans, gt, 0.5)

    def denoised(state, t):
        f, _ = df.canonical_gauge(oracle([df.move_cloud(c, T) for c, T in zip(scans, state)], t))
        return f @ state

    state = P.copy()
    for t in (3, 2):
        A = denoised(state, t)
        st = sched.step(t)
        state = np.stack([se3_exp(st["l0"] * se3_log(A[i] @ se3_inv(P[i])) + st["l1"] * se3_log(state[i] @ se3_inv(P[i])))
                          @ P[i] for i in range(len(P))])
    np.testing.assert_allclose(out, C @ denoised(state, 1), atol=1e-9)


def test_refine_rejects_bad_input():
    scans, gt, prior = make_scene(2, n=3)
    oracle = Oracle(scans, gt)
    with pytest.raises(ValueError):
        df.refine(scans, prior, oracle, steps=0)
    with pytest.raises(ValueError):
        df.refine(scans, prior, oracle, gamma=-1.0)
    with pytest.raises(ValueError):
        df.refine(scans, prior[:2], oracle)
    bad = prior.copy()
    bad[1, 0, 0] = np.nan
    with pytest.raises(ValueError):
        df.refine(scans, bad, oracle)
    with pytest.raises(RuntimeError):
        df.refine(scans, prior, lambda m, t: np.stack([np.eye(4)] * 2))
    with pytest.raises(RuntimeError):
        df.refine(scans, prior, lambda m, t: np.full((3, 4, 4), np.nan))


# ----------------------------------------------------------------------------- forward process
def test_chordal_align_and_mean_are_equivariant():
    rng = np.random.default_rng(20)
    A = np.stack([random_pose(rng, np.pi, 3.0) for _ in range(5)])
    G = random_pose(rng, np.pi, 5.0)
    np.testing.assert_allclose(df.chordal_align(A, G @ A), G, atol=1e-12)
    np.testing.assert_allclose(df.chordal_mean(G @ A), G @ df.chordal_mean(A), atol=1e-12)
    canon, M = df.canonical_gauge(A)
    np.testing.assert_allclose(df.chordal_mean(canon), np.eye(4), atol=1e-12)
    np.testing.assert_allclose(M @ canon, A, atol=1e-12)


def test_forward_sample_targets():
    scans, gt, prior = make_scene(21, n=4)
    sched = df.cosine_schedule(df.TRAIN_STEPS)
    rng = np.random.default_rng(0)
    ex = df.forward_sample(scans, prior, gt, rng, sched)
    assert 1 <= ex.t <= 200
    # GT aligned into the canonical prior gauge: its best alignment onto the prior is identity.
    np.testing.assert_allclose(df.chordal_mean(ex.prior), np.eye(4), atol=1e-12)
    np.testing.assert_allclose(df.chordal_align(ex.gt, ex.prior), np.eye(4), atol=1e-9)
    np.testing.assert_allclose(rel_errors(ex.gt, gt)[0], 0, atol=1e-5)  # arccos near 1
    # The residual maps the moved scans onto the GT layout: residual @ state = T0.
    np.testing.assert_allclose(ex.residual @ ex.state, ex.gt, atol=1e-9)
    for scan, m, T in zip(scans, ex.moved, ex.state):
        assert m.dtype == np.float32
        np.testing.assert_allclose(m, scan @ T[:3, :3].T + T[:3, 3], atol=1e-5)


def test_forward_process_interpolates_from_gt_to_prior():
    scans, gt, prior = make_scene(22, n=4)
    sched = df.cosine_schedule(df.TRAIN_STEPS)
    first = df.forward_sample(scans, prior, gt, np.random.default_rng(1), sched, gamma=0.0, t=1)
    last = df.forward_sample(scans, prior, gt, np.random.default_rng(1), sched, gamma=0.0, t=200)
    # Without noise, t = 1 is (almost) the ground truth and t = T (sqrt(abar_T) ~ 2.5e-4) the prior.
    np.testing.assert_allclose(first.state, first.gt, atol=0.02)
    np.testing.assert_allclose(last.state, last.prior, atol=2e-3)
    assert np.abs(first.state - first.prior).max() > 0.05
    # The noise scale follows gamma sqrt(1 - abar_t).
    devs = []
    for k in range(200):
        ex = df.forward_sample(scans, prior, gt, np.random.default_rng(100 + k), sched, t=200)
        devs.append([se3_log(ex.state[i] @ se3_inv(ex.prior[i])) for i in range(4)])
    std = np.std(np.concatenate(devs), axis=0)
    np.testing.assert_allclose(std, 0.1 * np.sqrt(1 - sched.abar[-1]), rtol=0.15)
    # And t is drawn from 1..T when not given.
    ts = {df.forward_sample(scans, prior, gt, np.random.default_rng(k), sched).t for k in range(300)}
    assert min(ts) >= 1 and max(ts) <= 200 and len(ts) > 100


# ----------------------------------------------------------------------------- surrogate training
def room_sequence(seed, n):
    """A small room (floor, four walls, a box) seen by n nearby sensors: data.Sequence."""
    from fuser_train.data import Sequence
    rng = np.random.default_rng(seed)
    k = 300  # small scans keep the tiny training steps fast
    floor = np.c_[rng.uniform(-2, 2, (k, 2)), np.zeros(k)]
    walls = []
    for axis in (0, 1):
        for side in (-2.0, 2.0):
            w = np.c_[rng.uniform(-2, 2, k // 2), rng.uniform(0, 2.5, k // 2)]
            walls.append(np.insert(w, axis, side, axis=1))
    box = np.c_[rng.uniform(0.3, 0.9, (k // 2, 2)), rng.uniform(0, 0.6, k // 2)]
    world = np.concatenate([floor, *walls, box])
    clouds, poses = [], []
    for i in range(n):
        T = random_pose(rng, np.deg2rad(30), 0.5)
        T[:3, 3] += [0.0, 0.0, 1.2]
        keep = np.linalg.norm(world - T[:3, 3], axis=1) < 3.0
        local = (world[keep] - T[:3, 3]) @ T[:3, :3]
        clouds.append(local.astype(np.float32))
        poses.append(T)
    return Sequence(clouds, np.stack(poses))


@pytest.fixture(scope="module")
def tiny_prior(tmp_path_factory):
    import torch
    from fuser_train.config import ModelConfig
    from fuser_train.export import save_model
    from fuser_train.model import Fuser
    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("prior") / "prior.safetensors"
    save_model(Fuser(ModelConfig.tiny()), str(path), role="prior")
    return path


def _surrogate_args(prior, run, steps, *extra):
    from fuser_train.train_surrogate import build_surrogate_parser
    return build_surrogate_parser().parse_args(
        ["--prior", str(prior), "--run", str(run), "--steps", str(steps), "--minutes", "2", "--workers", "0",
         "--batch", "1", "--min-scans", "3", "--max-scans", "3", "--val-every", "0", "--val-seeds", "0",
         "--warmup", "1", "--log-every", "1", "--threads", "2", *extra])


def test_surrogate_sequences_hold_the_residual_targets(tiny_prior):
    from fuser_train.train_surrogate import SurrogateSequences, load_prior
    gen = SurrogateSequences(room_sequence, load_prior(str(tiny_prior)))
    a, b = gen(5, 3), gen(5, 3)
    for ca, cb in zip(a.clouds, b.clouds):
        np.testing.assert_array_equal(ca, cb)
    # Moved scans mapped by the residuals land on the GT layout (up to one common transform).
    raw = room_sequence(5, 3)
    got = np.concatenate(a.world_clouds())
    want = np.concatenate(raw.world_clouds())
    G = weighted_kabsch(want, got)
    np.testing.assert_allclose(want @ G[:3, :3].T + G[:3, 3], got, atol=1e-4)
    # ... and the moved scans are not the raw scans (the state differs from the GT).
    assert max(np.abs(m - r).max() for m, r in zip(a.clouds, raw.clouds)) > 0.05


def test_tiny_surrogate_training_runs_resumes_and_exports(tiny_prior, tmp_path):
    import torch
    from fuser_train.export import load_model
    from fuser_train.safetensors_io import load_file
    from fuser_train.train_surrogate import train_surrogate
    logs = []
    prior_t, _ = load_file(str(tiny_prior))

    # Zero steps: the surrogate is exactly the prior, exported with the surrogate role.
    res0 = train_surrogate(_surrogate_args(tiny_prior, tmp_path / "r0", 0), room_sequence, logs.append)
    t0, meta0 = load_file(res0["out"])
    assert meta0["fuser_role"] == "surrogate" and res0["step"] == 0
    assert set(t0) == set(prior_t)
    for k in prior_t:
        np.testing.assert_array_equal(t0[k], prior_t[k], err_msg=k)

    run = tmp_path / "r1"
    res = train_surrogate(_surrogate_args(tiny_prior, run, 2), room_sequence, logs.append)
    assert res["step"] == 2 and np.isfinite(res["last"]["loss"])
    model, role = load_model(res["out"])
    assert role == "surrogate"
    t1, _ = load_file(res["out"])
    assert max(np.abs(t1[k] - prior_t[k]).max() for k in prior_t) > 0  # it trained
    assert torch.load(run / "ckpt.pt", map_location="cpu")["step"] == 2

    with pytest.raises(ValueError, match="exists"):
        train_surrogate(_surrogate_args(tiny_prior, run, 3), room_sequence, logs.append)
    res2 = train_surrogate(_surrogate_args(tiny_prior, run, 3, "--resume"), room_sequence, logs.append)
    assert res2["step"] == 3


def test_model_denoiser_in_the_chain_is_gauge_equivariant(tiny_prior):
    from fuser_train.export import load_model
    model, _ = load_model(str(tiny_prior))
    seq = room_sequence(3, 3)
    prior = seq.poses @ random_pose(np.random.default_rng(1), 0.2, 0.2)
    out = df.refine(seq.clouds, prior, df.model_denoiser(model), steps=2)
    assert out.shape == (3, 4, 4) and np.isfinite(out).all()
    assert np.abs(out - prior).max() > 1e-6
    G = random_pose(np.random.default_rng(2), np.pi, 5.0)
    np.testing.assert_allclose(df.refine(seq.clouds, G @ prior, df.model_denoiser(model), steps=2), G @ out, atol=1e-5)


def test_surrogate_training_rejects_bad_setups(tiny_prior, tmp_path):
    from fuser_train.export import load_model, save_model
    from fuser_train.train_surrogate import load_prior, train_surrogate
    model, _ = load_model(str(tiny_prior))
    sur = tmp_path / "sur.safetensors"
    save_model(model, str(sur), role="surrogate")
    with pytest.raises(ValueError, match="role"):
        load_prior(str(sur))
    with pytest.raises(ValueError, match="no such file"):
        load_prior(str(tmp_path / "missing.safetensors"))
    with pytest.raises(ValueError, match="pool"):
        train_surrogate(_surrogate_args(tiny_prior, tmp_path / "r", 1, "--pool", "2"), room_sequence)
    with pytest.raises(ValueError, match="resume"):
        train_surrogate(_surrogate_args(tiny_prior, tmp_path / "none", 1, "--resume"), room_sequence)


def test_surrogate_run_continues_from_an_exported_surrogate(tiny_prior, tmp_path):
    """--init-weights: a fresh run starts from a shipped surrogate's weights, not from the prior."""
    import torch
    from fuser_train.config import ModelConfig
    from fuser_train.export import save_model
    from fuser_train.model import Fuser
    from fuser_train.safetensors_io import load_file
    from fuser_train.train_surrogate import train_surrogate
    torch.manual_seed(1)
    start = tmp_path / "start.safetensors"
    save_model(Fuser(ModelConfig.tiny()), str(start), role="surrogate")
    res = train_surrogate(_surrogate_args(tiny_prior, tmp_path / "r", 0, "--init-weights", str(start)),
                          room_sequence)
    got, meta = load_file(res["out"])
    want, _ = load_file(str(start))
    assert meta["fuser_role"] == "surrogate"
    for k in want:
        np.testing.assert_array_equal(got[k], want[k], err_msg=k)

    with pytest.raises(ValueError, match="expected 'surrogate'"):
        train_surrogate(_surrogate_args(tiny_prior, tmp_path / "p", 0, "--init-weights", str(tiny_prior)),
                        room_sequence)
    with pytest.raises(ValueError, match="cannot be combined"):
        train_surrogate(_surrogate_args(tiny_prior, tmp_path / "r", 1, "--resume", "--init-weights", str(start)),
                        room_sequence)
    with pytest.raises(ValueError, match="no such file"):
        train_surrogate(_surrogate_args(tiny_prior, tmp_path / "m", 0, "--init-weights", str(tmp_path / "x")),
                        room_sequence)
