"""Train the FUSER-DF surrogate denoiser (DESIGN section 4).

  PYTHONPATH=training python3 -m fuser_train.train_surrogate --prior prior.safetensors \
      --run training/runs/s1 --minutes 60 [--resume] [--out surrogate.safetensors] [train.py options]

--init-weights S starts a new run from an exported surrogate S instead of the prior (a fresh
optimiser): how training continues in a checkout that has the shipped file but not the run.

The surrogate has the prior's architecture and starts from its weights. Each training sequence
goes through the frozen prior (pose head, on the raw scans); the forward process of
fuser_train.diffusion then draws t in 1..--train-steps, the noisy state T_t around the prior's
canonical gauge and the residual target T0 T_t^-1; the scans moved by T_t (re-voxelised by the
batch pipeline) and the residual poses form an ordinary FUSER training sequence, so the trainer,
losses, checkpoints and resume of fuser_train.train are used unchanged. The run starts as a
step-0 checkpoint holding the prior's weights; the result is exported with fuser_role = surrogate.

The per-scan augmentation of train.py would move the scans off the diffusion state, so it is
off here; the prior runs on the CPU inside the data pipeline (a DataLoader worker by default).
Sequences are drawn fresh (--pool 0): a pooled long sequence would fix one t and one noise draw
for all its windows, and a window does not sit in its own prior's canonical gauge.
"""
import argparse
import sys
from pathlib import Path
from typing import Callable, Optional

import numpy as np
import torch

from . import diffusion
from .data import Sequence
from .export import load_checkpoint_model, load_model, save_model
from .model import Fuser
from .precision import bf16_products
from .synth import settings_generator
from .train import build_parser, save_checkpoint, train
from .validate import predict_sequence


def load_prior(path: str) -> Fuser:
    """A prior from a model file (.safetensors, role must be 'prior') or a train.py checkpoint."""
    p = Path(path)
    if not p.is_file():
        raise ValueError(f"--prior: no such file {path}")
    if p.suffix == ".safetensors":
        model, role = load_model(str(p))
        if role != "prior":
            raise ValueError(f"--prior: {path} has fuser_role '{role}', expected 'prior'")
    else:
        model = load_checkpoint_model(str(p))
    model.eval()
    for q in model.parameters():
        q.requires_grad_(False)
    return model


class SurrogateSequences:
    """gen(seed, n) -> the surrogate's training sequence: moved scans, residual target poses.

    Deterministic in seed: the forward process draws from its own stream seeded by it."""

    def __init__(self, base: Callable, prior: Fuser, train_steps: int = diffusion.TRAIN_STEPS,
                 gamma: float = diffusion.GAMMA):
        self.base, self.prior, self.gamma = base, prior, gamma
        self.schedule = diffusion.cosine_schedule(train_steps)

    def __call__(self, seed: int, n: int) -> Sequence:
        seq = self.base(seed, n)
        # The frozen prior in float32 as the engine runs it, also under --bf16 (workers 0: in-process).
        with torch.no_grad(), bf16_products(False):
            prior_poses = predict_sequence(self.prior, seq.clouds)["pose"]
        rng = np.random.default_rng([int(seed), 0x5D1FF])
        ex = diffusion.forward_sample(seq.clouds, prior_poses, seq.poses, rng, self.schedule, self.gamma)
        return Sequence(ex.moved, ex.residual, list(seq.names))


def build_surrogate_parser():
    ap = build_parser()
    ap.description = __doc__
    ap.add_argument("--prior", required=True, help="frozen prior: .safetensors (role prior) or ckpt.pt")
    ap.add_argument("--out", default=None, help="exported surrogate (default RUN/surrogate.safetensors)")
    ap.add_argument("--f16", action="store_true", help="export tensors as float16")
    ap.add_argument("--train-steps", type=int, default=diffusion.TRAIN_STEPS, help="T of the forward process")
    ap.add_argument("--gamma", type=float, default=diffusion.GAMMA, help="forward-process noise (rad and m)")
    ap.set_defaults(no_aug=True, data_dir="", pool=0)
    return ap


