"""SE(3) maths in numpy (float64) and torch: coupled Exp/Log with se(3) vectors [w, v]
(rotation first), and rotation_from_9d (DESIGN section 1) with the analytic backward of the
orthogonal projection (DESIGN section 7)."""
import numpy as np
import torch

_SMALL = 1e-8


# ----------------------------------------------------------------------------- numpy
def hat(w: np.ndarray) -> np.ndarray:
    w = np.asarray(w, dtype=np.float64)
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def so3_exp(w: np.ndarray) -> np.ndarray:
    w = np.asarray(w, dtype=np.float64)
    th2 = float(w @ w)
    th = np.sqrt(th2)
    W = hat(w)
    if th < 1e-4:
        a = 1.0 - th2 / 6.0 + th2 * th2 / 120.0
        b = 0.5 - th2 / 24.0 + th2 * th2 / 720.0
    else:
        a = np.sin(th) / th
        b = (1.0 - np.cos(th)) / th2
    return np.eye(3) + a * W + b * (W @ W)


def so3_log(R: np.ndarray) -> np.ndarray:
    R = np.asarray(R, dtype=np.float64)
    c = np.clip((np.trace(R) - 1.0) * 0.5, -1.0, 1.0)
    th = np.arccos(c)
    vee = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if th < 1e-4:
        return 0.5 * (1.0 + th * th / 6.0) * vee
    if np.pi - th < 1e-3:
        # Near pi the antisymmetric part vanishes: take the axis from the symmetric part.
        B = 0.5 * (R + R.T) - c * np.eye(3)
        k = int(np.argmax(np.diag(B)))
        axis = B[:, k] / max(np.linalg.norm(B[:, k]), 1e-300)
        if axis @ vee < 0:
            axis = -axis
        # Refine the angle with the antisymmetric part's sign information.
        s = 0.5 * float(axis @ vee)
        th = np.arctan2(s, c)
        return th * axis
    return th / (2.0 * np.sin(th)) * vee


def _left_jacobian(w: np.ndarray) -> np.ndarray:
    th2 = float(w @ w)
    th = np.sqrt(th2)
    W = hat(w)
    if th < 1e-4:
        b = 0.5 - th2 / 24.0
        c = 1.0 / 6.0 - th2 / 120.0
    else:
        b = (1.0 - np.cos(th)) / th2
        c = (th - np.sin(th)) / (th2 * th)
    return np.eye(3) + b * W + c * (W @ W)


def se3_exp(xi: np.ndarray) -> np.ndarray:
    xi = np.asarray(xi, dtype=np.float64)
    if xi.shape != (6,):
        raise ValueError(f"se3_exp expects a 6-vector [w, v], got shape {xi.shape}")
    T = np.eye(4)
    T[:3, :3] = so3_exp(xi[:3])
    T[:3, 3] = _left_jacobian(xi[:3]) @ xi[3:]
    return T


def se3_log(T: np.ndarray) -> np.ndarray:
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise ValueError(f"se3_log expects a 4x4 matrix, got shape {T.shape}")
    w = so3_log(T[:3, :3])
    v = np.linalg.solve(_left_jacobian(w), T[:3, 3])
    return np.concatenate([w, v])


