"""FUSER-DF (DESIGN section 4): the cosine schedule, the gauge helpers, the reverse chain
(numpy, float64, with a denoiser callback so it runs against an oracle) and the forward process
that makes the surrogate's training examples.

The schedule here and `pcl_fuser/src/engine/diffusion_schedule.cpp` are the same definition;
tests/python/test_diffusion.py checks they agree to 1e-12 through `fuser_schedule`.
"""
from dataclasses import dataclass
from typing import Callable, List, Optional, Sequence as Seq, Tuple

import numpy as np

from .se3 import project_to_rotation, se3_exp, se3_inv, se3_log

TRAIN_STEPS = 200     # T of the training schedule
INFER_STEPS = 5       # T of the inference schedule (the chain's length; AlignOptions::diffusion_steps)
GAMMA = 0.1           # noise scale, rad and m


# ----------------------------------------------------------------------------- schedule
@dataclass(frozen=True)
class Schedule:
    """Per-step coefficients; index t - 1 holds step t (t = 1..steps)."""
    steps: int
    alpha: np.ndarray
    abar: np.ndarray
    abar_prev: np.ndarray
    beta: np.ndarray
    l0: np.ndarray          # weight of the denoised estimate
    l1: np.ndarray          # weight of the current state
    l2: np.ndarray          # weight of the prior
    beta_tilde: np.ndarray  # posterior variance

    def step(self, t: int) -> dict:
        if not 1 <= t <= self.steps:
            raise ValueError(f"diffusion schedule: step {t} outside 1..{self.steps}")
        k = t - 1
        return {name: float(getattr(self, name)[k])
                for name in ("alpha", "abar", "abar_prev", "beta", "l0", "l1", "l2", "beta_tilde")}


def cosine_schedule(steps: int, s: float = 0.008, max_beta: float = 0.999) -> Schedule:
    """f(t) = cos^2(pi/2 (t/T + s)/(1 + s)); beta_t = min(1 - f(t)/f(t-1), max_beta);
    abar_t = prod (1 - beta). Evaluated step by step in float64 like the C++ code."""
    if int(steps) != steps or steps <= 0:
        raise ValueError(f"diffusion schedule: steps must be an integer >= 1, got {steps}")
    if not s > 0:
        raise ValueError("diffusion schedule: s must be > 0")
    if not 0 < max_beta < 1:
        raise ValueError("diffusion schedule: max_beta must be in (0, 1)")
    steps = int(steps)
    half_pi = 2.0 * np.arctan(1.0)

    def f(t: int) -> float:
        c = np.cos((t / float(steps) + s) / (1.0 + s) * half_pi)
        return float(c * c)

    cols = {k: np.empty(steps) for k in ("alpha", "abar", "abar_prev", "beta", "l0", "l1", "l2", "beta_tilde")}
    abar_prev = 1.0
    for t in range(1, steps + 1):
        beta = min(1.0 - f(t) / f(t - 1), max_beta)
        alpha = 1.0 - beta
        abar = abar_prev * alpha
        denom = 1.0 - abar
        l0 = np.sqrt(abar_prev) * beta / denom
        l1 = np.sqrt(alpha) * (1.0 - abar_prev) / denom
        row = {"alpha": alpha, "abar": abar, "abar_prev": abar_prev, "beta": beta, "l0": l0, "l1": l1,
               "l2": 1.0 - l0 - l1, "beta_tilde": (1.0 - abar_prev) * beta / denom}
        for k, v in row.items():
            cols[k][t - 1] = v
        abar_prev = abar
    return Schedule(steps=steps, **cols)


# ----------------------------------------------------------------------------- gauge
def _as_poses(poses) -> np.ndarray:
    P = np.asarray(poses, dtype=np.float64)
    if P.ndim != 3 or P.shape[1:] != (4, 4) or len(P) == 0:
        raise ValueError(f"expected a non-empty [N, 4, 4] pose array, got shape {P.shape}")
    if not np.isfinite(P).all():
        raise ValueError("poses must be finite")
    return P


def chordal_mean(poses) -> np.ndarray:
    """Rotation = projection of sum R_i, translation = mean t_i (left-equivariant)."""
    P = _as_poses(poses)
    G = np.eye(4)
    G[:3, :3] = project_to_rotation(P[:, :3, :3].sum(0))
    G[:3, 3] = P[:, :3, 3].mean(0)
    return G


def chordal_align(A, B) -> np.ndarray:
    """G = argmin sum_i ||G A_i - B_i||: rotation = projection of sum R_B R_A^T,
    translation = mean(t_B - R_G t_A)."""
    A, B = _as_poses(A), _as_poses(B)
    if A.shape != B.shape:
        raise ValueError(f"chordal_align: {len(A)} poses against {len(B)}")
    G = np.eye(4)
    G[:3, :3] = project_to_rotation(np.einsum("nij,nkj->ik", B[:, :3, :3], A[:, :3, :3]))
    G[:3, 3] = (B[:, :3, 3] - A[:, :3, 3] @ G[:3, :3].T).mean(0)
    return G


def canonical_gauge(poses) -> Tuple[np.ndarray, np.ndarray]:
    """(G^-1 T_i for all i, G) with G the chordal mean: poses = G * canonical."""
    P = _as_poses(poses)
    G = chordal_mean(P)
    return se3_inv(G) @ P, G


def move_cloud(points: np.ndarray, T: np.ndarray) -> np.ndarray:
    """p' = R p + t in float64, returned as float32 (what the engine feeds the network)."""
    p = np.asarray(points, dtype=np.float64)
    return (p @ T[:3, :3].T + T[:3, 3]).astype(np.float32)


