"""fuser_train.evaluate: per-sequence metrics for the model, its world head and the identity
baseline, plus their mean over sequences."""
import json

import numpy as np
import pytest
import torch

from fuser_train.config import ModelConfig
from fuser_train.evaluate import main
from fuser_train.export import save_model
from fuser_train.model import Fuser


def test_evaluate_reports_identity_baseline_and_mean(tmp_path, capsys):
    torch.manual_seed(0)
    w = str(tmp_path / "tiny.safetensors")
    save_model(Fuser(ModelConfig.tiny()), w, role="prior")
    main(["--model", w, "--synthetic", "11,12", "--scans", "3", "--threads", "1", "--json"])
    report = json.loads(capsys.readouterr().out)
    assert set(report) == {"seed11", "seed12", "mean"}
    for name in ("seed11", "seed12"):
        assert {"pose", "world", "identity"} <= set(report[name])
        assert report[name]["identity"]["all"]["pairs"] == 3
    rr = [report[n]["identity"]["all"]["RR"] for n in ("seed11", "seed12")]
    assert report["mean"]["identity"]["all"]["RR"] == pytest.approx(np.mean(rr))
    assert report["mean"]["pose"]["all"]["pairs"] == 6