def se3_inv(T: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    R = T[:3, :3]
    out[:3, :3] = R.T
    out[:3, 3] = -R.T @ T[:3, 3]
    return out


def project_to_rotation(M: np.ndarray) -> np.ndarray:
    """Closest rotation to a 3x3 matrix (SVD, reflection fixed)."""
    U, _, Vt = np.linalg.svd(np.asarray(M, dtype=np.float64))
    d = np.sign(np.linalg.det(U @ Vt)) or 1.0
    return U @ np.diag([1.0, 1.0, d]) @ Vt


def rotation_from_9d_np(m9: np.ndarray) -> np.ndarray:
    M = np.asarray(m9, dtype=np.float64).reshape(3, 3)
    M = M / np.linalg.norm(M, axis=1, keepdims=True)
    return project_to_rotation(M)


def weighted_kabsch(src: np.ndarray, dst: np.ndarray, w: np.ndarray = None) -> np.ndarray:
    """Rigid T (4x4) minimising sum_k w_k |T src_k - dst_k|^2, in float64."""
    src = np.asarray(src, dtype=np.float64)
    dst = np.asarray(dst, dtype=np.float64)
    if src.shape != dst.shape or src.ndim != 2 or src.shape[1] != 3:
        raise ValueError(f"weighted_kabsch needs two (K,3) arrays, got {src.shape} and {dst.shape}")
    w = np.ones(len(src)) if w is None else np.asarray(w, dtype=np.float64)
    ws = w.sum()
    T = np.eye(4)
    if len(src) == 0 or ws <= 0:
        return T
    cs = (w[:, None] * src).sum(0) / ws
    cd = (w[:, None] * dst).sum(0) / ws
    H = ((src - cs) * w[:, None]).T @ (dst - cd)
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    T[:3, :3] = R
    T[:3, 3] = cd - R @ cs
    return T


def random_rotation(rng: np.random.Generator, max_angle: float = np.pi) -> np.ndarray:
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    return so3_exp(axis * rng.uniform(0.0, max_angle))


# ----------------------------------------------------------------------------- torch
class _OrthoProjection(torch.autograd.Function):
    """R = U diag(1,1,det(U V^T)) V^T for M = U S V^T (batched [..., 3, 3], float64).

    Backward: with U' = U diag(1,1,d) and signed singular values sigma = (s1, s2, d s3),
    dR = U' Omega V^T, Omega_ij = (A_ij - A_ji) / (sigma_i + sigma_j), A = U'^T dM V. The
    denominators are sums, so near-rotations (all sigma ~ 1) are well conditioned; the generic
    SVD backward divides by s_i^2 - s_j^2 and returns NaN there.
    """

    @staticmethod
    def forward(ctx, M):
        U, S, Vh = torch.linalg.svd(M)
        d = torch.sign(torch.det(U @ Vh))
        d = torch.where(d == 0, torch.ones_like(d), d)
        ones = torch.ones_like(d)
        D = torch.stack([ones, ones, d], dim=-1)
        Up = U * D.unsqueeze(-2)
        sigma = S * D
        R = Up @ Vh
        ctx.save_for_backward(Up, sigma, Vh)
        return R

    @staticmethod
    def backward(ctx, G):
        Up, sigma, Vh = ctx.saved_tensors
        V = Vh.transpose(-1, -2)
        B = Up.transpose(-1, -2) @ G @ V
        denom = sigma.unsqueeze(-1) + sigma.unsqueeze(-2)
        # Exact only for denom != 0 (a degenerate M); keep the gradient finite there.
        denom = torch.where(denom.abs() < 1e-12, torch.full_like(denom, 1e-12), denom)
        C = (B - B.transpose(-1, -2)) / denom
        return Up @ C @ Vh


def rotation_from_9d(m9: torch.Tensor) -> torch.Tensor:
    """[..., 9] -> [..., 3, 3] float64: row-major reshape, L2-normalise rows, SVD projection."""
    if m9.shape[-1] != 9:
        raise ValueError(f"rotation_from_9d expects a last dimension of 9, got {tuple(m9.shape)}")
    M = m9.to(torch.float64).reshape(*m9.shape[:-1], 3, 3)
    M = M / M.norm(dim=-1, keepdim=True).clamp_min(1e-300)
    return _OrthoProjection.apply(M)


def relative_poses(R: torch.Tensor, t: torch.Tensor, i: torch.Tensor, j: torch.Tensor):
    """T_{i<-j} = T_i^-1 T_j for index tensors i, j: returns (R_ij [K,3,3], t_ij [K,3])."""
    Ri_t = R[i].transpose(-1, -2)
    Rij = Ri_t @ R[j]
    tij = (Ri_t @ (t[j] - t[i]).unsqueeze(-1)).squeeze(-1)
    return Rij, tij


def kabsch_torch(src: torch.Tensor, dst: torch.Tensor, w: torch.Tensor = None):
    """Batched-free rigid fit (R, t) with R src + t ~ dst for (K,3) tensors, float64 SVD."""
    src = src.to(torch.float64)
    dst = dst.to(torch.float64)
    w = torch.ones(src.shape[0], dtype=torch.float64, device=src.device) if w is None else w.to(torch.float64)
    ws = w.sum().clamp_min(1e-300)
    cs = (w[:, None] * src).sum(0) / ws
    cd = (w[:, None] * dst).sum(0) / ws
    H = ((src - cs) * w[:, None]).T @ (dst - cd)
    U, _, Vh = torch.linalg.svd(H)
    d = torch.sign(torch.det(Vh.T @ U.T))
    d = torch.where(d == 0, torch.ones_like(d), d)
    Dm = torch.diag(torch.stack([torch.ones_like(d), torch.ones_like(d), d]))
    R = Vh.T @ Dm @ U.T
    return R, cd - R @ cs
