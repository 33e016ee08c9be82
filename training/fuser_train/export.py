"""Export a training checkpoint to a safetensors model file (DESIGN section 5).

  python3 -m fuser_train.export --ckpt C --out W.safetensors [--f16] [--role prior|surrogate]
"""
import argparse
from typing import Dict

import numpy as np
import torch

from .config import ModelConfig
from .model import Fuser
from .safetensors_io import load_file, save_file

ROLES = ("prior", "surrogate")


def state_to_arrays(model: Fuser, f16: bool = False) -> Dict[str, np.ndarray]:
    out = {}
    for name, t in model.state_dict().items():
        if name.endswith("num_batches_tracked"):
            continue
        a = t.detach().cpu().to(torch.float32).numpy()
        out[name] = a.astype(np.float16) if f16 else a
    return out


def save_model(model: Fuser, path: str, role: str = "prior", f16: bool = False) -> None:
    if role not in ROLES:
        raise ValueError(f"role must be 'prior' or 'surrogate', got '{role}'")
    save_file(state_to_arrays(model, f16), path,
              {"fuser_config": model.cfg.to_json(), "fuser_role": role})


def load_model(path: str, device: str = "cpu"):
    """safetensors -> (Fuser in eval mode, role). Every tensor name and shape is checked."""
    tensors, meta = load_file(path)
    if "fuser_config" not in meta:
        raise ValueError(f"{path}: no fuser_config in the safetensors metadata")
    cfg = ModelConfig.from_json(meta["fuser_config"])
    role = meta.get("fuser_role", "prior")
    if role not in ROLES:
        raise ValueError(f"{path}: fuser_role must be 'prior' or 'surrogate', got '{role}'")
    model = Fuser(cfg)
    load_arrays(model, tensors, path)
    return model.to(device).eval(), role


def load_arrays(model: Fuser, tensors: Dict[str, np.ndarray], where: str = "weights") -> None:
    state = model.state_dict()
    expected = {k for k in state if not k.endswith("num_batches_tracked")}
    missing = sorted(expected - set(tensors))
    extra = sorted(set(tensors) - expected)
    if missing:
        raise ValueError(f"{where}: missing tensor(s) {missing[:5]}{' ...' if len(missing) > 5 else ''}")
    if extra:
        raise ValueError(f"{where}: unexpected tensor(s) {extra[:5]}{' ...' if len(extra) > 5 else ''}")
    new = {}
    for k in expected:
        a = tensors[k]
        if tuple(a.shape) != tuple(state[k].shape):
            raise ValueError(f"{where}: tensor '{k}' has shape {list(a.shape)}, expected {list(state[k].shape)}")
        new[k] = torch.from_numpy(np.asarray(a, dtype=np.float32))
    for k in state:
        if k not in new:
            new[k] = state[k]
    model.load_state_dict(new)


def load_checkpoint_model(ckpt_path: str) -> Fuser:
    ck = torch.load(ckpt_path, map_location="cpu", weights_only=False)  # holds RNG state, args
    if not isinstance(ck, dict) or "model" not in ck or "config" not in ck:
        raise ValueError(f"{ckpt_path}: not a fuser_train checkpoint (needs 'model' and 'config')")
    model = Fuser(ModelConfig.from_dict(ck["config"]))
    model.load_state_dict(ck["model"])
    return model


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--ckpt", required=True, help="training checkpoint (.pt) written by fuser_train.train")
    ap.add_argument("--out", required=True, help="output .safetensors")
    ap.add_argument("--f16", action="store_true", help="store tensors as float16")
    ap.add_argument("--role", default="prior", choices=ROLES)
    a = ap.parse_args(argv)
    model = load_checkpoint_model(a.ckpt)
    save_model(model, a.out, a.role, a.f16)
    n = sum(v.size for v in state_to_arrays(model).values())
    print(f"wrote {a.out}: config {model.cfg.name}, {n} values, {'F16' if a.f16 else 'F32'}, role {a.role}")


if __name__ == "__main__":
    main()
