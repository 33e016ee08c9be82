"""Trainer: loss falls on a fixed small set; checkpoints resume; logs are written (with the identity baseline)."""
import json

import numpy as np
import torch

from fuser_train.train import build_parser, train

from _tiny_scenes import tiny_sequence


def _gen(seed, n):
    return tiny_sequence(seed, n, points_per_scan=500, max_range=2.5)


def _args(run, *extra):
    return build_parser().parse_args(["--config", "tiny", "--run", str(run), "--threads", "1", "--workers", "0",
                                      "--batch", "1", "--min-scans", "2", "--max-scans", "2", "--pool", "2", "--pool-refresh", "0",
                                      "--val-seeds", "0", "--data-dir", "", "--log-every", "1",
                                      "--lr", "2e-3", "--warmup", "20", *extra])


def test_loss_decreases_on_fixed_set(tmp_path):
    torch.manual_seed(0)
    # ~15 s on an idle 2-core machine; the time budget only guards a heavily loaded one.
    res = train(_args(tmp_path, "--steps", "150", "--minutes", "1.5", "--no-aug", "--ls-init", "1.0"),
                generator=_gen, log=lambda *_: None)
    recs = [json.loads(l) for l in open(tmp_path / "log.jsonl")]
    losses = np.array([r["pose_loss"] for r in recs if "pose_loss" in r])
    assert res["step"] >= 60, f"only {res['step']} steps in the time budget"
    first, last = losses[:20].mean(), losses[-20:].mean()
    assert last < 0.3 * first, f"pose loss {first:.3f} -> {last:.3f}"


def test_checkpoint_resume(tmp_path):
    train(_args(tmp_path, "--steps", "3", "--val-every", "2", "--val-seeds", "1", "--val-scans", "2", "--snapshots"),
          generator=_gen, log=lambda *_: None)
    # --snapshots: the weights at each validation, loadable by the exporter (same tensors, F16).
    from fuser_train.export import load_model
    snaps = sorted((tmp_path / "snapshots").glob("*.safetensors"))
    assert [p.name for p in snaps] == ["step_000002.safetensors"]
    assert load_model(str(snaps[0]))[0].cfg.to_dict() == torch.load(tmp_path / "ckpt.pt", weights_only=False)["config"]
    ck = torch.load(tmp_path / "ckpt.pt", weights_only=False)
    assert ck["step"] == 3 and "optimizer" in ck and "rng" in ck
    res = train(_args(tmp_path, "--steps", "5", "--resume"), generator=_gen, log=lambda *_: None)
    assert res["step"] == 5
    recs = [json.loads(l) for l in open(tmp_path / "log.jsonl")]
    assert any("val" in r and "RR" in r["val"]["synthetic"] for r in recs)
    # Validation logs the identity-pose baseline beside the model's RR.
    val = [r["val"]["synthetic"] for r in recs if "val" in r][0]
    assert 0.0 <= val["identity_RR"] <= 100.0 and np.isfinite(val["identity_RE_median"])
    assert np.isfinite(val["identity_TE_median"])
    from fuser_train.validate import format_validation
    line = format_validation(2, {"synthetic": val})
    assert f"TE {100 * val['TE_median']:.1f} cm (identity {100 * val['identity_TE_median']:.1f})" in line
    assert [r["step"] for r in recs if "loss" in r][-2:] == [4, 5]


def test_init_weights_starts_from_a_snapshot(tmp_path):
    from fuser_train.export import load_model
    a, b = tmp_path / "a", tmp_path / "b"
    train(_args(a, "--steps", "2", "--val-every", "2", "--val-seeds", "1", "--val-scans", "2", "--snapshots"),
          generator=_gen, log=lambda *_: None)
    snap = a / "snapshots" / "step_000002.safetensors"
    res = train(_args(b, "--steps", "0", "--init-weights", str(snap)), generator=_gen, log=lambda *_: None)
    assert res["step"] == 0  # a fresh schedule
    ck = torch.load(b / "ckpt.pt", weights_only=False)
    want = load_model(str(snap))[0].state_dict()
    assert ck["model"].keys() == want.keys()
    for k, v in want.items():
        assert torch.equal(ck["model"][k], v), k
    for bad in (["--resume"], ["--init-from-pi3", str(snap)]):
        try:
            train(_args(b, "--steps", "0", "--init-weights", str(snap), *bad), generator=_gen, log=lambda *_: None)
            raise AssertionError(f"--init-weights with {bad} was accepted")
        except ValueError as e:
            assert "--init-weights cannot be combined" in str(e)


