"""Sparse voxel tensors in plain PyTorch (MODEL_SPEC sections 1-2, MinkowskiEngine semantics).

Coordinates carry a leading batch index (one index per scan of the whole minibatch), so many
scans go through the encoder at once; they are kept sorted lexicographically by (b, x, y, z),
which per scan is the spec's voxel order. Neighbour lookup hashes integer coordinates into
int64 keys and finds them with sort + searchsorted.
"""
from dataclasses import dataclass
from typing import List, Tuple

import numpy as np
import torch
import torch.nn as nn

from .precision import bf16_enabled, matmul

# Offset index k = (dx+1) + 3*(dy+1) + 9*(dz+1): x fastest, 13 = centre.
KERNEL_OFFSETS = np.array([[dx, dy, dz] for dz in (-1, 0, 1) for dy in (-1, 0, 1) for dx in (-1, 0, 1)],
                          dtype=np.int64)
CENTRE = 13


def voxelize(points: np.ndarray, voxel: float) -> Tuple[np.ndarray, np.ndarray]:
    """(M,3) points -> voxel coords int32 [V,3] (lexicographically sorted) and feats float32
    [V,4] = [1, mean x, mean y, mean z] (mean in float64)."""
    pts = np.asarray(points)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"voxelize expects points of shape (M, 3), got {pts.shape}")
    if not (voxel > 0):
        raise ValueError(f"voxel size must be > 0, got {voxel}")
    pts = pts.astype(np.float64)
    pts = pts[np.isfinite(pts).all(axis=1)]
    if len(pts) == 0:
        return np.zeros((0, 3), np.int32), np.zeros((0, 4), np.float32)
    c = np.floor(pts / float(voxel))
    if np.abs(c).max() >= 2**31 - 1:
        raise ValueError("voxel coordinates overflow int32 (points too far away for this voxel size)")
    c = c.astype(np.int64)
    order = np.lexsort((c[:, 2], c[:, 1], c[:, 0]))
    c = c[order]
    pts = pts[order]
    new = np.ones(len(c), dtype=bool)
    new[1:] = np.any(c[1:] != c[:-1], axis=1)
    starts = np.flatnonzero(new)
    counts = np.diff(np.append(starts, len(c)))
    sums = np.add.reduceat(pts, starts, axis=0)
    feats = np.empty((len(starts), 4), np.float32)
    feats[:, 0] = 1.0
    feats[:, 1:] = (sums / counts[:, None]).astype(np.float32)
    return c[starts].astype(np.int32), feats


class CoordHash:
    """Injective int64 keys for (b, x, y, z) within a padded bounding box; key order equals
    lexicographic order, so sorted coordinates have sorted keys."""

    def __init__(self, coords: torch.Tensor, margin: int):
        xyz = coords[:, 1:]
        self.origin = xyz.min(0).values - margin
        self.extent = xyz.max(0).values - self.origin + margin + 1
        nb = int(coords[:, 0].max()) + 1
        total = float(nb)
        for e in self.extent.tolist():
            total *= float(e)
        if total >= 2.0**62:
            raise ValueError("scan extent too large for the coordinate hash (int64 keys)")

    def keys(self, coords: torch.Tensor) -> torch.Tensor:
        r = coords[:, 1:] - self.origin
        ex, ey, ez = self.extent[0], self.extent[1], self.extent[2]
        return ((coords[:, 0] * ex + r[:, 0]) * ey + r[:, 1]) * ez + r[:, 2]

    def decode(self, keys: torch.Tensor) -> torch.Tensor:
        ex, ey, ez = self.extent[0], self.extent[1], self.extent[2]
        z = keys % ez
        rest = keys // ez
        y = rest % ey
        rest = rest // ey
        x = rest % ex
        b = rest // ex
        return torch.stack([b, x + self.origin[0], y + self.origin[1], z + self.origin[2]], dim=1)


def _lookup(sorted_keys: torch.Tensor, query: torch.Tensor):
    """Index of each query key in sorted_keys and a found mask."""
    if sorted_keys.numel() == 0:
        return torch.zeros_like(query), torch.zeros_like(query, dtype=torch.bool)
    idx = torch.searchsorted(sorted_keys, query).clamp_max(sorted_keys.numel() - 1)
    return idx, sorted_keys[idx] == query


@dataclass
class KernelMap:
    """Neighbours of one convolution. nbr[o, k] = input row read by output o at offset k, or
    n_in (an appended zero row) where that neighbour does not exist. rows_in / rows_out: the
    existing (input, output) pairs, grouped by offset; offset k owns entries
    bounds[k]:bounds[k+1]."""
    nbr: torch.Tensor
    rows_in: torch.Tensor
    rows_out: torch.Tensor
    bounds: List[int]

    @property
    def n_out(self) -> int:
        return int(self.nbr.shape[0])

    def to(self, device) -> "KernelMap":
        return KernelMap(self.nbr.to(device), self.rows_in.to(device), self.rows_out.to(device), self.bounds)


