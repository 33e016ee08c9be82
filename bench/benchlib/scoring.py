"""Scores a pose file with the project's metrics (fuser_eval --json) and cross-checks the per-pair
errors and the summary against the Python fuser_train.metrics on the same files."""
import math
import os
import subprocess

import numpy as np


def run_fuser_eval(bin_dir, data_dir, pred_path, json_path):
    import json
    r = subprocess.run([os.path.join(bin_dir, "fuser_eval"), "--data", data_dir, "--pred", pred_path,
                        "--json", json_path, "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"fuser_eval failed (exit {r.returncode}): {r.stderr.strip()}")
    with open(json_path) as f:
        return json.load(f)


def read_pose_text(path):
    """name -> 4x4 (NaN entries kept: they are failed scans)."""
    poses = {}
    with open(path) as f:
        for line in f:
            tok = line.split()
            if len(tok) == 17 and not tok[0].startswith("#"):
                poses[os.path.splitext(tok[0])[0]] = np.array([float(v) for v in tok[1:]]).reshape(4, 4)
    return poses


def python_check(eval_json, data_dir, pred_path):
    """Per-pair RE/TE and RR/ECDF/means from fuser_train.metrics vs fuser_eval's."""
    from fuser_train import metrics as pm
    names = eval_json["scans"]
    gt = read_pose_text(os.path.join(data_dir, "poses.txt"))
    pred = read_pose_text(pred_path)
    G = np.stack([gt[n] for n in names])
    P = [pred.get(n) for n in names]
    I, J, RE, TE, OK = pm.pair_errors(P, G)
    summ = pm.summarize(RE, TE, OK)
    cpp_pairs = {(p["i"], p["j"]): p for p in eval_json["prediction"]["pairs"]}
    max_re = max_te = 0.0
    failed_mismatch = 0
    for i, j, re_, te_, ok in zip(I, J, RE, TE, OK):
        c = cpp_pairs[(int(i), int(j))]
        if bool(c["failed"]) == bool(ok):
            failed_mismatch += 1
            continue
        if ok:
            max_re = max(max_re, abs(float(re_) - float(c["re_deg"])))
            max_te = max(max_te, abs(float(te_) - float(c["te_m"])))
    cpp = eval_json["prediction"]["all"]
    summary_diff = abs(summ.get("RR", 0.0) - cpp["rr"])
    for t in pm.ROT_THRESH_DEG:
        summary_diff = max(summary_diff, abs(summ.get(f"RE@{t}", 0.0) - cpp["rotation_ecdf_deg"][_key(t)]))
    for t in pm.TRANS_THRESH_M:
        summary_diff = max(summary_diff, abs(summ.get(f"TE@{t}", 0.0) - cpp["translation_ecdf_m"][_key(t)]))
    # A pair within ~1e-6 of a threshold may fall on either side (arccos vs atan2): allow 1 pair.
    tol_pct = 100.0 / max(1, len(RE)) + 1e-9
    # Per pair: fuser_eval uses atan2, fuser_train.metrics arccos of the trace; for poses that are
    # orthonormal only to eps (float32 outputs: eps ~ 1e-7) they differ by up to ~sqrt(eps) rad
    # (~0.02 deg) on near-zero errors.
    agree = failed_mismatch == 0 and max_re < 0.02 and max_te < 1e-5 and summary_diff <= tol_pct
    return {"python_rr": summ.get("RR"), "fuser_eval_rr": cpp["rr"], "max_re_diff_deg": max_re,
            "max_te_diff_m": max_te, "max_summary_diff_pct": summary_diff, "failed_mismatch": failed_mismatch,
            "agree": bool(agree)}


def _key(t):
    """fuser_eval's JSON keys for the thresholds ('3', '0.05', ...)."""
    return str(int(t)) if float(t).is_integer() else repr(float(t))


def finite_or_none(v):
    return v if isinstance(v, (int, float)) and math.isfinite(v) else None
