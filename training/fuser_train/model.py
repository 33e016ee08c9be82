"""FUSER network in PyTorch, tensor for tensor as docs/MODEL_SPEC.md (module names = the
safetensors tensor names). Works on a ModelBatch of several sequences of different lengths:
the residual stream is packed (all tokens of all scans), and attention runs within each scan
(even blocks) or each sequence (odd blocks)."""
import math
from dataclasses import dataclass
from typing import Dict, List, Optional

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

from .batch import ModelBatch
from .config import ModelConfig
from .precision import Linear, bf16_enabled, bmm, matmul
from .se3 import rotation_from_9d
from .sparse import SparseConv

_HAS_SDPA = hasattr(F, "scaled_dot_product_attention")


# ----------------------------------------------------------------------------- encoder
class ConvBN(nn.Module):
    def __init__(self, cin, cout, eps):
        super().__init__()
        self.conv = SparseConv(cin, cout)
        self.bn = nn.BatchNorm1d(cout, eps=eps)

    def forward(self, x, kmap):
        return self.bn(self.conv(x, kmap))


class ResBlock(nn.Module):
    def __init__(self, c, eps):
        super().__init__()
        self.conv1 = SparseConv(c, c)
        self.bn1 = nn.BatchNorm1d(c, eps=eps)
        self.conv2 = SparseConv(c, c)
        self.bn2 = nn.BatchNorm1d(c, eps=eps)

    def forward(self, x, kmap):
        y = F.relu(self.bn1(self.conv1(x, kmap)))
        y = self.bn2(self.conv2(y, kmap))
        return F.relu(y + x)


class EncoderLevel(nn.Module):
    def __init__(self, cin, cout, eps):
        super().__init__()
        self.down = ConvBN(cin, cout, eps)
        self.res = ResBlock(cout, eps)


class Encoder(nn.Module):
    def __init__(self, cfg: ModelConfig):
        super().__init__()
        ch = cfg.enc_channels
        self.stem = ConvBN(cfg.in_channels, ch[0], cfg.bn_eps)
        self.levels = nn.ModuleList([EncoderLevel(ch[l], ch[l + 1], cfg.bn_eps) for l in range(len(ch) - 1)])

    def forward(self, feats, maps, trace=None):
        x = F.relu(self.stem(feats, maps.same[0]))
        if trace is not None:
            trace["encoder.stem"] = (x, maps.coords[0])
        for l, level in enumerate(self.levels):
            x = F.relu(level.down(x, maps.down[l]))
            x = level.res(x, maps.same[l + 1])
            if trace is not None:
                trace[f"encoder.level{l}"] = (x, maps.coords[l + 1])
        return x


# ----------------------------------------------------------------------------- attention
@dataclass
class GroupLayout:
    """Attention groups as consecutive ranges of the packed token order: group g owns tokens
    [sum(counts[:g]), sum(counts[:g+1])). Scans, and the sequences made of them, are packed
    contiguously, so both the per-scan and the per-sequence groups are ranges."""
    counts: List[int]


def make_layout(group_of_token: torch.Tensor, groups: int) -> GroupLayout:
    if group_of_token.numel() > 1 and bool((group_of_token[1:] < group_of_token[:-1]).any()):
        raise ValueError("attention groups must be consecutive ranges of the packed tokens")
    return GroupLayout(torch.bincount(group_of_token, minlength=groups).tolist())


# "groups": one product per group; no padding, so no quadratic waste when groups differ in length
# (2 to 12 scans per sequence), best on CPUs. "padded": one masked product over all groups padded
# to the longest; fewest kernels, best on GPUs. Same values either way.
ATTENTION_MODES = ("auto", "groups", "padded")
attention_mode = "auto"


