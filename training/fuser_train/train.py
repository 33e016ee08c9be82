"""Train FUSER (DESIGN section 7).

  PYTHONPATH=training python3 -m fuser_train.train --config small --run training/runs/r1 \
      --minutes 60 [--device cuda] [--resume] [--init-from-pi3 model.safetensors]

AdamW with linear warm-up then linear decay over --steps (with --anneal-in-budget also by the end of
the --minutes budget, whichever ends first), gradient clipping, one sequence length per step in [min_scans, max_scans], several
sequences per step. Writes DIR/ckpt.pt (model + optimiser + RNG state) every --ckpt-minutes,
DIR/log.jsonl (losses, validation RR) and a progress line."""
import argparse
import functools
import json
import os
import random
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np
import torch

from .allocator import purge_every, purging, set_decay_ms
from .config import ModelConfig
from .losses import total_loss
from .model import Fuser
from .pipeline import AugmentSettings, BatchStream, SequenceSource
from .precision import bf16_products, cpu_has_native_bf16
from .synth import settings_generator
from .validate import Validator, format_validation

REPO_ROOT = Path(__file__).resolve().parents[2]


def default_data_dir() -> str:
    return os.environ.get("PCL_FUSER_SHARED_DATA", str(REPO_ROOT.parent / "shared" / "data"))


def build_parser():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", default="small", help="tiny | small | large")
    ap.add_argument("--run", required=True, help="run directory (checkpoint, log)")
    ap.add_argument("--resume", action="store_true", help="continue from DIR/ckpt.pt")
    ap.add_argument("--minutes", type=float, default=10.0, help="wall-clock budget of this invocation")
    ap.add_argument("--steps", type=int, default=100000, help="schedule length in steps")
    ap.add_argument("--device", default="cpu", choices=["cpu", "cuda"])
    ap.add_argument("--threads", type=int, default=0, help="torch threads (0 = all cores)")
    ap.add_argument("--bf16", action="store_true",
                    help="matrix products in bfloat16 (float32 weights and results; 2.8x faster a step on CPUs "
                         "with AVX512-BF16/AMX, slower elsewhere; precision.py); validation stays float32")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--lr", type=float, default=5e-4)
    ap.add_argument("--min-lr", type=float, default=1e-6)
    ap.add_argument("--weight-decay", type=float, default=0.05)
    ap.add_argument("--anneal-in-budget", action="store_true",
                    help="also decay the lr to --min-lr by the end of --minutes (default: by --steps only, "
                         "so a run spread over sessions keeps its schedule)")
    ap.add_argument("--warmup", type=int, default=300, help="linear warm-up steps")
    ap.add_argument("--clip", type=float, default=1.0, help="gradient-norm clip (0 = off)")
    ap.add_argument("--batch", type=int, default=4, help="sequences per step")
    ap.add_argument("--min-scans", type=int, default=2)
    ap.add_argument("--max-scans", type=int, default=8)
    ap.add_argument("--pool", type=int, default=64, help="pool of generated sequences (0 = fresh every draw)")
    ap.add_argument("--pool-refresh", type=int, default=1,
                    help="generate one new pool sequence every R draws (0 = fixed pool made up front); "
                         "1 measured better than 8 at equal minutes (session 44)")
    ap.add_argument("--workers", type=int, default=1, help="DataLoader workers generating batches (0 = inline)")
    ap.add_argument("--worker-decay-ms", type=int, default=-1,
                    help="jemalloc decay in data workers (-1 = keep freed memory, as cpu_env.sh sets; "
                         "1000 bounds a surrogate worker's memory at ~2.5x slower steps)")
    ap.add_argument("--purge-minutes", type=float, default=5.0,
                    help="with jemalloc keeping freed memory (cpu_env.sh): give it back to the kernel this "
                         "often in the trainer (0 = never; a mixed-mode prior run grew to 21 GB in 85 min)")
    ap.add_argument("--worker-purge-minutes", type=float, default=1.0,
                    help="the same in each data worker (0 = never; a surrogate worker grew ~2.5 GB a minute)")
    ap.add_argument("--synth-settings", default="{}",
                    help="JSON kwargs for synth.generate_sequence, a weighted list of them "
                         "(a mixture; see synth.settings_generator), or a preset name: "
                         "'lineage' is the shipped prior's mix")
    ap.add_argument("--ls-init", type=float, default=0.1, help="LayerScale init (pi3 uses 0.01)")
    ap.add_argument("--world-weight", type=float, default=0.3, help="weight of the world-head loss (0 = off)")
    ap.add_argument("--world-alpha", type=float, default=0.05, help="confidence regulariser alpha")
    ap.add_argument("--trans-weight", type=float, default=0.1,
                    help="weight w_t of the translation term L_t of the pose loss (DESIGN section 3: 0.1)")
    ap.add_argument("--match-weight", type=float, default=0.0,
                    help="weight of the superpoint matching loss on the cross-scan features (0 = off)")
    ap.add_argument("--aug-scan-rot", type=float, default=20.0, help="per-scan random rotation, max degrees")
    ap.add_argument("--aug-scan-trans", type=float, default=0.5, help="per-scan random translation, metres")
    ap.add_argument("--no-aug", action="store_true")
    ap.add_argument("--init-from-pi3", default=None, help="pi3 model.safetensors for the aggregator")
    ap.add_argument("--init-weights", default=None,
                    help="start from exported FUSER weights (.safetensors, e.g. a snapshot; fresh optimizer "
                         "and step 0); --config is taken from the file")
    ap.add_argument("--val-every", type=int, default=500)
    ap.add_argument("--val-seeds", type=int, default=8, help="held-out synthetic sequences")
    ap.add_argument("--val-scans", type=int, default=4)
    ap.add_argument("--data-dir", default=default_data_dir(), help="real folders for validation ('' = none)")
    ap.add_argument("--ckpt-minutes", type=float, default=5.0)
    ap.add_argument("--snapshots", action="store_true",
                    help="at every validation also export F16 weights to DIR/snapshots/step_NNNNNN.safetensors "
                         "(re-score the curve later with fuser_train.evaluate on more held-out seeds)")
    ap.add_argument("--log-every", type=int, default=10)
    return ap


