"""Pose, world-head and matching losses: zero at GT, permutation-invariant, invariant to the prediction gauge;
the matching loss is low for features that name the same place and high for unrelated ones."""
import numpy as np
import torch

from fuser_train.losses import make_targets, match_loss, ordered_pairs, pose_loss, world_loss
from fuser_train.se3 import random_rotation, se3_exp


def _setup(seed=0, sizes=(3, 4)):
    rng = np.random.default_rng(seed)
    poses, pts, scan_seq = [], [], []
    for b, n in enumerate(sizes):
        P = np.stack([se3_exp(rng.normal(size=6)) for _ in range(n)])
        poses.append(P)
        pts.append([rng.uniform(-2, 2, (rng.integers(50, 200), 3)).astype(np.float32) for _ in range(n)])
        scan_seq += [b] * n
    return rng, make_targets(poses, pts, scan_seq), np.concatenate(poses)


def _perturb(P, rng, scale=0.2):
    return np.stack([se3_exp(rng.normal(size=6) * scale) @ T for T in P])


def _loss(P, tg):
    return pose_loss(torch.from_numpy(P[:, :3, :3]), torch.from_numpy(P[:, :3, 3]), tg)


def test_pairs_are_ordered_within_sequences():
    i, j, seq = ordered_pairs(torch.tensor([0, 0, 0, 1, 1]))
    assert len(i) == 3 * 2 + 2 and bool((i != j).all()) and bool((seq == torch.tensor([0] * 6 + [1] * 2)).all())


def test_pose_loss_zero_at_gt_and_positive_elsewhere():
    rng, tg, P = _setup()
    at_gt = _loss(P, tg)
    # The arccos clamp of 1e-6 leaves a floor of arccos(1 - 1e-6) ~ 1.4e-3 rad.
    assert float(at_gt["rot"]) < 1.5e-3 and float(at_gt["trans"]) < 1e-12 and float(at_gt["points"]) < 1e-9
    assert float(_loss(_perturb(P, rng), tg)["loss"]) > 0.1


def test_pose_loss_invariant_to_gauge_and_permutation():
    rng, tg, P = _setup(1)
    Q = _perturb(P, rng)
    base = float(_loss(Q, tg)["loss"])
    G = np.eye(4)
    G[:3, :3], G[:3, 3] = random_rotation(rng), rng.normal(size=3) * 10
    assert abs(float(_loss(G @ Q, tg)["loss"]) - base) < 1e-9
    # Gauge per sequence: each sequence may have its own gauge.
    G2 = se3_exp(rng.normal(size=6))
    Q2 = Q.copy()
    Q2[3:] = G2 @ Q[3:]
    assert abs(float(_loss(Q2, tg)["loss"]) - base) < 1e-9
    # Reordering the scans of a sequence (predictions and targets together) changes nothing.
    perm = np.array([2, 0, 1, 5, 3, 6, 4])
    tgp = make_targets([P[perm][:3], P[perm][3:]],
                       [[tg.pts[k][tg.pts_mask[k]].numpy() for k in perm[:3]],
                        [tg.pts[k][tg.pts_mask[k]].numpy() for k in perm[3:]]], [0, 0, 0, 1, 1, 1, 1])
    assert abs(float(_loss(Q[perm], tgp)["loss"]) - base) < 1e-9


def test_pose_loss_gradient_finite_at_gt():
    _, tg, P = _setup(2)
    R = torch.from_numpy(P[:, :3, :3]).requires_grad_(True)
    t = torch.from_numpy(P[:, :3, 3]).requires_grad_(True)
    pose_loss(R, t, tg)["loss"].backward()
    assert torch.isfinite(R.grad).all() and torch.isfinite(t.grad).all()


