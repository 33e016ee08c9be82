"""Matrix products in bfloat16 for training on CPUs that multiply bfloat16 natively.

FUSER's training step is matrix products (Linear layers, attention, the sparse convolution's
per-offset products). On a CPU with AVX512-BF16 or AMX, oneDNN runs them in bfloat16 much faster
than float32 (session 42, `small` on the 2-core AMD EPYC with cpu_env.sh's OpenBLAS: a 150-step
run 2.76x faster, the same losses; bench/results/2026-12-24-session42). Only the products go to
bfloat16, with float32 results: parameters, optimiser state, LayerNorm, softmax, losses and the
gradients they feed back stay float32 (the standard mixed-precision recipe, without loss scaling:
bfloat16 has float32's exponent range). torch.autocast cannot be used instead: in torch 1.13 its
CPU LayerNorm refuses a bfloat16 input with float32 weights.

Off by default, so float32 training, inference, export and the C++ parity test are unchanged;
`train --bf16` / `train_surrogate --bf16` turn it on (a CPU without native bfloat16 would emulate it,
slower than float32).
"""
import contextlib

import torch
import torch.nn as nn
import torch.nn.functional as F

_bf16 = False


def bf16_enabled() -> bool:
    return _bf16


def set_bf16(on: bool) -> None:
    global _bf16
    _bf16 = bool(on)


@contextlib.contextmanager
def bf16_products(on: bool = True):
    """Matrix products in bfloat16 inside the block (restores the previous setting)."""
    before = _bf16
    set_bf16(on)
    try:
        yield
    finally:
        set_bf16(before)


def cpu_has_native_bf16() -> bool:
    """Whether this CPU multiplies bfloat16 in hardware (Linux /proc/cpuinfo flags)."""
    try:
        with open("/proc/cpuinfo") as f:
            flags = f.read()
    except OSError:
        return False
    return "avx512_bf16" in flags or "amx_bf16" in flags


def matmul(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """a @ b; in bfloat16 (result in a's dtype) when enabled."""
    if not _bf16:
        return a @ b
    return (a.bfloat16() @ b.bfloat16()).to(a.dtype)


def bmm(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    if not _bf16:
        return torch.bmm(a, b)
    return torch.bmm(a.bfloat16(), b.bfloat16()).to(a.dtype)


class Linear(nn.Linear):
    """nn.Linear (same parameters and state-dict keys) whose product follows bf16_enabled()."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if not _bf16:
            return F.linear(x, self.weight, self.bias)
        bias = None if self.bias is None else self.bias.bfloat16()
        return F.linear(x.bfloat16(), self.weight.bfloat16(), bias).to(x.dtype)