# ----------------------------------------------------------------------------- reverse chain
Denoiser = Callable[[List[np.ndarray], int], np.ndarray]   # moved scans, t -> residuals [N,4,4]


def refine(scans: Seq[np.ndarray], prior, denoiser: Denoiser, steps: int = INFER_STEPS,
           noise: bool = False, gamma: float = GAMMA, seed: int = 0) -> np.ndarray:
    """The reverse chain of DESIGN section 4 (same algorithm as engine::refine). Returns the
    refined poses [N,4,4] in the prior's gauge; gauge-equivariant in the prior."""
    if int(steps) != steps or steps <= 0:
        raise ValueError(f"FUSER-DF: steps must be >= 1, got {steps}")
    if not (np.isfinite(gamma) and gamma >= 0):
        raise ValueError("FUSER-DF: gamma must be finite and >= 0")
    P_in = _as_poses(prior)
    if len(scans) != len(P_in):
        raise ValueError(f"FUSER-DF: {len(scans)} scans but {len(P_in)} prior poses")
    sched = cosine_schedule(steps)
    P, C = canonical_gauge(P_in)
    P_inv = np.stack([se3_inv(T) for T in P])
    rng = np.random.default_rng(seed)
    state = P.copy()
    A = None
    for t in range(int(steps), 0, -1):
        f = np.asarray(denoiser([move_cloud(c, T) for c, T in zip(scans, state)], t), dtype=np.float64)
        if f.shape != P.shape:
            raise RuntimeError(f"FUSER-DF: denoiser returned shape {f.shape} for {len(P)} scans at step {t}")
        if not np.isfinite(f).all():
            raise RuntimeError(f"FUSER-DF: denoiser residuals are not finite at step {t}")
        f, _ = canonical_gauge(f)   # the denoiser's gauge is arbitrary
        A = f @ state
        if t == 1:
            break
        st = sched.step(t)
        sigma = np.sqrt(st["beta_tilde"]) * gamma
        nxt = np.empty_like(state)
        for i in range(len(P)):
            xi = st["l0"] * se3_log(A[i] @ P_inv[i]) + st["l1"] * se3_log(state[i] @ P_inv[i])
            nxt[i] = se3_exp(xi) @ P[i]
            if noise:
                nxt[i] = se3_exp(sigma * rng.standard_normal(6)) @ nxt[i]
        state = nxt
    return C @ A


def model_denoiser(model, device: str = "cpu") -> Denoiser:
    """A FUSER network (surrogate, or a prior) as the denoiser: its pose-head poses for the moved
    scans are the residuals T0 T_t^-1 up to the gauge refine() removes."""
    from .validate import predict_sequence

    def denoise(moved: List[np.ndarray], t: int) -> np.ndarray:
        return predict_sequence(model, moved, device)["pose"]
    return denoise


# ----------------------------------------------------------------------------- forward process
@dataclass
class ForwardSample:
    t: int                      # diffusion step, 1..schedule.steps
    gt: np.ndarray              # [N,4,4] ground truth aligned into the canonical prior gauge
    prior: np.ndarray           # [N,4,4] prior in its canonical gauge
    state: np.ndarray           # [N,4,4] T_t
    residual: np.ndarray        # [N,4,4] target T0 T_t^-1
    moved: List[np.ndarray]     # scans moved by T_t (float32), the surrogate's input


def noisy_state(prior_c: np.ndarray, gt_c: np.ndarray, t: int, schedule: Schedule,
                rng: np.random.Generator, gamma: float = GAMMA) -> np.ndarray:
    """T_t = Exp(gamma sqrt(1 - abar_t) eps) Exp((1 - sqrt(abar_t)) Log(T^ T0^-1)) T0 per scan."""
    abar = schedule.step(t)["abar"]
    out = np.empty_like(gt_c)
    for i in range(len(gt_c)):
        drift = se3_exp((1.0 - np.sqrt(abar)) * se3_log(prior_c[i] @ se3_inv(gt_c[i])))
        out[i] = se3_exp(gamma * np.sqrt(1.0 - abar) * rng.standard_normal(6)) @ drift @ gt_c[i]
    return out


def forward_sample(clouds: Seq[np.ndarray], prior, gt, rng: np.random.Generator,
                   schedule: Optional[Schedule] = None, gamma: float = GAMMA,
                   t: Optional[int] = None) -> ForwardSample:
    """One training example of the surrogate: canonical prior gauge, GT aligned into it, a step
    t ~ U{1..T} (unless given), the noisy state T_t, the moved scans and the residual target."""
    schedule = schedule or cosine_schedule(TRAIN_STEPS)
    prior_c, _ = canonical_gauge(prior)
    gt_raw = _as_poses(gt)
    if gt_raw.shape != prior_c.shape or len(clouds) != len(prior_c):
        raise ValueError(f"forward_sample: {len(clouds)} clouds, {len(prior_c)} prior and {len(gt_raw)} GT poses")
    gt_c = chordal_align(gt_raw, prior_c) @ gt_raw
    if t is None:
        t = int(rng.integers(1, schedule.steps + 1))
    state = noisy_state(prior_c, gt_c, t, schedule, rng, gamma)
    residual = gt_c @ np.stack([se3_inv(T) for T in state])
    moved = [move_cloud(c, T) for c, T in zip(clouds, state)]
    return ForwardSample(t=t, gt=gt_c, prior=prior_c, state=state, residual=residual, moved=moved)
