"""Training losses (DESIGN section 3 and 7): the reference-free pose loss over all ordered pairs
i != j of every sequence, the gauge-aligned, confidence-weighted world-coordinate loss and the
superpoint matching loss (training aid 3: a contrastive loss on the cross-scan token features)."""
from dataclasses import dataclass
from typing import Dict

import numpy as np
import torch
import torch.nn.functional as F

from .se3 import kabsch_torch, relative_poses

HUBER_BETA = 0.06
COS_CLAMP = 1e-6


@dataclass
class Targets:
    rot: torch.Tensor       # float64 [S, 3, 3] GT scan->world rotations
    t: torch.Tensor         # float64 [S, 3]
    pts: torch.Tensor       # float32 [S, K, 3] sampled voxel centres of each scan (sensor frame)
    pts_mask: torch.Tensor  # bool [S, K]
    scan_seq: torch.Tensor  # int64 [S]

    def to(self, device) -> "Targets":
        return Targets(*(x.to(device) for x in (self.rot, self.t, self.pts, self.pts_mask, self.scan_seq)))


def make_targets(poses_per_seq, points_per_seq, scan_seq, max_points: int = 1024, seed: int = 0) -> Targets:
    """poses_per_seq: list of (N,4,4) arrays; points_per_seq: list of lists of (M,3) voxel centres."""
    rng = np.random.default_rng(seed)
    poses = np.concatenate([np.asarray(p, np.float64).reshape(-1, 4, 4) for p in poses_per_seq], 0)
    clouds = [c for seq in points_per_seq for c in seq]
    if len(clouds) != len(poses):
        raise ValueError(f"{len(clouds)} scans of points but {len(poses)} poses")
    K = max(1, min(max_points, max(len(c) for c in clouds)))
    pts = np.zeros((len(clouds), K, 3), np.float32)
    mask = np.zeros((len(clouds), K), bool)
    for s, c in enumerate(clouds):
        if len(c) > K:
            c = c[rng.choice(len(c), K, replace=False)]
        pts[s, : len(c)] = c
        mask[s, : len(c)] = True
    return Targets(torch.from_numpy(poses[:, :3, :3].copy()), torch.from_numpy(poses[:, :3, 3].copy()),
                   torch.from_numpy(pts), torch.from_numpy(mask), torch.as_tensor(scan_seq, dtype=torch.int64))


def ordered_pairs(scan_seq: torch.Tensor):
    """All ordered pairs (i, j), i != j, of scans of the same sequence, and each pair's sequence."""
    same = scan_seq[:, None] == scan_seq[None, :]
    same.fill_diagonal_(False)
    i, j = torch.nonzero(same, as_tuple=True)
    return i, j, scan_seq[i]


def _per_seq_mean(values: torch.Tensor, seq: torch.Tensor, num_seqs: int) -> torch.Tensor:
    """Mean over items within each sequence, then mean over the sequences that have items."""
    sums = values.new_zeros(num_seqs).index_add(0, seq, values)
    counts = values.new_zeros(num_seqs).index_add(0, seq, torch.ones_like(values))
    has = counts > 0
    return (sums[has] / counts[has]).mean()


def pose_loss(rot: torch.Tensor, t: torch.Tensor, tg: Targets, w_t: float = 0.1, w_p: float = 0.1) -> Dict[str, torch.Tensor]:
    """L_r + w_t L_t + w_p L_p averaged over all ordered pairs of each sequence."""
    i, j, seq = ordered_pairs(tg.scan_seq)
    if i.numel() == 0:
        raise ValueError("pose loss needs at least one sequence with two or more scans")
    num_seqs = int(tg.scan_seq.max()) + 1
    rot = rot.to(torch.float64)
    t = t.to(torch.float64)
    Rp, tp = relative_poses(rot, t, i, j)
    Rg, tgt = relative_poses(tg.rot, tg.t, i, j)
    cos = ((Rp * Rg).sum(dim=(-1, -2)) - 1.0) * 0.5
    l_r = torch.arccos(cos.clamp(-1.0 + COS_CLAMP, 1.0 - COS_CLAMP))
    l_t = F.smooth_l1_loss(tp, tgt, reduction="none", beta=HUBER_BETA).sum(-1)
    q = tg.pts[j].to(torch.float64)                      # [K, Q, 3] scan j's points
    m = tg.pts_mask[j].to(torch.float64)
    diff = q @ (Rp - Rg).transpose(-1, -2) + (tp - tgt).unsqueeze(1)
    l_p = (diff.abs().sum(-1) * m).sum(-1) / m.sum(-1).clamp_min(1.0)
    L_r = _per_seq_mean(l_r, seq, num_seqs)
    L_t = _per_seq_mean(l_t, seq, num_seqs)
    L_p = _per_seq_mean(l_p, seq, num_seqs)
    return {"loss": L_r + w_t * L_t + w_p * L_p, "rot": L_r, "trans": L_t, "points": L_p,
            "rot_deg": _per_seq_mean(l_r.detach() * (180.0 / np.pi), seq, num_seqs)}