def lr_at(step: int, progress: float, a) -> float:
    if step < a.warmup:
        return a.lr * (step + 1) / a.warmup
    return max(a.min_lr, a.lr * (1.0 - progress))


def rng_state():
    return {"python": random.getstate(), "numpy": np.random.get_state(), "torch": torch.get_rng_state(),
            "cuda": torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None}


def set_rng_state(s):
    random.setstate(s["python"])
    np.random.set_state(s["numpy"])
    torch.set_rng_state(s["torch"])
    if s.get("cuda") is not None and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(s["cuda"])


def save_checkpoint(path: Path, model, opt, state: dict, stream_rng, args):
    ck = {"model": model.state_dict(), "config": model.cfg.to_dict(), "optimizer": opt.state_dict(),
          "rng": rng_state(), "stream_rng": stream_rng.bit_generator.state, "args": vars(args), **state}
    tmp = path.with_suffix(".tmp")
    torch.save(ck, tmp)
    os.replace(tmp, path)


def _init_worker(decay_ms, purge_minutes, worker_id):
    """Data workers leave SIGTERM / SIGINT to the trainer, which stops them after its
    checkpoint; they give freed memory back every --worker-purge-minutes, or continuously with
    --worker-decay-ms (allocator.py)."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if decay_ms >= 0:
        set_decay_ms(decay_ms)
    purge_every(60.0 * purge_minutes)


class StopRequest:
    """SIGTERM / SIGINT while training: finish the current step, write the checkpoint, return.
    Stopping a run (a session that ends, a restart with other settings) then loses no steps."""

    def __init__(self):
        self.signum = None
        self._previous = {}

    def __enter__(self):
        if threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGTERM, signal.SIGINT):
                self._previous[sig] = signal.signal(sig, self._request)
        return self

    def _request(self, signum, frame):
        self.signum = signum

    def __exit__(self, *exc):
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)


def train(args, generator=None, log=print):
    """Runs one training invocation; returns a dict with the step count and last losses."""
    if args.threads > 0:
        torch.set_num_threads(args.threads)
    if args.device == "cuda" and not torch.cuda.is_available():
        raise ValueError("--device cuda requested but CUDA is not available")
    dev = torch.device(args.device)
    run = Path(args.run)
    run.mkdir(parents=True, exist_ok=True)
    ckpt_path = run / "ckpt.pt"
    random.seed(args.seed); np.random.seed(args.seed); torch.manual_seed(args.seed)

    cfg = ModelConfig.preset(args.config)
    ck = None
    for name in ("trans_weight", "world_weight", "match_weight"):
        w = getattr(args, name)
        if not (np.isfinite(w) and w >= 0):
            raise ValueError(f"--{name.replace('_', '-')} must be finite and >= 0, got {w}")
    if args.worker_decay_ms < -1:
        raise ValueError(f"--worker-decay-ms must be -1 (keep freed memory) or >= 0, got {args.worker_decay_ms}")
    for name in ("purge_minutes", "worker_purge_minutes"):
        m = getattr(args, name)
        if not (np.isfinite(m) and m >= 0):
            raise ValueError(f"--{name.replace('_', '-')} must be finite and >= 0 (0 = never), got {m}")
    if args.init_weights and (args.resume or args.init_from_pi3):
        raise ValueError("--init-weights cannot be combined with --resume or --init-from-pi3")
    init_model = None
    if args.init_weights:
        from .export import load_model
        init_model, role = load_model(args.init_weights)
        if role != "prior":
            raise ValueError(f"--init-weights {args.init_weights}: a {role} model, expected a prior")
        cfg = init_model.cfg
    if args.resume:
        if not ckpt_path.exists():
            raise ValueError(f"--resume: no checkpoint at {ckpt_path}")
        ck = torch.load(ckpt_path, map_location="cpu", weights_only=False)  # holds RNG state, args
        cfg = ModelConfig.from_dict(ck["config"])
    model = init_model if init_model is not None else Fuser(cfg, ls_init=args.ls_init)
    if init_model is not None:
        log(f"initialised from {args.init_weights} (config {cfg.name})")
    if args.init_from_pi3 and ck is None:
        from .pi3_transfer import init_from_pi3_file
        n = len(init_from_pi3_file(model, args.init_from_pi3))
        log(f"initialised {n} tensors from pi3 checkpoint {args.init_from_pi3}")
    model.to(dev)
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=args.weight_decay)
    step, elapsed_before = 0, 0.0
    if ck is not None:
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["optimizer"])
        step, elapsed_before = ck["step"], ck["elapsed"]
        set_rng_state(ck["rng"])

    gen = generator or settings_generator(args.synth_settings)
    aug = None if args.no_aug else AugmentSettings(args.aug_scan_rot, args.aug_scan_trans)
    source = SequenceSource(gen, args.max_scans, args.pool, args.seed, args.min_scans, args.pool_refresh)
    stream = BatchStream(source, args.batch, cfg.voxel, cfg.levels, aug, args.seed + 7919 * (step + 1))
    if ck is not None and "stream_rng" in ck and args.workers == 0:
        stream.rng.bit_generator.state = ck["stream_rng"]
        source.counter = ck.get("source_counter", 0)
    if args.workers > 0:
        torch.multiprocessing.set_sharing_strategy("file_system")
        batches = iter(torch.utils.data.DataLoader(stream, batch_size=None, num_workers=args.workers,
                                                   persistent_workers=True, prefetch_factor=2,
                                                   worker_init_fn=functools.partial(_init_worker, args.worker_decay_ms,
                                                                                    args.worker_purge_minutes)))
    else:
        batches = iter(stream)
    validator = Validator(gen, cfg, args.val_seeds, args.val_scans, args.data_dir, seed=10_000_000 + args.seed)

    log_f = open(run / "log.jsonl", "a")
    t_start = time.time()
    t_ckpt = t_start
    budget = args.minutes * 60.0
    last = {}
    ema = None
    if args.bf16 and dev.type == "cpu" and not cpu_has_native_bf16():
        log("warning: --bf16 on a CPU without AVX512-BF16/AMX: bfloat16 products are emulated, slower than float32")
    with StopRequest() as stop, purging(60.0 * args.purge_minutes), bf16_products(args.bf16):
        while step < args.steps and time.time() - t_start < budget and stop.signum is None:
            t0 = time.time()
            batch, tg = next(batches)
            t_data = time.time() - t0
            batch, tg = batch.to(dev), tg.to(dev)
            progress = step / args.steps
            if args.anneal_in_budget:  # decay to min_lr by the end of this invocation (a last session)
                progress = max(progress, (elapsed_before + time.time() - t_start) / max(budget + elapsed_before, 1e-9))
            lr = lr_at(step, progress, args)
            for g in opt.param_groups:
                g["lr"] = lr
            model.train()
            out = model(batch)
            parts = total_loss(out, tg, args.world_weight, args.world_alpha, args.match_weight, args.trans_weight)
            opt.zero_grad(set_to_none=True)
            parts["loss"].backward()
            gnorm = torch.nn.utils.clip_grad_norm_(model.parameters(), args.clip if args.clip > 0 else float("inf"))
            if not torch.isfinite(parts["loss"]) or not torch.isfinite(gnorm):
                raise FloatingPointError(f"non-finite loss or gradient at step {step}")
            opt.step()
            step += 1
            last = {k: float(v) for k, v in parts.items()}
            ema = last["loss"] if ema is None else 0.95 * ema + 0.05 * last["loss"]
            dt = time.time() - t0
            if step % args.log_every == 0 or step == 1:
                rec = {"step": step, "time": round(elapsed_before + time.time() - t_start, 2), "lr": lr,
                       "step_s": round(dt, 3), "data_s": round(t_data, 3), "grad_norm": float(gnorm),
                       "scans": batch.num_scans, **{k: round(v, 5) for k, v in last.items()}}
                log_f.write(json.dumps(rec) + "\n"); log_f.flush()
                log(f"step {step} loss {last['loss']:.4f} (ema {ema:.4f}) rot {last['rot_deg']:.1f} deg "
                    f"trans {last['trans']:.3f} world {last.get('world_l1', float('nan')):.3f} "
                    + (f"match {last['match']:.3f} (top-1 {100 * last['match_acc']:.0f}%) " if "match" in last else "")
                    + f"gnorm {float(gnorm):.3f} lr {lr:.2e} {dt:.2f} s/step (data {t_data:.2f})")
            if args.val_every > 0 and step % args.val_every == 0:
                with bf16_products(False):  # comparable across runs, and what the engine computes
                    val = validator.run(model, dev)
                log_f.write(json.dumps({"step": step, "val": val}) + "\n"); log_f.flush()
                if args.snapshots:
                    from .export import save_model
                    (run / "snapshots").mkdir(exist_ok=True)
                    save_model(model, str(run / "snapshots" / f"step_{step:06d}.safetensors"), f16=True)
                log(format_validation(step, val))
            if time.time() - t_ckpt > args.ckpt_minutes * 60.0:
                save_checkpoint(ckpt_path, model, opt, {"step": step, "elapsed": elapsed_before + time.time() - t_start,
                                                        "source_counter": source.counter}, stream.rng, args)
                t_ckpt = time.time()
    save_checkpoint(ckpt_path, model, opt, {"step": step, "elapsed": elapsed_before + time.time() - t_start,
                                            "source_counter": source.counter}, stream.rng, args)
    if stop.signum is not None:
        log(f"signal {stop.signum}: stopped at step {step}, checkpoint written")
    log_f.close()
    return {"step": step, "last": last, "ema": ema}


def main(argv=None):
    args = build_parser().parse_args(argv)
    try:
        res = train(args)
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    print(f"done: {res['step']} steps, last loss {res['last'].get('loss', float('nan')):.4f}")


if __name__ == "__main__":
    main()