def test_data_workers_generate_different_sequences(monkeypatch):
    from types import SimpleNamespace
    from fuser_train.pipeline import BatchStream, SequenceSource
    seeds = {}
    for wid in (0, 1):
        used = []
        source = SequenceSource(lambda seed, n: used.append(seed) or _gen(seed, n), 2, pool_size=4, seed=3, refresh=1)
        monkeypatch.setattr(torch.utils.data, "get_worker_info", lambda: SimpleNamespace(id=wid))
        next(iter(BatchStream(source, 1, 0.05, 2, None, seed=1)))
        seeds[wid] = used
    assert seeds[0] and seeds[1] and not set(seeds[0]) & set(seeds[1]), seeds


def test_validator_identity_baseline_matches_the_metrics():
    from fuser_train.config import ModelConfig
    from fuser_train.metrics import pooled_metrics
    from fuser_train.validate import Validator
    v = Validator(_gen, ModelConfig.tiny(), num_seeds=3, num_scans=3, data_dir=None, seed=5)
    seqs = [_gen(5 + k, 3) for k in range(3)]
    want = pooled_metrics([(np.repeat(np.eye(4)[None], len(s.poses), 0), s.poses) for s in seqs])
    assert v.identity["synthetic"]["RR"] == want["RR"]
    assert v.identity["synthetic"]["RE_median"] == want["RE_median"]


def test_absurd_loss_weights_are_refused(tmp_path):
    for flag, value in (("--trans-weight", "-1"), ("--match-weight", "nan"), ("--world-weight", "inf")):
        try:
            train(_args(tmp_path, "--steps", "0", flag, value), generator=_gen, log=lambda *_: None)
            raise AssertionError(f"{flag} {value} was accepted")
        except ValueError as e:
            assert flag in str(e) and "finite and >= 0" in str(e), str(e)


def test_sigterm_writes_a_checkpoint_and_stops(tmp_path):
    import os
    import signal
    calls = []

    def gen_then_terminate(seed, n):
        calls.append(seed)
        if len(calls) == 3:  # a session ending mid-run
            os.kill(os.getpid(), signal.SIGTERM)
        return _gen(seed, n)

    before = signal.getsignal(signal.SIGTERM)
    res = train(_args(tmp_path, "--steps", "1000", "--pool", "0"), generator=gen_then_terminate, log=lambda *_: None)
    assert 1 <= res["step"] < 10
    ck = torch.load(tmp_path / "ckpt.pt", map_location="cpu", weights_only=False)
    assert ck["step"] == res["step"]
    assert signal.getsignal(signal.SIGTERM) is before  # the trainer's handler is gone afterwards


def test_worker_decay_option(tmp_path):
    try:
        train(_args(tmp_path / "a", "--steps", "0", "--worker-decay-ms", "-2"), generator=_gen, log=lambda *_: None)
        raise AssertionError("--worker-decay-ms -2 was accepted")
    except ValueError as e:
        assert "--worker-decay-ms" in str(e), str(e)
    for opt in ("--purge-minutes", "--worker-purge-minutes"):
        try:
            train(_args(tmp_path / "a", "--steps", "0", opt, "-1"), generator=_gen, log=lambda *_: None)
            raise AssertionError(f"{opt} -1 was accepted")
        except ValueError as e:
            assert opt in str(e), str(e)
    # A data worker started with a decay (a no-op without jemalloc) still feeds the trainer.
    res = train(_args(tmp_path / "b", "--steps", "2", "--workers", "1", "--worker-decay-ms", "1000"),
                generator=_gen, log=lambda *_: None)
    assert res["step"] == 2
