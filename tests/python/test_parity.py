"""C++ engine vs PyTorch model, tensor by tensor, and the whole FUSER-DF chain (skipped when the C++ tools are not built)."""
import subprocess

import numpy as np
import pytest
import torch

from fuser_train.config import ModelConfig
from fuser_train.export import save_model
from fuser_train.model import Fuser
from fuser_train.parity import compare, cpp_trace, find_bin_dir, first_divergence, python_trace
from fuser_train.ply_io import write_ply_xyz

from _tiny_scenes import tiny_sequence

BIN = find_bin_dir()
pytestmark = pytest.mark.skipif(BIN is None or not (BIN / "fuser_random_weights").is_file(),
                                reason="fuser_trace / fuser_random_weights not built")


@pytest.fixture(scope="module")
def plys(tmp_path_factory):
    d = tmp_path_factory.mktemp("parity_scans")
    seq = tiny_sequence(11, 3, 1500)
    paths = []
    for k, c in enumerate(seq.clouds):
        c = c.copy()
        c[::97] = np.nan  # non-finite points must be dropped by both sides
        p = str(d / f"scan_{k:03d}.ply")
        write_ply_xyz(p, c)
        paths.append(p)
    return paths


def _check(model_path, plys):
    diffs = compare(cpp_trace(BIN, model_path, plys), python_trace(model_path, plys))
    bad = [d for d in diffs if not d.ok]
    names = {d.name for d in diffs}
    assert {"poses", "world_poses", "scan2.decoder1", "scan0.encoder.level2", "scan1.pe"} <= names
    assert not bad, f"first divergence {first_divergence(diffs)}; all bad: {[(d.name, d.error, d.note) for d in bad][:8]}"


def test_parity_cpp_random_weights(tmp_path, plys):
    w = str(tmp_path / "w.safetensors")
    subprocess.run([str(BIN / "fuser_random_weights"), "--config", "tiny", "--out", w, "--seed", "3"],
                   check=True, capture_output=True, timeout=120)
    _check(w, plys)


def test_parity_pytorch_exported_weights(tmp_path, plys):
    torch.manual_seed(5)
    m = Fuser(ModelConfig.tiny(), ls_init=0.5)
    with torch.no_grad():
        for mod in m.modules():
            if isinstance(mod, torch.nn.BatchNorm1d):
                mod.running_mean.normal_(0, 0.1)
                mod.running_var.uniform_(0.5, 1.5)
                mod.weight.uniform_(0.5, 1.5)
                mod.bias.normal_(0, 0.1)
    w = str(tmp_path / "w.safetensors")
    save_model(m.eval(), w)
    _check(w, plys)


def _read_pose_txt(path):
    rows = [l.split() for l in open(path) if l.strip() and not l.startswith("#")]
    return np.stack([np.array(r[1:17], dtype=np.float64).reshape(4, 4) for r in rows])


@pytest.mark.parametrize("steps", [3, 10])
def test_fuser_df_cpp_matches_pytorch(tmp_path, plys, steps):
    """The whole FUSER-DF chain (prior pass, re-voxelised moved scans, surrogate passes, gauge
    removal, tangent mixing) on the same tiny weights: fuser_align against fuser_train.diffusion."""
    from fuser_train.diffusion import model_denoiser, refine
    from fuser_train.export import load_model
    from fuser_train.ply_io import read_ply_xyz
    from fuser_train.se3 import se3_inv
    from fuser_train.validate import predict_sequence

    paths = {}
    for role, seed in (("prior", 3), ("surrogate", 4)):
        torch.manual_seed(seed)
        paths[role] = str(tmp_path / f"{role}.safetensors")
        save_model(Fuser(ModelConfig.tiny(), ls_init=0.5), paths[role], role=role)
    out = tmp_path / "poses.txt"
    subprocess.run([str(BIN / "fuser_align"), "--method", "fuser-df", "--model", paths["prior"], "--surrogate",
                    paths["surrogate"], "--steps", str(steps), "--threads", "1", "--quiet", "--out", str(out), *plys],
                   check=True, capture_output=True, timeout=300)
    cpp = _read_pose_txt(out)

    clouds = [read_ply_xyz(p) for p in plys]
    clouds = [c[np.isfinite(c).all(1)] for c in clouds]
    prior_model, _ = load_model(paths["prior"])
    surrogate, _ = load_model(paths["surrogate"])
    with torch.no_grad():
        prior = predict_sequence(prior_model, clouds)["pose"]
        refined = refine(clouds, prior, model_denoiser(surrogate), steps=steps)
    py = np.stack([se3_inv(refined[0]) @ T for T in refined])
    assert np.abs(cpp - py).max() < 1e-4, np.abs(cpp - py).max()
    # ... and the chain moved the poses: this is not the prior passed through.
    prior0 = np.stack([se3_inv(prior[0]) @ T for T in prior])
    assert np.abs(py - prior0).max() > 1e-3
