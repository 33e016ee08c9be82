"""Registration metrics of DESIGN section 1 (same definitions as the C++ fuser_eval).

Over all pairs i < j: RE = arccos((tr(R^_ij^T R_ij) - 1) / 2) in degrees, TE = |t^_ij - t_ij| in
metres, with T_ij = T_i^-1 T_j. RR = % pairs with RE < 15 deg and TE < 0.3 m; ECDF = % pairs
under each threshold. A missing or non-finite predicted pose fails all its pairs (it counts
against RR and the ECDFs; means and medians are over the pairs that have finite poses)."""
from typing import Dict, Optional

import numpy as np

RR_ROT_DEG = 15.0
RR_TRANS_M = 0.3
ROT_THRESH_DEG = (3, 5, 10, 30, 45)
TRANS_THRESH_M = (0.05, 0.1, 0.25, 0.5, 0.75)
OVERLAP_MIN = 0.3


def _valid_pose(T) -> bool:
    return T is not None and np.shape(T) == (4, 4) and bool(np.isfinite(T).all())


def pair_errors(pred, gt):
    """pred: list/array of N 4x4 (entries may be None or non-finite), gt: (N,4,4).
    Returns (i, j, RE deg, TE m, ok) arrays over pairs i < j."""
    gt = np.asarray(gt, np.float64)
    n = len(gt)
    if len(pred) != n:
        raise ValueError(f"{len(pred)} predicted poses for {n} GT poses")
    I, J, RE, TE, OK = [], [], [], [], []
    for i in range(n):
        for j in range(i + 1, n):
            Tg = np.linalg.inv(gt[i]) @ gt[j]
            ok = _valid_pose(pred[i]) and _valid_pose(pred[j])
            if ok:
                Tp = np.linalg.inv(np.asarray(pred[i], np.float64)) @ np.asarray(pred[j], np.float64)
                c = np.clip((np.trace(Tp[:3, :3].T @ Tg[:3, :3]) - 1.0) * 0.5, -1.0, 1.0)
                re, te = np.degrees(np.arccos(c)), float(np.linalg.norm(Tp[:3, 3] - Tg[:3, 3]))
                ok = np.isfinite(re) and np.isfinite(te)
            if not ok:
                re, te = 180.0, np.inf
            I.append(i); J.append(j); RE.append(re); TE.append(te); OK.append(ok)
    return (np.array(I, int), np.array(J, int), np.array(RE, float), np.array(TE, float), np.array(OK, bool))


def summarize(re: np.ndarray, te: np.ndarray, ok: np.ndarray) -> Dict[str, float]:
    n = len(re)
    out = {"pairs": int(n), "failed_pairs": int((~ok).sum())}
    if n == 0:
        return out
    out["RR"] = 100.0 * float(np.mean((re < RR_ROT_DEG) & (te < RR_TRANS_M)))
    for t in ROT_THRESH_DEG:
        out[f"RE@{t}"] = 100.0 * float(np.mean(re < t))
    for t in TRANS_THRESH_M:
        out[f"TE@{t}"] = 100.0 * float(np.mean(te < t))
    if ok.any():
        out["RE_mean"] = float(re[ok].mean())
        out["RE_median"] = float(np.median(re[ok]))
        out["TE_mean"] = float(te[ok].mean())
        out["TE_median"] = float(np.median(te[ok]))
    return out


def registration_metrics(pred, gt, overlap: Optional[np.ndarray] = None) -> Dict[str, Dict[str, float]]:
    """{'all': ..., 'overlap': ...}; overlap (N,N) GT overlap matrix, a pair counts as
    overlapping when max(overlap[i,j], overlap[j,i]) > 30%."""
    i, j, re, te, ok = pair_errors(pred, gt)
    res = {"all": summarize(re, te, ok)}
    if overlap is not None:
        ov = np.maximum(overlap[i, j], overlap[j, i]) > OVERLAP_MIN
        res["overlap"] = summarize(re[ov], te[ov], ok[ov])
    return res


def pooled_metrics(results) -> Dict[str, float]:
    """Pool the pair errors of several sequences: results = list of (pred, gt)."""
    re, te, ok = [], [], []
    for pred, gt in results:
        _, _, r, t, o = pair_errors(pred, gt)
        re.append(r); te.append(t); ok.append(o)
    if not re:
        return {"pairs": 0}
    return summarize(np.concatenate(re), np.concatenate(te), np.concatenate(ok))