@dataclass
class EncoderMaps:
    """Coordinates of every encoder stride and the kernel maps of its convolutions."""
    coords: List[torch.Tensor]     # coords[l]: int64 [V_l, 4] at tensor stride 2^l
    same: List[KernelMap]          # same[l]: stride-1 conv at stride 2^l
    down: List[KernelMap]          # down[l]: stride-2 conv from stride 2^l to 2^(l+1)

    def to(self, device) -> "EncoderMaps":
        return EncoderMaps([c.to(device) for c in self.coords], [k.to(device) for k in self.same],
                           [k.to(device) for k in self.down])


def build_encoder_maps(coords: torch.Tensor, levels: int) -> EncoderMaps:
    """coords: int64 [V, 4] (b, x, y, z) sorted lexicographically, unique, stride 1."""
    if coords.ndim != 2 or coords.shape[1] != 4:
        raise ValueError(f"coords must have shape (V, 4) [b, x, y, z], got {tuple(coords.shape)}")
    coords = coords.to(torch.int64)
    offsets = torch.from_numpy(KERNEL_OFFSETS).to(coords.device)
    S = 1 << levels
    if coords.shape[0] == 0:
        e = torch.zeros(0, dtype=torch.int64)
        empty = KernelMap(torch.zeros(0, 27, dtype=torch.int64), e, e, [0] * 28)
        return EncoderMaps([coords] * (levels + 1), [empty] * (levels + 1), [empty] * levels)
    h = CoordHash(coords, margin=2 * S)
    all_coords, same, down = [coords], [], []
    for level in range(levels + 1):
        s = 1 << level
        cur = all_coords[-1]
        keys = h.keys(cur)
        same.append(_kernel_map(h, keys, cur, offsets * s))
        if level == levels:
            break
        s_out = 2 * s
        parent = cur.clone()
        parent[:, 1:] = torch.div(cur[:, 1:], s_out, rounding_mode="floor") * s_out
        out_keys = torch.unique(h.keys(parent), sorted=True)
        out = h.decode(out_keys)
        down.append(_kernel_map(h, keys, out, offsets * s))
        all_coords.append(out)
    return EncoderMaps(all_coords, same, down)


def _kernel_map(h: CoordHash, in_keys: torch.Tensor, out_coords: torch.Tensor, offsets: torch.Tensor) -> KernelMap:
    n_in = in_keys.numel()
    nbr = torch.empty(out_coords.shape[0], 27, dtype=torch.int64, device=out_coords.device)
    for k in range(27):
        q = out_coords.clone()
        q[:, 1:] += offsets[k]
        idx, found = _lookup(in_keys, h.keys(q))
        nbr[:, k] = torch.where(found, idx, torch.full_like(idx, n_in))
    ins, outs, bounds = [], [], [0]
    for k in range(27):
        rows_out = torch.nonzero(nbr[:, k] < n_in, as_tuple=False).squeeze(1)
        ins.append(nbr[rows_out, k])
        outs.append(rows_out)
        bounds.append(bounds[-1] + rows_out.numel())
    return KernelMap(nbr, torch.cat(ins), torch.cat(outs), bounds)


# "gather": one gather of all 27 neighbours ([n_out, 27*Cin], zeros where missing) and one
# matrix product; fewest kernels, best on GPUs. "offsets": one product per offset over the
# neighbours that exist (surface data fills ~1/3 of the 27), least arithmetic, best on CPUs.
CONV_MODES = ("auto", "gather", "offsets")
conv_mode = "auto"


class SparseConv(nn.Module):
    """3x3x3 sparse convolution without bias; weight [27, Cin, Cout] (MODEL_SPEC layout)."""

    def __init__(self, cin: int, cout: int):
        super().__init__()
        self.weight = nn.Parameter(torch.randn(27, cin, cout) * np.sqrt(2.0 / (27 * cin)))

    def forward(self, x: torch.Tensor, kmap: KernelMap) -> torch.Tensor:
        W = self.weight
        cin, cout = W.shape[1], W.shape[2]
        if x.shape[1] != cin:
            raise ValueError(f"sparse conv expects {cin} input channels, got {x.shape[1]}")
        mode = conv_mode if conv_mode != "auto" else ("gather" if x.is_cuda else "offsets")
        if mode == "gather":
            xp = torch.cat([x, x.new_zeros(1, cin)], 0)
            cols = xp.index_select(0, kmap.nbr.reshape(-1)).view(kmap.n_out, 27 * cin)
            return matmul(cols, W.reshape(27 * cin, cout))
        # One gather and one scatter for all offsets: per-offset gathers would each cost a
        # full-size zero-fill and add of the input gradient in the backward pass.
        # split/unbind (not slicing/indexing): their backward concatenates instead of zero-filling
        # and adding a full-size gradient per offset.
        xg = x.index_select(0, kmap.rows_in)
        if bf16_enabled():  # cast once, not per offset (precision.py)
            xg, W = xg.bfloat16(), W.bfloat16()
        b = kmap.bounds
        chunks = torch.split(xg, [b[k + 1] - b[k] for k in range(27)], 0)
        parts = [c @ w for c, w in zip(chunks, W.unbind(0)) if c.shape[0] > 0]
        out = x.new_zeros(kmap.n_out, cout)
        if parts:
            out.index_add_(0, kmap.rows_out, torch.cat(parts, 0).to(x.dtype))
        return out
