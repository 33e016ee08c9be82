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


def test_evaluate_uses_the_trainers_generator_settings(tmp_path, capsys):
    from fuser_train import synth
    torch.manual_seed(0)
    w = str(tmp_path / "tiny.safetensors")
    save_model(Fuser(ModelConfig.tiny()), w, role="prior")
    settings = {"mode": "video", "adjacent_overlap": [0.5, 0.9]}
    main(["--model", w, "--synthetic", "11", "--scans", "3", "--threads", "1", "--json",
          "--synth-settings", json.dumps(settings)])
    video = json.loads(capsys.readouterr().out)["seed11"]["identity"]["all"]
    main(["--model", w, "--synthetic", "11", "--scans", "3", "--threads", "1", "--json"])
    default = json.loads(capsys.readouterr().out)["seed11"]["identity"]["all"]
    # The identity baseline is a function of the ground truth alone: it shows which generator ran.
    seq = synth.generate_sequence(11, 3, **settings)
    rel = [np.linalg.inv(seq.poses[i]) @ seq.poses[j] for i in range(3) for j in range(i + 1, 3)]
    re = sorted(np.degrees(np.arccos(np.clip((np.trace(r[:3, :3]) - 1) / 2, -1, 1))) for r in rel)
    assert video["RE_median"] == pytest.approx(re[1], abs=1e-3)
    assert video["RE_median"] != pytest.approx(default["RE_median"], abs=1e-3)
    for bad, says in (("[1, 2]", "must be a JSON object"), ("{not json", "error:"),
                      ('{"no_such_setting": 1}', "no_such_setting")):
        with pytest.raises(SystemExit) as e:
            main(["--model", w, "--synthetic", "11", "--scans", "3", "--synth-settings", bad])
        assert e.value.code == 2
        assert says in capsys.readouterr().err
