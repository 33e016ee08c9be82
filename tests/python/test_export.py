"""safetensors I/O and checkpoint -> model-file export round trip."""
import dataclasses
import json
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from fuser_train.batch import batch_from_clouds
from fuser_train.config import ModelConfig
from fuser_train.export import load_model, save_model
from fuser_train.model import Fuser
from fuser_train.safetensors_io import load_file, save_file

from _tiny_scenes import tiny_sequence

REPO = Path(__file__).resolve().parents[2]


def test_safetensors_round_trip_and_validation(tmp_path):
    t = {"a": np.arange(6, dtype=np.float32).reshape(2, 3), "b": np.array([1.5, -2], np.float16),
         "c": np.array([[1, -2, 3]], np.int32), "s": np.array(3.0, np.float32)}
    p = str(tmp_path / "x.safetensors")
    save_file(t, p, {"k": "v"})
    back, meta = load_file(p)
    assert meta == {"k": "v"}
    for k in t:
        assert back[k].dtype == t[k].dtype and back[k].shape == t[k].shape
        np.testing.assert_array_equal(back[k], t[k])
    raw = open(p, "rb").read()
    (n,) = struct.unpack("<Q", raw[:8])
    assert n % 8 == 0 and json.loads(raw[8:8 + n])["a"]["dtype"] == "F32"
    open(p, "wb").write(raw[:-4])  # truncated data section
    with pytest.raises(ValueError, match="data offsets"):
        load_file(p)
    with pytest.raises(ValueError, match="dtype"):
        save_file({"x": np.zeros(2, np.float64)}, p)


def _trained_like_model():
    torch.manual_seed(3)
    m = Fuser(ModelConfig.tiny(), ls_init=0.5)
    with torch.no_grad():
        for mod in m.modules():
            if isinstance(mod, torch.nn.BatchNorm1d):
                mod.running_mean.normal_(0, 0.1)
                mod.running_var.uniform_(0.5, 1.5)
                mod.num_batches_tracked.fill_(7)
    return m.eval()


def test_export_reload_gives_identical_outputs(tmp_path):
    m = _trained_like_model()
    p = str(tmp_path / "w.safetensors")
    save_model(m, p, role="surrogate")
    tensors, meta = load_file(p)
    assert not any(k.endswith("num_batches_tracked") for k in tensors)
    assert "encoder.levels.0.down.conv.weight" in tensors and tensors["encoder.levels.0.down.conv.weight"].shape == (27, 8, 16)
    assert tensors["register_token"].shape == (1, 1, 5, 32) and "pose_head.fc_rot.bias" in tensors
    assert "decoder.1.attn.q_norm.weight" in tensors and "world_head.fc3.weight" in tensors
    assert meta["fuser_role"] == "surrogate" and ModelConfig.from_json(meta["fuser_config"]) == m.cfg
    m2, role = load_model(p)
    assert role == "surrogate"
    seq = tiny_sequence(1, 3, 700)
    b = batch_from_clouds([seq.clouds], m.cfg.voxel, m.cfg.levels)
    with torch.no_grad():
        a, c = m(b), m2(b)
    assert torch.equal(a["t"], c["t"]) and torch.equal(a["world"], c["world"])
    # F16 export: close, not identical.
    save_model(m, p, f16=True)
    assert load_file(p)[0]["token_proj.weight"].dtype == np.float16
    with torch.no_grad():
        h = load_model(p)[0](b)
    assert (h["t"] - a["t"]).abs().max() < 5e-2
    # A wrong shape is named.
    bad = dict(tensors)
    bad["token_proj.weight"] = np.zeros((3, 3), np.float32)
    save_file(bad, p, meta)
    with pytest.raises(ValueError, match="token_proj.weight"):
        load_model(p)


def test_export_cli_from_checkpoint(tmp_path):
    m = _trained_like_model()
    ck = tmp_path / "ckpt.pt"
    torch.save({"model": m.state_dict(), "config": m.cfg.to_dict()}, ck)
    out = tmp_path / "w.safetensors"
    r = subprocess.run([sys.executable, "-m", "fuser_train.export", "--ckpt", str(ck), "--out", str(out), "--f16",
                        "--role", "prior"], cwd=REPO, env={"PYTHONPATH": str(REPO / "training")},
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    tensors, meta = load_file(str(out))
    assert meta["fuser_role"] == "prior" and all(v.dtype == np.float16 for v in tensors.values())


def test_average_of_model_files_is_the_mean_of_their_weights(tmp_path):
    from fuser_train.average import average_models
    a = _trained_like_model()
    b = _trained_like_model()
    with torch.no_grad():
        for p in b.parameters():
            p.add_(1.0)
    pa, pb = str(tmp_path / "a.safetensors"), str(tmp_path / "b.safetensors")
    save_model(a, pa, role="surrogate")
    save_model(b, pb, role="surrogate")
    mean, role = average_models([pa, pb])
    assert role == "surrogate"
    got, sa, sb = mean.state_dict(), a.state_dict(), b.state_dict()
    for k in sa:
        if not k.endswith("num_batches_tracked"):
            torch.testing.assert_close(got[k], (sa[k] + sb[k]) / 2, rtol=0, atol=1e-6)
    out = tmp_path / "mean.safetensors"
    r = subprocess.run([sys.executable, "-m", "fuser_train.average", "--out", str(out), "--f16", pa, pb], cwd=REPO,
                       env={"PYTHONPATH": str(REPO / "training")}, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    tensors, meta = load_file(str(out))
    assert meta["fuser_role"] == "surrogate" and tensors["token_proj.weight"].dtype == np.float16
    # Files of another role or config are refused, by name.
    save_model(a, pb, role="prior")
    with pytest.raises(ValueError, match="role"):
        average_models([pa, pb])
    save_model(Fuser(dataclasses.replace(ModelConfig.tiny(), voxel=0.1)), pb, role="surrogate")
    with pytest.raises(ValueError, match="config"):
        average_models([pa, pb])
    with pytest.raises(ValueError, match="at least two"):
        average_models([pa])
