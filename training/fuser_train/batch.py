"""Model input for a minibatch of sequences: every scan voxelised (MODEL_SPEC section 1), all
scans stacked with a scan index in the coordinates, and the encoder's kernel maps."""
from dataclasses import dataclass
from typing import List, Sequence as Seq

import numpy as np
import torch

from .sparse import EncoderMaps, build_encoder_maps, voxelize


@dataclass
class ModelBatch:
    feats: torch.Tensor        # float32 [V, 4]   input voxel features [1, x, y, z]
    maps: EncoderMaps          # coords[0] = int64 [V, 4] (scan, x, y, z)
    scan_seq: torch.Tensor     # int64 [S]        sequence index of every scan (non-decreasing)
    num_seqs: int

    @property
    def num_scans(self) -> int:
        return int(self.scan_seq.shape[0])

    def to(self, device) -> "ModelBatch":
        return ModelBatch(self.feats.to(device), self.maps.to(device), self.scan_seq.to(device), self.num_seqs)


@dataclass
class VoxelScan:
    coords: np.ndarray  # int32 [V, 3]
    feats: np.ndarray   # float32 [V, 4]


def voxelize_scans(clouds: Seq[np.ndarray], voxel: float) -> List[VoxelScan]:
    return [VoxelScan(*voxelize(c, voxel)) for c in clouds]


def make_batch(sequences: Seq[Seq[VoxelScan]], levels: int) -> ModelBatch:
    """sequences: per sequence, its voxelised scans in scan order."""
    if len(sequences) == 0:
        raise ValueError("make_batch needs at least one sequence")
    coords, feats, scan_seq = [], [], []
    s = 0
    for b, seq in enumerate(sequences):
        if len(seq) == 0:
            raise ValueError(f"sequence {b} has no scans")
        for scan in seq:
            c = np.empty((len(scan.coords), 4), np.int64)
            c[:, 0] = s
            c[:, 1:] = scan.coords
            coords.append(c)
            feats.append(scan.feats)
            scan_seq.append(b)
            s += 1
    coords_t = torch.from_numpy(np.concatenate(coords, 0))
    maps = build_encoder_maps(coords_t, levels)
    return ModelBatch(torch.from_numpy(np.concatenate(feats, 0)), maps,
                      torch.tensor(scan_seq, dtype=torch.int64), len(sequences))


def batch_from_clouds(sequences: Seq[Seq[np.ndarray]], voxel: float, levels: int) -> ModelBatch:
    return make_batch([voxelize_scans(seq, voxel) for seq in sequences], levels)
