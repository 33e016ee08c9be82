"""DESIGN section 1 metrics: pair errors, RR, ECDF, failed poses, overlap subset."""
import numpy as np

from fuser_train.metrics import pair_errors, registration_metrics
from fuser_train.se3 import se3_exp


def test_metrics_known_errors_gauge_and_failures():
    rng = np.random.default_rng(0)
    gt = np.stack([se3_exp(rng.normal(size=6)) for _ in range(4)])
    G = se3_exp(rng.normal(size=6))
    pred = [G @ T for T in gt]                       # exact up to the gauge
    m = registration_metrics(pred, gt)["all"]
    assert m["pairs"] == 6 and m["RR"] == 100.0 and m["RE_median"] < 1e-5 and m["TE_median"] < 1e-9
    # Rotate scan 3 by 20 degrees about its own origin: its 3 pairs fail RR on rotation.
    err = se3_exp(np.array([0, 0, np.radians(20), 0, 0, 0]))
    pred[3] = pred[3] @ err
    i, j, re, te, ok = pair_errors(pred, gt)
    np.testing.assert_allclose(re[j == 3], 20.0, atol=1e-6)
    m = registration_metrics(pred, gt)["all"]
    assert m["RR"] == 50.0 and m["RE@30"] == 100.0 and m["RE@10"] == 50.0
    # A non-finite pose fails its pairs without raising; a missing one too.
    pred[1] = np.full((4, 4), np.nan)
    pred[2] = None
    m = registration_metrics(pred, gt)["all"]
    assert m["failed_pairs"] == 5 and m["RR"] == 0.0
    # Overlap subset.
    ov = np.eye(4)
    ov[0, 3] = 0.5
    res = registration_metrics(pred, gt, ov)
    assert res["overlap"]["pairs"] == 1 and res["overlap"]["RE_median"] > 19