def test_world_loss_gauge_invariant_and_minimal_at_gt():
    rng, tg, P = _setup(3)
    S = len(P)
    sp_scan = torch.from_numpy(np.repeat(np.arange(S), 20))
    sp_pos = torch.from_numpy(rng.uniform(-2, 2, (S * 20, 3)).astype(np.float32))
    Xg = np.einsum("kab,kb->ka", P[sp_scan.numpy(), :3, :3], sp_pos.numpy()) + P[sp_scan.numpy(), :3, 3]
    logit = np.full((len(Xg), 1), 6.0)
    gt = torch.from_numpy(np.hstack([Xg, logit]))
    at_gt = world_loss(gt, sp_pos, sp_scan, tg)
    assert float(at_gt["world_l1"]) < 1e-9
    noisy = Xg + rng.normal(0, 0.1, Xg.shape)
    base = world_loss(torch.from_numpy(np.hstack([noisy, logit])), sp_pos, sp_scan, tg)
    assert float(base["loss"]) > float(at_gt["loss"]) + 0.05
    R, t = random_rotation(rng), rng.normal(size=3) * 5
    moved = torch.from_numpy(np.hstack([noisy @ R.T + t, logit]))
    assert abs(float(world_loss(moved, sp_pos, sp_scan, tg)["loss"]) - float(base["loss"])) < 1e-7
    # Confidence weighting: low confidence down-weights the residual but pays -alpha log conf.
    low = world_loss(torch.from_numpy(np.hstack([noisy, np.full((len(Xg), 1), -6.0)])), sp_pos, sp_scan, tg, alpha=0.05)
    assert float(low["loss"]) > 0.05 * 5.9


def test_match_loss_rewards_features_that_name_the_same_place():
    rng, tg, P = _setup(4)
    S = len(P)
    # Every scan sees the same 30 world cells (1 m apart), each from its own frame.
    cells = rng.permutation(np.stack(np.meshgrid(np.arange(5), np.arange(3), np.arange(2)), -1).reshape(-1, 3))
    world = cells.astype(np.float64)
    sp_scan = torch.from_numpy(np.repeat(np.arange(S), len(world)))
    local = np.concatenate([(world - P[s, :3, 3]) @ P[s, :3, :3] for s in range(S)])  # R^T (X - t)
    sp_pos = torch.from_numpy(local.astype(np.float32))
    code = rng.normal(size=(len(world), 16))
    same = torch.from_numpy(np.tile(code, (S, 1))).float().requires_grad_(True)  # a place -> one code
    good = match_loss(same, sp_pos, sp_scan, tg)
    bad = match_loss(torch.from_numpy(rng.normal(size=(S * len(world), 16))).float(), sp_pos, sp_scan, tg)
    assert float(good["match_acc"]) == 1.0 and float(bad["match_acc"]) < 0.3
    assert float(good["loss"]) < 0.5 * float(bad["loss"])
    good["loss"].backward()
    assert torch.isfinite(same.grad).all()
    # One scan alone per sequence: no positives, a zero loss that still back-propagates.
    lone = make_targets([P[:1], P[1:2]], [[np.zeros((5, 3), np.float32)]] * 2, [0, 1])
    m = torch.tensor([0, 1]).repeat_interleave(len(world))
    z = match_loss(same[: 2 * len(world)], sp_pos[: 2 * len(world)], m, lone)
    assert float(z["loss"]) == 0.0


def test_trans_weight_scales_only_the_translation_term():
    from fuser_train.losses import total_loss
    rng, tg, P = _setup(3)
    Q = _perturb(P, rng)
    out = {"rot": torch.from_numpy(Q[:, :3, :3]), "t": torch.from_numpy(Q[:, :3, 3])}
    a = total_loss(out, tg, world_weight=0.0)  # DESIGN section 3: w_t = 0.1
    b = total_loss(out, tg, world_weight=0.0, trans_weight=1.0)
    assert float(a["trans"]) > 0.01 and abs(float(a["trans"]) - float(b["trans"])) < 1e-12
    assert abs(float(b["loss"]) - float(a["loss"]) - 0.9 * float(a["trans"])) < 1e-9
