"""Inference on whole sequences and validation RR on held-out synthetic seeds and real folders."""
import os
from typing import Dict, List, Optional, Tuple

import numpy as np
import torch

from .batch import make_batch, voxelize_scans
from .metrics import pooled_metrics
from .model import Fuser, pose_matrices, world_poses


@torch.no_grad()
def predict_scans(model: Fuser, scans, device="cpu") -> Dict[str, np.ndarray]:
    """scans: voxelised scans of one sequence. Returns {'pose': (N,4,4)[, 'world': (N,4,4)]}."""
    model.eval()
    batch = make_batch([scans], model.cfg.levels).to(device)
    out = model(batch)
    res = {"pose": pose_matrices(out["rot"], out["t"]).cpu().numpy()}
    if "world" in out:
        res["world"] = world_poses(out).numpy()
    return res


def predict_sequence(model: Fuser, clouds, device="cpu") -> Dict[str, np.ndarray]:
    return predict_scans(model, voxelize_scans(clouds, model.cfg.voxel), device)


def real_folders(data_dir: Optional[str]) -> List[str]:
    if not data_dir or not os.path.isdir(data_dir):
        return []
    return sorted(os.path.join(data_dir, d) for d in os.listdir(data_dir)
                  if os.path.isfile(os.path.join(data_dir, d, "poses.txt")))


class Validator:
    """Fixed validation sets, voxelised once: synthetic seeds + real folders."""

    def __init__(self, gen, cfg, num_seeds: int, num_scans: int, data_dir: Optional[str], seed: int):
        self.sets: Dict[str, List[Tuple[list, np.ndarray]]] = {}
        if num_seeds > 0:
            seqs = [gen(seed + k, num_scans) for k in range(num_seeds)]
            self.sets["synthetic"] = [(voxelize_scans(s.clouds, cfg.voxel), s.poses) for s in seqs]
        for folder in real_folders(data_dir):
            from .data import load_folder
            s = load_folder(folder)
            self.sets[os.path.basename(folder)] = [(voxelize_scans(s.clouds, cfg.voxel), s.poses)]
        # The identity-pose baseline of every set: a model's RR only means something above it.
        self.identity = {}
        for name, seqs in self.sets.items():
            m = pooled_metrics([(np.repeat(np.eye(4)[None], len(gt), 0), gt) for _, gt in seqs])
            self.identity[name] = {k: m.get(k, float("nan")) for k in ("RR", "RE_median", "TE_median")}

    def run(self, model: Fuser, device="cpu") -> Dict[str, Dict[str, float]]:
        res = {}
        for name, seqs in self.sets.items():
            preds = [(predict_scans(model, scans, device), gt) for scans, gt in seqs]
            m = pooled_metrics([(p["pose"], gt) for p, gt in preds])
            if all("world" in p for p, _ in preds):
                w = pooled_metrics([(p["world"], gt) for p, gt in preds])
                m["world_RR"] = w.get("RR", float("nan"))
                m["world_RE_median"] = w.get("RE_median", float("nan"))
            m.update({f"identity_{k}": v for k, v in self.identity[name].items()})
            res[name] = m
        return res


def format_validation(step: int, val: Dict[str, Dict[str, float]]) -> str:
    """One console line: RR and median TE of every set against its identity baseline. On
    consecutive real frames identity is already registered (RR 100%), so TE shows the drift."""
    def cell(name, m):
        nan = float("nan")
        return (f"{name} RR {m.get('RR', nan):.1f} (identity {m.get('identity_RR', nan):.1f}) "
                f"TE {100 * m.get('TE_median', nan):.1f} cm (identity {100 * m.get('identity_TE_median', nan):.1f})")
    return f"val step {step}: " + ", ".join(cell(k, v) for k, v in val.items())
