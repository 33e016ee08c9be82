"""pi3 -> FUSER aggregator transfer, tested with a small file in pi3's key layout."""
import numpy as np
import pytest
import torch

from fuser_train.config import ModelConfig
from fuser_train.model import Fuser
from fuser_train.pi3_transfer import BLOCK_KEYS, init_from_pi3_file
from fuser_train.safetensors_io import save_file


def _pi3_like(cfg, blocks, rng):
    d, hd = cfg.dim, cfg.head_dim
    shapes = {"norm1.weight": [d], "norm1.bias": [d], "attn.qkv.weight": [3 * d, d], "attn.qkv.bias": [3 * d],
              "attn.q_norm.weight": [hd], "attn.q_norm.bias": [hd], "attn.k_norm.weight": [hd],
              "attn.k_norm.bias": [hd], "attn.proj.weight": [d, d], "attn.proj.bias": [d], "ls1.gamma": [d],
              "norm2.weight": [d], "norm2.bias": [d], "mlp.fc1.weight": [4 * d, d], "mlp.fc1.bias": [4 * d],
              "mlp.fc2.weight": [d, 4 * d], "mlp.fc2.bias": [d], "ls2.gamma": [d]}
    assert set(shapes) == set(BLOCK_KEYS)
    t = {f"decoder.{i}.{k}": rng.normal(size=s).astype(np.float32) for i in range(blocks) for k, s in shapes.items()}
    t["register_token"] = rng.normal(size=(1, 1, cfg.registers, d)).astype(np.float32)
    # Keys pi3 has and we do not use.
    t["encoder.patch_embed.proj.weight"] = rng.normal(size=(d, 3, 2, 2)).astype(np.float32)
    t["camera_decoder.0.norm1.weight"] = rng.normal(size=[d]).astype(np.float32)
    return t


def test_pi3_mapping_copies_aggregator(tmp_path):
    cfg = ModelConfig.tiny()
    rng = np.random.default_rng(0)
    t = _pi3_like(cfg, cfg.blocks + 2, rng)  # pi3 has more blocks than we keep
    p = str(tmp_path / "pi3.safetensors")
    save_file(t, p)
    m = Fuser(cfg)
    before = m.pose_head.fc_t.weight.detach().clone()
    done = init_from_pi3_file(m, p)
    assert len(done) == cfg.blocks * len(BLOCK_KEYS) + 1
    sd = m.state_dict()
    for i in range(cfg.blocks):
        for k in BLOCK_KEYS:
            np.testing.assert_array_equal(sd[f"decoder.{i}.{k}"].numpy(), t[f"decoder.{i}.{k}"])
    np.testing.assert_array_equal(sd["register_token"].numpy(), t["register_token"])
    assert torch.equal(m.pose_head.fc_t.weight, before)


def test_pi3_mapping_errors(tmp_path):
    cfg = ModelConfig.tiny()
    rng = np.random.default_rng(1)
    t = _pi3_like(cfg, cfg.blocks, rng)
    p = str(tmp_path / "pi3.safetensors")
    save_file({k: v for k, v in t.items() if k != "decoder.1.ls2.gamma"}, p)
    with pytest.raises(ValueError, match="decoder.1.ls2.gamma"):
        init_from_pi3_file(Fuser(cfg), p)
    t["decoder.0.attn.qkv.weight"] = np.zeros((3, 3), np.float32)
    save_file(t, p)
    with pytest.raises(ValueError, match="decoder.0.attn.qkv.weight"):
        init_from_pi3_file(Fuser(cfg), p)