def world_loss(world: torch.Tensor, sp_pos: torch.Tensor, sp_scan: torch.Tensor, tg: Targets,
               alpha: float = 0.05) -> Dict[str, torch.Tensor]:
    """Gauge-aligned confidence-weighted L1 of the world head (pi3 / DUSt3R style).

    Per sequence: fit the rigid G (weighted Kabsch, detached) mapping the GT world positions of
    its superpoints onto the predictions, then mean of conf * ||G X_gt - X^|| - alpha log conf (an L1 loss on
    the point distances)
    with conf = sigmoid(logit)."""
    X = world[:, :3].to(torch.float64)
    conf = torch.sigmoid(world[:, 3].to(torch.float64))
    Xg = (tg.rot[sp_scan] @ sp_pos.to(torch.float64).unsqueeze(-1)).squeeze(-1) + tg.t[sp_scan]
    seq = tg.scan_seq[sp_scan]
    num_seqs = int(tg.scan_seq.max()) + 1
    aligned = torch.empty_like(Xg)
    for b in range(num_seqs):
        m = seq == b
        if not bool(m.any()):
            continue
        Rg, tgg = kabsch_torch(Xg[m], X[m].detach(), conf[m].detach())
        aligned[m] = Xg[m] @ Rg.T + tgg
    # Euclidean distance, not the per-axis L1: that one depends on the orientation of the gauge.
    res = (aligned - X).norm(dim=-1)
    per = conf * res - alpha * torch.log(conf.clamp_min(1e-12))
    return {"loss": _per_seq_mean(per, seq, num_seqs), "world_l1": _per_seq_mean(res.detach(), seq, num_seqs)}


def match_loss(feat: torch.Tensor, sp_pos: torch.Tensor, sp_scan: torch.Tensor, tg: Targets,
               radius: float = 0.3, temperature: float = 0.1) -> Dict[str, torch.Tensor]:
    """Multi-positive InfoNCE over the superpoint tokens of each sequence (DESIGN section 7, aid 3).

    For a superpoint a of scan i, the candidates are the superpoints of the other scans of its
    sequence; the positives are those whose GT world position lies within `radius` of a's. The loss
    is -log(sum_pos exp(s/tau) / sum_all exp(s/tau)) with s the cosine similarity of the token
    features, averaged over the superpoints that have a positive. It asks the cross-scan features
    to say which cells of different scans are the same place, the signal a pose regressor trained
    from scratch lacks. Also returns the top-1 match accuracy."""
    f = F.normalize(feat, dim=-1)
    Xg = (tg.rot[sp_scan] @ sp_pos.to(torch.float64).unsqueeze(-1)).squeeze(-1) + tg.t[sp_scan]
    seq = tg.scan_seq[sp_scan]
    num_seqs = int(tg.scan_seq.max()) + 1
    losses, hits, count = [], 0, 0
    for b in range(num_seqs):
        m = torch.nonzero(seq == b).squeeze(1)
        if m.numel() < 2:
            continue
        scan = sp_scan[m]
        other = scan[:, None] != scan[None, :]
        pos = (torch.cdist(Xg[m], Xg[m]) < radius) & other
        has = pos.any(1)
        if not bool(has.any()):
            continue
        logits = (f[m] @ f[m].T) / temperature
        logits = logits.masked_fill(~other, float("-inf"))
        lse_all = torch.logsumexp(logits, 1)
        lse_pos = torch.logsumexp(logits.masked_fill(~pos, float("-inf")), 1)
        losses.append((lse_all - lse_pos)[has])
        best = logits.argmax(1)
        hits += int(pos[torch.arange(m.numel(), device=m.device), best][has].sum())
        count += int(has.sum())
    if not losses:
        zero = feat.sum() * 0.0
        return {"loss": zero, "match_acc": zero.detach()}
    return {"loss": torch.cat(losses).mean(), "match_acc": torch.tensor(hits / max(count, 1))}


def total_loss(out: Dict[str, torch.Tensor], tg: Targets, world_weight: float = 0.3,
               world_alpha: float = 0.05, match_weight: float = 0.0,
               trans_weight: float = 0.1) -> Dict[str, torch.Tensor]:
    parts = pose_loss(out["rot"], out["t"], tg, w_t=trans_weight)
    total = parts["loss"]
    if match_weight > 0 and "match_feat" in out:
        mm = match_loss(out["match_feat"], out["sp_pos"], out["sp_scan"], tg)
        parts["match"] = mm["loss"]
        parts["match_acc"] = mm["match_acc"]
        total = total + match_weight * mm["loss"]
    if world_weight > 0 and "world" in out:
        w = world_loss(out["world"], out["sp_pos"], out["sp_scan"], tg, world_alpha)
        parts["world"] = w["loss"]
        parts["world_l1"] = w["world_l1"]
        total = total + world_weight * w["loss"]
    parts["pose_loss"] = parts["loss"]
    parts["loss"] = total
    return parts