def load_start_weights(path: str, prior: Fuser) -> Fuser:
    """--init-weights: an exported surrogate (e.g. the shipped one) to continue training from in a
    fresh run; it must have the prior's architecture."""
    if not Path(path).is_file():
        raise ValueError(f"--init-weights: no such file {path}")
    model, role = load_model(path)
    if role != "surrogate":
        raise ValueError(f"--init-weights {path}: fuser_role '{role}', expected 'surrogate'")
    if model.cfg != prior.cfg:
        raise ValueError(f"--init-weights {path}: config {model.cfg.name} differs from the prior's "
                         f"({prior.cfg.name})")
    return model


def init_run_from_prior(args, prior: Fuser, start: Optional[Fuser] = None) -> None:
    """Writes RUN/ckpt.pt at step 0 with the prior's weights (or start's) and a fresh optimiser, in
    the format (and with the data-stream seed) train.py starts a fresh run with, so train(--resume)
    picks it up."""
    model = Fuser(prior.cfg, ls_init=args.ls_init)
    model.load_state_dict((start or prior).state_dict())
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=args.weight_decay)
    run = Path(args.run)
    run.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(args.seed)
    np.random.seed(args.seed)
    stream_rng = np.random.default_rng(args.seed + 7919)  # train.py's BatchStream seed at step 0
    save_checkpoint(run / "ckpt.pt", model, opt, {"step": 0, "elapsed": 0.0, "source_counter": 0},
                    stream_rng, args)


def train_surrogate(args, base_generator: Optional[Callable] = None, log=print) -> dict:
    if args.pool > 0:
        raise ValueError("surrogate training draws fresh sequences (--pool 0): a pooled window "
                         "would not sit in its own prior's canonical gauge")
    if args.train_steps < 1:
        raise ValueError(f"--train-steps must be >= 1, got {args.train_steps}")
    if not (args.gamma >= 0):
        raise ValueError(f"--gamma must be >= 0, got {args.gamma}")
    prior = load_prior(args.prior)
    ckpt = Path(args.run) / "ckpt.pt"
    if args.init_weights and args.resume:
        raise ValueError("--init-weights starts a new run: it cannot be combined with --resume")
    if args.resume:
        if not ckpt.exists():
            raise ValueError(f"--resume: no checkpoint at {ckpt}")
        if "prior" not in torch.load(ckpt, map_location="cpu").get("args", {}):
            raise ValueError(f"--resume: {ckpt} is not a surrogate run (no --prior recorded)")
    else:
        if ckpt.exists():
            raise ValueError(f"{ckpt} exists: pass --resume to continue it or choose a new --run")
        start = load_start_weights(args.init_weights, prior) if args.init_weights else None
        init_run_from_prior(args, prior, start)
        log(f"surrogate initialised from {args.init_weights or 'prior ' + args.prior} "
            f"(config {prior.cfg.name})")
    base = base_generator or settings_generator(args.synth_settings)
    gen = SurrogateSequences(base, prior, args.train_steps, args.gamma)
    res = train(argparse.Namespace(**{**vars(args), "resume": True, "init_weights": None}),
                generator=gen, log=log)

    out = Path(args.out) if args.out else Path(args.run) / "surrogate.safetensors"
    model = load_checkpoint_model(str(ckpt))
    save_model(model, str(out), role="surrogate", f16=args.f16)
    log(f"wrote {out} (fuser_role surrogate)")
    res["out"] = str(out)
    return res


def main(argv=None):
    args = build_surrogate_parser().parse_args(argv)
    try:
        res = train_surrogate(args)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    print(f"done: {res['step']} steps, last loss {res['last'].get('loss', float('nan')):.4f}, wrote {res['out']}")


if __name__ == "__main__":
    main()
