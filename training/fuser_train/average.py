"""Average the weights of several model files of one lineage (a "model soup").

Fine-tunes that start from the same weights stay in one basin of the loss, so the mean of their
weights is a model too, often better than each of them. The files must share the config and role.

  python3 -m fuser_train.average --out W.safetensors [--f16] A.safetensors B.safetensors ...
"""
import argparse
from typing import List

import torch

from .export import load_model, save_model


def average_models(paths: List[str]):
    """Model files -> (Fuser holding the mean of their weights, role)."""
    if len(paths) < 2:
        raise ValueError(f"averaging needs at least two model files, got {len(paths)}")
    first, role = load_model(paths[0])
    config = first.cfg.to_json()
    total = {k: v.to(torch.float64) for k, v in first.state_dict().items()
             if not k.endswith("num_batches_tracked")}
    for path in paths[1:]:
        model, r = load_model(path)
        if model.cfg.to_json() != config:
            raise ValueError(f"{path}: config differs from {paths[0]}'s; only one lineage can be averaged")
        if r != role:
            raise ValueError(f"{path}: role '{r}' differs from {paths[0]}'s '{role}'")
        for k, v in model.state_dict().items():
            if k in total:
                total[k] += v.to(torch.float64)
    state = first.state_dict()
    for k, v in total.items():
        state[k] = (v / len(paths)).to(state[k].dtype)
    first.load_state_dict(state)
    return first, role


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("inputs", nargs="+", help="model files (.safetensors) to average")
    ap.add_argument("--out", required=True, help="output .safetensors")
    ap.add_argument("--f16", action="store_true", help="store tensors as float16")
    a = ap.parse_args(argv)
    model, role = average_models(a.inputs)
    save_model(model, a.out, role, a.f16)
    print(f"wrote {a.out}: mean of {len(a.inputs)} files, config {model.cfg.name}, role {role}, "
          f"{'F16' if a.f16 else 'F32'}")


if __name__ == "__main__":
    main()
