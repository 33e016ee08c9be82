"""FUSER PyTorch model: config, voxelisation, sparse conv, rotation_from_9d, equivariance."""
import json

import numpy as np
import pytest
import torch

from fuser_train.batch import batch_from_clouds, make_batch, voxelize_scans
from fuser_train.config import ModelConfig
from fuser_train.model import Fuser, group_attention, make_layout, positional_encoding
from fuser_train.se3 import rotation_from_9d, rotation_from_9d_np, se3_exp, se3_log
from fuser_train.sparse import KERNEL_OFFSETS, SparseConv, build_encoder_maps, voxelize

from _tiny_scenes import tiny_sequence


def test_config_json_round_trip_and_errors():
    for name in ("tiny", "small", "large"):
        c = ModelConfig.preset(name)
        assert ModelConfig.from_json(c.to_json()) == c
    d = json.loads(ModelConfig.tiny().to_json())
    assert list(d) == ["name", "voxel", "in_channels", "enc_channels", "dim", "heads", "blocks", "registers",
                       "mlp_ratio", "pe_min_wavelength", "pe_max_wavelength", "head_blocks", "head_res_blocks",
                       "world_head", "bn_eps", "ln_eps", "qk_ln_eps"]
    with pytest.raises(ValueError, match="unknown"):
        ModelConfig.from_dict({**d, "extra": 1})
    with pytest.raises(ValueError, match="missing"):
        ModelConfig.from_dict({k: v for k, v in d.items() if k != "dim"})
    with pytest.raises(ValueError, match="divisible"):
        ModelConfig.from_dict({**d, "heads": 3})
    with pytest.raises(ValueError):
        ModelConfig.preset("huge")


def test_voxelize_floor_order_mean():
    p = np.array([[-0.01, 0.0, 0.0], [-0.04, 0.02, 0.01], [0.06, -0.07, 0.0], [np.nan, 0, 0]], np.float32)
    c, f = voxelize(p, 0.05)
    assert c.dtype == np.int32 and f.dtype == np.float32
    np.testing.assert_array_equal(c, [[-1, 0, 0], [1, -2, 0]])
    np.testing.assert_allclose(f[0], [1, -0.025, 0.01, 0.005], atol=1e-7)
    with pytest.raises(ValueError):
        voxelize(np.zeros((3, 2)), 0.05)


@pytest.mark.parametrize("mode", ["gather", "offsets"])
def test_kernel_maps_match_brute_force_and_sparse_conv(mode, monkeypatch):
    import fuser_train.sparse as sp
    monkeypatch.setattr(sp, "conv_mode", mode)
    rng = np.random.default_rng(1)
    c, f = voxelize(rng.uniform(-0.6, 0.6, (400, 3)).astype(np.float32), 0.1)
    coords = torch.from_numpy(np.hstack([np.zeros((len(c), 1), np.int64), c.astype(np.int64)]))
    maps = build_encoder_maps(coords, 2)
    conv = SparseConv(4, 5)
    x = torch.from_numpy(f)
    for level, (kmap, cin, cout, s) in enumerate([(maps.same[0], maps.coords[0], maps.coords[0], 1),
                                                  (maps.down[0], maps.coords[0], maps.coords[1], 1)]):
        got = conv(x, kmap).detach().numpy()
        index = {tuple(r): i for i, r in enumerate(cin.tolist())}
        ref = np.zeros_like(got)
        for o, oc in enumerate(cout.tolist()):
            for k, d in enumerate(KERNEL_OFFSETS):
                i = index.get((oc[0], oc[1] + d[0] * s, oc[2] + d[1] * s, oc[3] + d[2] * s))
                if i is not None:
                    ref[o] += f[i] @ conv.weight[k].detach().numpy()
        np.testing.assert_allclose(got, ref, rtol=1e-5, atol=1e-5)
    # Down-sampled coordinates are floor(c / 2) * 2, sorted and unique.
    exp = np.unique(np.floor_divide(maps.coords[0].numpy()[:, 1:], 2) * 2, axis=0)
    np.testing.assert_array_equal(maps.coords[1].numpy()[:, 1:], exp)


def test_rotation_from_9d_forward_and_gradient():
    rng = np.random.default_rng(2)
    m = torch.tensor(rng.normal(size=(5, 9)), dtype=torch.float64, requires_grad=True)
    R = rotation_from_9d(m)
    for k in range(5):
        np.testing.assert_allclose(R[k].detach().numpy(), rotation_from_9d_np(m[k].detach().numpy()), atol=1e-12)
        assert abs(np.linalg.det(R[k].detach().numpy()) - 1) < 1e-10
    assert torch.autograd.gradcheck(rotation_from_9d, (m,), eps=1e-6, atol=1e-5)
    # Exact rotations: all singular values 1 after row normalisation; the gradient must be finite.
    eye = torch.eye(3, dtype=torch.float64).reshape(1, 9).repeat(2, 1)
    eye[1] = torch.from_numpy(se3_exp(np.array([0.3, -1.0, 2.0, 0, 0, 0]))[:3, :3].reshape(9))
    eye.requires_grad_(True)
    G = torch.tensor(rng.normal(size=(2, 3, 3)))
    (rotation_from_9d(eye) * G).sum().backward()
    assert torch.isfinite(eye.grad).all() and eye.grad.abs().sum() > 0
    assert torch.autograd.gradcheck(rotation_from_9d, (eye.detach().requires_grad_(True),), eps=1e-6, atol=1e-5)


def test_se3_exp_log_round_trip():
    rng = np.random.default_rng(3)
    for _ in range(50):
        xi = rng.normal(size=6)
        xi[:3] *= min(1.0, 3.0 / np.linalg.norm(xi[:3]))
        np.testing.assert_allclose(se3_exp(se3_log(se3_exp(xi))), se3_exp(xi), atol=1e-9)


