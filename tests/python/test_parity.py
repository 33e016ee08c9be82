"""C++ engine vs PyTorch model, tensor by tensor (skipped when the C++ tools are not built)."""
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
