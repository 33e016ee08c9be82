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
    assert [r["step"] for r in recs if "loss" in r][-2:] == [4, 5]


def test_validator_identity_baseline_matches_the_metrics():
    from fuser_train.config import ModelConfig
    from fuser_train.metrics import pooled_metrics
    from fuser_train.validate import Validator
    v = Validator(_gen, ModelConfig.tiny(), num_seeds=3, num_scans=3, data_dir=None, seed=5)
    seqs = [_gen(5 + k, 3) for k in range(3)]
    want = pooled_metrics([(np.repeat(np.eye(4)[None], len(s.poses), 0), s.poses) for s in seqs])
    assert v.identity["synthetic"]["RR"] == want["RR"]
    assert v.identity["synthetic"]["RE_median"] == want["RE_median"]