def test_positional_encoding_layout():
    cfg = ModelConfig.tiny()  # d = 32 -> F = 5, 30 values + 2 zeros
    pos = torch.tensor([[0.25, 1.0, -3.0]])
    pe = positional_encoding(pos, cfg)[0].numpy()
    lam = 0.5 * (100.0 ** (np.arange(5) / 4))
    np.testing.assert_allclose(pe[10:15], np.sin(2 * np.pi * 1.0 / lam), atol=1e-6)
    np.testing.assert_allclose(pe[15:20], np.cos(2 * np.pi * 1.0 / lam), atol=1e-6)
    assert np.all(pe[30:] == 0)


@pytest.fixture(scope="module")
def tiny_model():
    torch.manual_seed(0)
    m = Fuser(ModelConfig.tiny(), ls_init=1.0)
    # Give BatchNorm non-trivial running statistics, then evaluate.
    with torch.no_grad():
        for mod in m.modules():
            if isinstance(mod, torch.nn.BatchNorm1d):
                mod.running_mean.uniform_(-0.1, 0.1)
                mod.running_var.uniform_(0.5, 2.0)
    return m.eval()


@pytest.mark.parametrize("mode", ["groups", "padded"])
def test_group_attention_is_softmax_attention_within_each_group(mode, monkeypatch):
    import fuser_train.model as model_module
    monkeypatch.setattr(model_module, "attention_mode", mode)
    torch.manual_seed(0)
    group = torch.tensor([0] * 5 + [1] * 2 + [2] * 9)
    layout = make_layout(group, 3)
    q, k, v = (torch.randn(16, 4, 8, dtype=torch.float64, requires_grad=True) for _ in range(3))
    out = group_attention(q, k, v, layout)
    ref = []
    for g in range(3):
        m = group == g
        a = torch.softmax(torch.einsum("ihd,jhd->hij", q[m], k[m]) / 8 ** 0.5, dim=-1)
        ref.append(torch.einsum("hij,jhd->ihd", a, v[m]).reshape(int(m.sum()), 32))
    ref = torch.cat(ref)
    assert torch.allclose(out, ref, atol=1e-12)
    w = torch.randn_like(ref)
    grads = torch.autograd.grad((out * w).sum(), (q, k, v))
    ref_grads = torch.autograd.grad((ref * w).sum(), (q, k, v))
    for a, b in zip(grads, ref_grads):
        assert torch.allclose(a, b, atol=1e-12)
    with pytest.raises(ValueError, match="consecutive"):
        make_layout(torch.tensor([0, 1, 0]), 2)


def test_scan_permutation_permutes_poses(tiny_model):
    seq = tiny_sequence(5, 4, 800)
    cfg = tiny_model.cfg
    perm = [2, 0, 3, 1]
    with torch.no_grad():
        a = tiny_model(batch_from_clouds([seq.clouds], cfg.voxel, cfg.levels))
        b = tiny_model(batch_from_clouds([[seq.clouds[k] for k in perm]], cfg.voxel, cfg.levels))
    np.testing.assert_allclose(b["rot"].numpy(), a["rot"].numpy()[perm], atol=1e-5)
    np.testing.assert_allclose(b["t"].numpy(), a["t"].numpy()[perm], atol=1e-5)
    # The poses depend on the other scans (cross-scan attention works).
    with torch.no_grad():
        c = tiny_model(batch_from_clouds([seq.clouds[:2]], cfg.voxel, cfg.levels))
    assert np.abs(c["t"].numpy() - a["t"].numpy()[:2]).max() > 1e-6


def test_batched_sequences_equal_single_runs(tiny_model):
    cfg = tiny_model.cfg
    s1, s2 = tiny_sequence(6, 2, 600), tiny_sequence(7, 3, 900)
    with torch.no_grad():
        both = tiny_model(batch_from_clouds([s1.clouds, s2.clouds], cfg.voxel, cfg.levels))
        one = tiny_model(batch_from_clouds([s1.clouds], cfg.voxel, cfg.levels))
        two = tiny_model(batch_from_clouds([s2.clouds], cfg.voxel, cfg.levels))
    np.testing.assert_allclose(both["t"].numpy(), np.vstack([one["t"].numpy(), two["t"].numpy()]), atol=1e-5)
    np.testing.assert_allclose(both["world"].numpy(), np.vstack([one["world"].numpy(), two["world"].numpy()]),
                               atol=1e-4)


def test_trace_names_and_shapes(tiny_model):
    cfg = tiny_model.cfg
    seq = tiny_sequence(8, 2, 700)
    with torch.no_grad():
        out = tiny_model(batch_from_clouds([seq.clouds], cfg.voxel, cfg.levels), want_trace=True)
    tr = out["trace"]
    P = int(out["sp_count"][1])
    assert tr["scan1.superpoint_coords"].dtype == torch.int32
    assert tuple(tr["scan1.tokens"].shape) == (cfg.registers + P, cfg.dim)
    assert tuple(tr["scan1.world"].shape) == (P, 4)
    assert tuple(tr["scan0.encoder.level2"].shape)[1] == cfg.enc_channels[3]
    assert torch.all(tr["scan0.pe"][: cfg.registers] == 0)
    assert tuple(tr["poses"].shape) == (2, 4, 4) and tuple(tr["world_poses"].shape) == (2, 4, 4)
    assert {f"scan0.decoder{k}" for k in range(cfg.blocks)} <= set(tr)
    assert (tr["scan0.superpoint_coords"] % cfg.final_stride == 0).all()
