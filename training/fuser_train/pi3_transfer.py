"""Initialise the FUSER aggregator from a pi3 checkpoint (DESIGN section 5).

pi3 keys `decoder.{i}.{norm1,attn.qkv,attn.q_norm,attn.k_norm,attn.proj,ls1.gamma,norm2,
mlp.fc1,mlp.fc2,ls2.gamma}.*` (i < L) and `register_token` [1,1,R,d] map one-to-one onto ours."""
from typing import Dict, List

import numpy as np
import torch

from .model import Fuser
from .safetensors_io import load_file

BLOCK_KEYS = ("norm1.weight", "norm1.bias", "attn.qkv.weight", "attn.qkv.bias",
              "attn.q_norm.weight", "attn.q_norm.bias", "attn.k_norm.weight", "attn.k_norm.bias",
              "attn.proj.weight", "attn.proj.bias", "ls1.gamma", "norm2.weight", "norm2.bias",
              "mlp.fc1.weight", "mlp.fc1.bias", "mlp.fc2.weight", "mlp.fc2.bias", "ls2.gamma")


def pi3_key_map(blocks: int) -> Dict[str, str]:
    """pi3 key -> FUSER key (identical names, only the first L decoder blocks)."""
    m = {f"decoder.{i}.{k}": f"decoder.{i}.{k}" for i in range(blocks) for k in BLOCK_KEYS}
    m["register_token"] = "register_token"
    return m


def init_from_pi3(model: Fuser, tensors: Dict[str, np.ndarray]) -> List[str]:
    """Copies the mapped tensors into the model; returns the FUSER keys written. A missing
    key or a shape mismatch is a ValueError naming it."""
    state = model.state_dict()
    done = []
    with torch.no_grad():
        for src, dst in pi3_key_map(model.cfg.blocks).items():
            if src not in tensors:
                raise ValueError(f"pi3 checkpoint lacks '{src}'")
            a = np.asarray(tensors[src], dtype=np.float32)
            if tuple(a.shape) != tuple(state[dst].shape):
                raise ValueError(f"pi3 tensor '{src}' has shape {list(a.shape)}, the model expects "
                                 f"{list(state[dst].shape)} (config dim/heads/registers must match pi3)")
            state[dst].copy_(torch.from_numpy(a))
            done.append(dst)
    return done


def init_from_pi3_file(model: Fuser, path: str) -> List[str]:
    tensors, _ = load_file(path)
    return init_from_pi3(model, tensors)
