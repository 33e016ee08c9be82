"""Training data pipeline: sequences -> augmented, voxelised minibatches (ModelBatch, Targets).

Sequences come from a generator `gen(seed, num_scans) -> data.Sequence` (synth.generate_sequence
by default), either fresh every time or from a fixed pool of long sequences that is sampled in
windows of consecutive scans. Augmentation keeps the world fixed: each scan's points get a random
rigid A_i and its GT pose becomes T_i A_i^-1; then one random global transform W of the world
(T_i <- W T_i; the losses are gauge-invariant, so this only guards against gauge leaks)."""
from dataclasses import dataclass
from typing import Callable, List, Optional

import numpy as np
import torch

from .batch import ModelBatch, VoxelScan, make_batch, voxelize
from .losses import Targets, make_targets
from .se3 import random_rotation, se3_inv


@dataclass
class AugmentSettings:
    scan_rot_deg: float = 20.0     # max angle of the per-scan random rotation (random axis)
    scan_trans_m: float = 0.5      # per-scan random translation, uniform in [-x, x]^3
    world_rot_deg: float = 180.0
    world_trans_m: float = 5.0


def augment(clouds, poses, rng: np.random.Generator, aug: AugmentSettings):
    out_c, out_p = [], []
    W = np.eye(4)
    W[:3, :3] = random_rotation(rng, np.radians(aug.world_rot_deg))
    W[:3, 3] = rng.uniform(-aug.world_trans_m, aug.world_trans_m, 3)
    for c, T in zip(clouds, poses):
        A = np.eye(4)
        A[:3, :3] = random_rotation(rng, np.radians(aug.scan_rot_deg))
        A[:3, 3] = rng.uniform(-aug.scan_trans_m, aug.scan_trans_m, 3)
        p = np.asarray(c, np.float64)
        out_c.append((p @ A[:3, :3].T + A[:3, 3]).astype(np.float32))
        out_p.append(W @ T @ se3_inv(A))
    return out_c, np.stack(out_p)


@dataclass
class PreparedSequence:
    scans: List[VoxelScan]
    poses: np.ndarray  # (n, 4, 4)


def prepare_sequence(clouds, poses, voxel: float, rng: Optional[np.random.Generator],
                     aug: Optional[AugmentSettings]) -> PreparedSequence:
    if rng is not None and aug is not None:
        clouds, poses = augment(clouds, poses, rng, aug)
    return PreparedSequence([VoxelScan(*voxelize(c, voxel)) for c in clouds], np.asarray(poses, np.float64))


def collate(seqs: List[PreparedSequence], levels: int, seed: int = 0, max_points: int = 1024):
    batch = make_batch([s.scans for s in seqs], levels)
    scan_seq = [b for b, s in enumerate(seqs) for _ in s.scans]
    tg = make_targets([s.poses for s in seqs], [[v.feats[:, 1:] for v in s.scans] for s in seqs],
                      scan_seq, max_points, seed)
    return batch, tg


class SequenceSource:
    """Draws training sequences as windows of consecutive scans from a pool of long sequences.

    refresh = 0: a fixed pool of pool_size sequences generated up front (pool_size = 0: a fresh
    generator call for every draw). refresh = R > 0: the pool starts empty, and every R-th draw
    (and every draw while the pool is smaller than min_pool) generates a new sequence, which
    replaces the oldest once the pool is full. That amortises slow generation over many steps."""

    def __init__(self, gen: Callable, max_scans: int, pool_size: int = 0, seed: int = 0,
                 min_scans: int = 2, refresh: int = 0, min_pool: int = 4):
        if max_scans < 2 or min_scans < 2 or min_scans > max_scans:
            raise ValueError(f"need 2 <= min_scans <= max_scans, got {min_scans}, {max_scans}")
        if pool_size < 0 or refresh < 0:
            raise ValueError("pool size and refresh interval must be >= 0")
        self.gen, self.max_scans, self.min_scans, self.seed = gen, max_scans, min_scans, seed
        self.pool_size, self.refresh, self.min_pool = pool_size, refresh, min(min_pool, max(pool_size, 1))
        self.counter = 0   # generator calls so far (the next seed)
        self.draws = 0
        self.pool = []
        if pool_size > 0 and refresh == 0:
            self.pool = [self._generate() for _ in range(pool_size)]

    def _generate(self):
        seq = self.gen(self.seed + 1_000_003 * (1 + self.counter), self.max_scans)
        self.counter += 1
        return seq

    def draw(self, rng: np.random.Generator, n: int):
        self.draws += 1
        if self.pool_size == 0:
            seq = self._generate()
        else:
            if self.refresh > 0 and (len(self.pool) < self.min_pool or self.draws % self.refresh == 0):
                self.pool.append(self._generate())
                if len(self.pool) > self.pool_size:
                    self.pool.pop(0)
            seq = self.pool[int(rng.integers(len(self.pool)))]
        n = min(n, len(seq))
        start = int(rng.integers(len(seq) - n + 1))
        idx = list(range(start, start + n))
        return [seq.clouds[k] for k in idx], seq.poses[idx]


# Worker w generates sequences from seeds offset by w * this: without it every worker's copy of the
# source would generate the same pool. Worker 0 keeps the seeds of the inline (workers = 0) stream.
WORKER_SEED_STRIDE = 7919


class BatchStream(torch.utils.data.IterableDataset):
    """Endless minibatches; with a DataLoader worker this runs beside the training step."""

    def __init__(self, source: SequenceSource, batch_seqs: int, voxel: float, levels: int,
                 aug: Optional[AugmentSettings], seed: int):
        super().__init__()
        self.source, self.batch_seqs, self.voxel, self.levels = source, batch_seqs, voxel, levels
        self.aug, self.seed = aug, seed
        self.rng = np.random.default_rng(seed)

    def next_batch(self):
        rng = self.rng
        n = int(rng.integers(self.source.min_scans, self.source.max_scans + 1))  # one length per step
        seqs = []
        for _ in range(self.batch_seqs):
            clouds, poses = self.source.draw(rng, n)
            seqs.append(prepare_sequence(clouds, poses, self.voxel, rng, self.aug))
        return collate(seqs, self.levels, seed=int(rng.integers(2**31)))

    def __iter__(self):
        info = torch.utils.data.get_worker_info()
        if info is not None:  # a worker: its own stream and sequences, decorrelated from the others
            self.rng = np.random.default_rng([self.seed, info.id + 1])
            self.source.seed += WORKER_SEED_STRIDE * info.id
        while True:
            yield self.next_batch()
