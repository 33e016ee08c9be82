"""bfloat16 matrix products for CPU training (precision.py): off by default, close to float32 when on."""
import json

import numpy as np
import torch

from fuser_train.batch import batch_from_clouds
from fuser_train.config import ModelConfig
from fuser_train.losses import total_loss
from fuser_train.model import Fuser
from fuser_train.precision import bf16_enabled, bf16_products
from fuser_train.train import build_parser, train

from _tiny_scenes import tiny_sequence


def _model_and_batch():
    torch.manual_seed(0)
    model = Fuser(ModelConfig.tiny(), ls_init=1.0).train()
    seq = tiny_sequence(3, 3, 900)
    return model, batch_from_clouds([seq.clouds], model.cfg.voxel, model.cfg.levels)


def _grads(model, batch):
    model.zero_grad(set_to_none=True)
    out = model(batch)
    (out["t"].square().sum() + out["m9"].square().sum()).backward()
    return out, torch.cat([p.grad.reshape(-1) for p in model.parameters() if p.grad is not None])


def test_bf16_products_are_close_to_float32_and_not_equal():
    model, batch = _model_and_batch()
    out32, g32 = _grads(model, batch)
    assert not bf16_enabled()
    with bf16_products():
        assert bf16_enabled()
        out16, g16 = _grads(model, batch)
    assert not bf16_enabled()
    for key in ("t", "m9"):
        a, b = out32[key].detach(), out16[key].detach()
        assert a.dtype == b.dtype == torch.float32
        diff = (a - b).abs().max().item()
        assert 0.0 < diff < 0.05 * max(a.abs().max().item(), 1.0), (key, diff)  # on, and close
    assert torch.isfinite(g16).all()
    cos = torch.nn.functional.cosine_similarity(g32, g16, dim=0).item()
    assert cos > 0.99, cos
    # Off again: bit-identical to the first float32 pass.
    out_again, _ = _grads(model, batch)
    assert torch.equal(out_again["t"], out32["t"])


def test_train_with_bf16_runs_and_restores_float32(tmp_path):
    def gen(seed, n):
        return tiny_sequence(seed, n, points_per_scan=500, max_range=2.5)
    args = build_parser().parse_args(["--config", "tiny", "--run", str(tmp_path), "--threads", "1", "--workers", "0",
                                      "--batch", "1", "--min-scans", "2", "--max-scans", "2", "--pool", "2",
                                      "--pool-refresh", "0", "--val-seeds", "0", "--data-dir", "", "--log-every", "1",
                                      "--steps", "4", "--bf16", "--no-aug"])
    res = train(args, generator=gen, log=lambda *_: None)
    assert res["step"] == 4 and np.isfinite(res["last"]["loss"])
    assert not bf16_enabled()
    recs = [json.loads(l) for l in open(tmp_path / "log.jsonl")]
    assert all(np.isfinite(r["loss"]) for r in recs if "loss" in r)
