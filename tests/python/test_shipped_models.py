"""The weights in models/: the format the issue asks for (F16 safetensors under 30 MB, the role
each front end expects) and that the pair does what it is shipped for: FUSER-DF (the shipped
surrogate refining the shipped prior) places the bundled sample better than FUSER alone."""
import os
import re
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
MODELS = REPO / "models"
SAMPLE = REPO / "examples" / "data" / "synthetic_room"
BIN = Path(os.environ.get("PCL_FUSER_BIN_DIR", REPO / "build" / "bin"))


@pytest.mark.parametrize("name,role", [("fuser_small_prior.safetensors", "prior"),
                                       ("fuser_small_surrogate.safetensors", "surrogate")])
def test_shipped_file_is_f16_small_and_has_its_role(name, role):
    from fuser_train.export import load_model
    from fuser_train.safetensors_io import load_file
    path = MODELS / name
    assert path.stat().st_size < 30 * 1024 * 1024
    tensors, _ = load_file(str(path))
    assert {str(t.dtype) for t in tensors.values()} == {"float16"}
    model, got = load_model(str(path))
    assert got == role and model.cfg.name == "small"


def median_re(method):
    tool = BIN / "fuser_align"
    if not tool.exists():
        pytest.skip(f"no {tool}")
    out = subprocess.run([str(tool), "--method", method, "--threads", "2", "--gt", str(SAMPLE / "poses.txt"),
                          str(SAMPLE)], check=True, capture_output=True, text=True).stdout
    m = re.search(r"^RE mean / median \(deg\)\s+[\d.]+ / ([\d.]+)", out, re.M)
    assert m, out
    return float(m.group(1))


def test_fuser_df_refines_the_prior_on_the_bundled_sample():
    # Prior v6 (p31) alone: ~17 deg median RE; with the default 5 steps of surrogate v8 (s25):
    # ~3.4 (v6 + v7: ~4.4; v5 + v7: ~14 and ~4.2; v4 + v6: ~10 and ~3.9; v3 + v5: ~35 and ~6;
    # v2 + v4: ~42 and ~4; v1 + v2: ~52 and ~13). The prior used as its own denoiser (an untrained
    # surrogate) makes it worse, not better.
    fuser, df = median_re("fuser"), median_re("fuser-df")
    assert df < 0.6 * fuser, (fuser, df)