def group_attention(q, k, v, layout: GroupLayout):
    """q, k, v packed [T, H, hd] -> packed [T, H*hd]; softmax(q k^T / sqrt(hd)) v within each group."""
    if attention_mode not in ATTENTION_MODES:
        raise ValueError(f"attention_mode must be one of {', '.join(ATTENTION_MODES)}, got '{attention_mode}'")
    mode = attention_mode if attention_mode != "auto" else ("padded" if q.is_cuda else "groups")
    if mode == "padded":
        return _padded_attention(q, k, v, layout)
    T, H, hd = q.shape
    outs = []
    for qg, kg, vg in zip(q.split(layout.counts), k.split(layout.counts), v.split(layout.counts)):
        if qg.shape[0] == 0:
            continue
        qh, kh, vh = qg.transpose(0, 1), kg.transpose(0, 1), vg.transpose(0, 1)  # [H, L, hd]
        if _HAS_SDPA and not bf16_enabled():
            o = F.scaled_dot_product_attention(qh, kh, vh)
        else:  # bf16 products: scores, softmax and output in float32 (precision.py)
            s = bmm(qh, kh.transpose(1, 2)).mul_(hd ** -0.5)
            o = bmm(torch.softmax(s, dim=-1), vh)
        outs.append(o.transpose(0, 1).reshape(qg.shape[0], H * hd))
    return torch.cat(outs, 0) if outs else q.new_zeros(0, H * hd)


def _padded_attention(q, k, v, layout: GroupLayout):
    T, H, hd = q.shape
    G, L = len(layout.counts), max(layout.counts, default=0)
    counts = torch.tensor(layout.counts, device=q.device)
    group = torch.repeat_interleave(torch.arange(G, device=q.device), counts)
    first = torch.cumsum(counts, 0) - counts
    flat = group * L + torch.arange(T, device=q.device) - first[group]
    valid = torch.zeros(G * L, dtype=torch.bool, device=q.device)
    valid[flat] = True
    valid = valid.view(G, L)

    def pad(a):
        return a.new_zeros(G * L, H, hd).index_copy(0, flat, a).view(G, L, H, hd).transpose(1, 2)  # [G, H, L, hd]

    qp, kp, vp = pad(q), pad(k), pad(v)
    keymask = valid | ~valid.any(dim=1, keepdim=True)  # empty groups: avoid NaN rows
    if _HAS_SDPA and not bf16_enabled():
        o = F.scaled_dot_product_attention(qp, kp, vp, attn_mask=keymask[:, None, None, :])
    else:
        s = matmul(qp, kp.transpose(-1, -2)).mul_(hd ** -0.5)
        s = s.masked_fill_(~keymask[:, None, None, :], float("-inf"))
        o = matmul(torch.softmax(s, dim=-1), vp)
    return o.transpose(1, 2).reshape(G * L, H * hd).index_select(0, flat)


class Attention(nn.Module):
    def __init__(self, dim, heads, qk_norm: bool, qk_eps: float):
        super().__init__()
        self.heads = heads
        self.qkv = Linear(dim, 3 * dim)
        if qk_norm:
            self.q_norm = nn.LayerNorm(dim // heads, eps=qk_eps)
            self.k_norm = nn.LayerNorm(dim // heads, eps=qk_eps)
        self.qk_norm = qk_norm
        self.proj = Linear(dim, dim)

    def forward(self, x, layout: GroupLayout):
        T, d = x.shape
        qkv = self.qkv(x).view(T, 3, self.heads, d // self.heads)
        q, k, v = qkv.unbind(1)
        if self.qk_norm:
            q, k = self.q_norm(q), self.k_norm(k)
        return self.proj(group_attention(q, k, v, layout))


class Mlp(nn.Module):
    def __init__(self, dim, hidden):
        super().__init__()
        self.fc1 = Linear(dim, hidden)
        self.fc2 = Linear(hidden, dim)

    def forward(self, x):
        return self.fc2(F.gelu(self.fc1(x)))


class LayerScale(nn.Module):
    def __init__(self, dim, init):
        super().__init__()
        self.gamma = nn.Parameter(torch.full((dim,), float(init)))

    def forward(self, x):
        return x * self.gamma


class DecoderBlock(nn.Module):
    """pi3 block: x += ls1(proj(attn(norm1(x + pe)))); x += ls2(fc2(GELU(fc1(norm2(x)))))."""

    def __init__(self, cfg: ModelConfig, ls_init: float):
        super().__init__()
        d = cfg.dim
        self.norm1 = nn.LayerNorm(d, eps=cfg.ln_eps)
        self.attn = Attention(d, cfg.heads, True, cfg.qk_ln_eps)
        self.ls1 = LayerScale(d, ls_init)
        self.norm2 = nn.LayerNorm(d, eps=cfg.ln_eps)
        self.mlp = Mlp(d, cfg.mlp_ratio * d)
        self.ls2 = LayerScale(d, ls_init)

    def forward(self, x, pe, layout):
        x = x + self.ls1(self.attn(self.norm1(x + pe), layout))
        return x + self.ls2(self.mlp(self.norm2(x)))


class HeadBlock(nn.Module):
    """Pose-head block: no q/k norm, no LayerScale, no PE."""

    def __init__(self, cfg: ModelConfig):
        super().__init__()
        d = cfg.dim
        self.norm1 = nn.LayerNorm(d, eps=cfg.ln_eps)
        self.attn = Attention(d, cfg.heads, False, cfg.qk_ln_eps)
        self.norm2 = nn.LayerNorm(d, eps=cfg.ln_eps)
        self.mlp = Mlp(d, cfg.mlp_ratio * d)

    def forward(self, x, layout):
        x = x + self.attn(self.norm1(x), layout)
        return x + self.mlp(self.norm2(x))


# ----------------------------------------------------------------------------- heads
class ResMlp(nn.Module):
    def __init__(self, d):
        super().__init__()
        self.fc1, self.fc2, self.fc3 = Linear(d, d), Linear(d, d), Linear(d, d)

    def forward(self, x):
        return x + self.fc3(F.relu(self.fc2(F.relu(self.fc1(F.relu(x))))))


class TwoLayer(nn.Module):
    def __init__(self, d):
        super().__init__()
        self.fc1, self.fc2 = Linear(d, d), Linear(d, d)

    def forward(self, x):
        return F.relu(self.fc2(F.relu(self.fc1(x))))


class PoseHead(nn.Module):
    def __init__(self, cfg: ModelConfig):
        super().__init__()
        d = cfg.dim
        self.proj_in = Linear(2 * d, d)
        self.blocks = nn.ModuleList([HeadBlock(cfg) for _ in range(cfg.head_blocks)])
        self.proj_mid = Linear(d, d)
        self.res = nn.ModuleList([ResMlp(d) for _ in range(cfg.head_res_blocks)])
        self.mlp = TwoLayer(d)
        self.fc_t = Linear(d, 3)
        self.fc_rot = Linear(d, 9)

    def forward(self, h, intra: GroupLayout, token_scan, is_sp, sp_count):
        h = self.proj_in(h)
        for blk in self.blocks:
            h = blk(h, intra)
        h = self.proj_mid(h)
        for r in self.res:
            h = r(h)
        S = sp_count.shape[0]
        w = is_sp.to(h.dtype).unsqueeze(1)
        g = h.new_zeros(S, h.shape[1]).index_add(0, token_scan, h * w)
        g = g / sp_count.clamp_min(1).to(h.dtype).unsqueeze(1)
        g = self.mlp(g)
        return g, self.fc_t(g), self.fc_rot(g)


class WorldHead(nn.Module):
    def __init__(self, cfg: ModelConfig):
        super().__init__()
        d = cfg.dim
        self.fc1 = Linear(2 * d, d)
        self.fc2 = Linear(d, d)
        self.fc3 = Linear(d, 4)

    def forward(self, h):
        return self.fc3(F.relu(self.fc2(F.relu(self.fc1(h)))))


def positional_encoding(pos: torch.Tensor, cfg: ModelConfig) -> torch.Tensor:
    """pos float32 [P, 3] -> float32 [P, d] (MODEL_SPEC section 3), computed in float64."""
    d, nf = cfg.dim, cfg.pe_frequencies
    k = torch.arange(nf, dtype=torch.float64, device=pos.device)
    if nf == 1:
        lam = torch.full((1,), cfg.pe_min_wavelength, dtype=torch.float64, device=pos.device)
    else:
        lam = cfg.pe_min_wavelength * (cfg.pe_max_wavelength / cfg.pe_min_wavelength) ** (k / (nf - 1))
    ph = 2.0 * math.pi * pos.to(torch.float64).unsqueeze(-1) / lam  # [P, 3, F]
    pe = torch.cat([torch.sin(ph), torch.cos(ph)], dim=-1).reshape(pos.shape[0], 6 * nf)
    out = torch.zeros(pos.shape[0], d, dtype=torch.float64, device=pos.device)
    out[:, : 6 * nf] = pe
    return out.to(torch.float32)


# ----------------------------------------------------------------------------- FUSER
class Fuser(nn.Module):
    def __init__(self, cfg: ModelConfig, ls_init: float = 0.1):
        super().__init__()
        cfg.validate()
        self.cfg = cfg
        d = cfg.dim
        self.encoder = Encoder(cfg)
        self.token_proj = Linear(cfg.enc_channels[-1], d)
        self.register_token = nn.Parameter(torch.randn(1, 1, cfg.registers, d) * 0.02)
        self.decoder = nn.ModuleList([DecoderBlock(cfg, ls_init) for _ in range(cfg.blocks)])
        self.pose_head = PoseHead(cfg)
        self.world_head = WorldHead(cfg) if cfg.world_head else None

    def forward(self, batch: ModelBatch, want_trace: bool = False) -> Dict[str, torch.Tensor]:
        cfg = self.cfg
        R, d, S = cfg.registers, cfg.dim, batch.num_scans
        dev = batch.feats.device
        enc_trace = {} if want_trace else None
        feats = self.encoder(batch.feats, batch.maps, enc_trace)
        sp_coords = batch.maps.coords[-1]               # [P, 4] sorted by scan
        sp_scan = sp_coords[:, 0]
        stride = cfg.final_stride
        sp_pos = ((sp_coords[:, 1:].to(torch.float64) + stride / 2.0) * cfg.voxel).to(torch.float32)

        # Packed token layout: per scan [R registers, P_s superpoints], scans in order.
        sp_count = torch.bincount(sp_scan, minlength=S)
        n_tok = sp_count + R
        scan_start = torch.cumsum(n_tok, 0) - n_tok
        sp_first = torch.cumsum(sp_count, 0) - sp_count
        P = sp_coords.shape[0]
        sp_rank = torch.arange(P, device=dev) - sp_first[sp_scan]
        sp_tok = scan_start[sp_scan] + R + sp_rank
        reg_scan = torch.arange(S, device=dev).repeat_interleave(R)
        reg_rank = torch.arange(R, device=dev).repeat(S)
        reg_tok = scan_start[reg_scan] + reg_rank
        T = int(n_tok.sum())
        token_scan = torch.empty(T, dtype=torch.int64, device=dev)
        token_scan[sp_tok] = sp_scan
        token_scan[reg_tok] = reg_scan
        is_sp = torch.zeros(T, dtype=torch.bool, device=dev)
        is_sp[sp_tok] = True

        token_seq = batch.scan_seq.to(dev)[token_scan]
        intra = make_layout(token_scan, S)
        cross = make_layout(token_seq, batch.num_seqs)

        x = feats.new_zeros(T, d)
        x = x.index_copy(0, sp_tok, self.token_proj(feats))
        x = x.index_copy(0, reg_tok, self.register_token.reshape(R, d).repeat(S, 1))
        pe = feats.new_zeros(T, d)
        pe[sp_tok] = positional_encoding(sp_pos, cfg)

        trace = {} if want_trace else None
        if want_trace:
            trace["tokens"], trace["pe"] = x, pe
        outs = []
        for i, blk in enumerate(self.decoder):
            x = blk(x, pe, intra if i % 2 == 0 else cross)
            outs.append(x)
            if want_trace:
                trace[f"decoder{i}"] = x
        h = torch.cat([outs[-2], outs[-1]], dim=1)
        g, t, m9 = self.pose_head(h, intra, token_scan, is_sp, sp_count)
        out = {"rot": rotation_from_9d(m9), "t": t, "m9": m9,
               "sp_pos": sp_pos, "sp_scan": sp_scan, "sp_count": sp_count}
        # Superpoint features after the last cross-scan block, for the training-only matching loss.
        last_cross = outs[-1] if (len(outs) - 1) % 2 == 1 else outs[-2]
        out["match_feat"] = last_cross.index_select(0, sp_tok)
        if self.world_head is not None:
            out["world"] = self.world_head(h.index_select(0, sp_tok))
        if want_trace:
            out["trace"] = self._per_scan_trace(batch, enc_trace, trace, g, out, sp_coords, token_scan)
        return out

    def _per_scan_trace(self, batch, enc_trace, trace, g, out, sp_coords, token_scan):
        """MODEL_SPEC section 8 names (scan index = global scan index in the batch)."""
        res = {}
        S = batch.num_scans
        vc = batch.maps.coords[0]
        for s in range(S):
            vm = vc[:, 0] == s
            res[f"scan{s}.voxel_coords"] = vc[vm, 1:].to(torch.int32)
            res[f"scan{s}.voxel_feats"] = batch.feats[vm]
            for name, (val, coords) in enc_trace.items():
                res[f"scan{s}.{name}"] = val[coords[:, 0] == s]
            spm = sp_coords[:, 0] == s
            res[f"scan{s}.superpoint_coords"] = sp_coords[spm, 1:].to(torch.int32)
            res[f"scan{s}.superpoint_pos"] = out["sp_pos"][spm]
            tm = token_scan == s
            for name, val in trace.items():
                res[f"scan{s}.{name}"] = val[tm]
            res[f"scan{s}.pose_feature"] = g[s]
            if "world" in out:
                res[f"scan{s}.world"] = out["world"][spm]
        res["poses"] = pose_matrices(out["rot"], out["t"]).to(torch.float32)
        if "world" in out:
            res["world_poses"] = world_poses(out).to(torch.float32)
        return {k: v.detach() for k, v in res.items()}


def pose_matrices(rot: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """[S,3,3], [S,3] -> float64 [S,4,4]."""
    S = rot.shape[0]
    T = torch.eye(4, dtype=torch.float64, device=rot.device).repeat(S, 1, 1)
    T[:, :3, :3] = rot.to(torch.float64)
    T[:, :3, 3] = t.to(torch.float64)
    return T


def world_poses(out: Dict[str, torch.Tensor]) -> torch.Tensor:
    """Per scan, weighted Kabsch (weights sigmoid(conf)) of superpoint positions onto X^ (float64)."""
    from .se3 import weighted_kabsch
    pos = out["sp_pos"].detach().cpu().numpy()
    world = out["world"].detach().cpu().to(torch.float64).numpy()
    scan = out["sp_scan"].cpu().numpy()
    S = out["rot"].shape[0]
    w = 1.0 / (1.0 + np.exp(-world[:, 3]))
    res = np.stack([weighted_kabsch(pos[scan == s], world[scan == s, :3], w[scan == s]) for s in range(S)])
    return torch.from_numpy(res)
