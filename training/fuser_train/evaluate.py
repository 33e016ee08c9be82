"""Evaluate a FUSER model file (DESIGN section 1 metrics).

  python3 -m fuser_train.evaluate --model W.safetensors [--surrogate S.safetensors] \
      (--data DIR | --synthetic SEEDS [--scans N] [--synth-settings JSON]) [--json]

DIR is one folder (poses.txt + scans) or a folder of such folders. SEEDS is "A-B" or a comma
list of synthetic seeds. With --surrogate, FUSER-DF refinement (fuser_train.diffusion) is run too."""
import argparse
import json
import sys

import numpy as np
import torch

from .export import load_model
from .metrics import registration_metrics
from .validate import predict_sequence, real_folders


def parse_seeds(text: str):
    try:
        if "-" in text:
            a, b = text.split("-", 1)
            return list(range(int(a), int(b) + 1))
        return [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise ValueError(f"--synthetic expects 'A-B' or a comma list of integers, got '{text}'") from None


def load_sequences(args):
    from . import data
    if args.data:
        folders = real_folders(args.data) or [args.data]
        return [(f, data.load_folder(f)) for f in folders]
    from . import synth
    gen = synth.settings_generator(args.synth_settings)
    return [(f"seed{s}", gen(s, args.scans)) for s in parse_seeds(args.synthetic)]


def refine_with_surrogate(clouds, prior_poses, surrogate):
    from . import diffusion
    from .validate import predict_sequence as pred

    def denoiser(moved_clouds, t):
        return pred(surrogate, moved_clouds)["pose"]
    return diffusion.refine(clouds, prior_poses, denoiser)


def mean_over_sequences(report):
    """Per source and subset, the mean over sequences of each metric (pairs and failed_pairs summed)."""
    out = {}
    for entry in report.values():
        for src, m in entry.items():
            for subset, v in m.items():
                out.setdefault(src, {}).setdefault(subset, []).append(v)
    mean = {}
    for src, subsets in out.items():
        mean[src] = {}
        for subset, vals in subsets.items():
            keys = set().union(*vals)
            mean[src][subset] = {k: (sum(v.get(k, 0) for v in vals) if k in ("pairs", "failed_pairs")
                                     else float(np.mean([v[k] for v in vals if k in v]))) for k in sorted(keys)}
    return mean


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", required=True)
    ap.add_argument("--surrogate", default=None)
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--data")
    src.add_argument("--synthetic")
    ap.add_argument("--scans", type=int, default=4, help="scans per synthetic sequence")
    ap.add_argument("--synth-settings", default="{}",
                    help="JSON kwargs for synth.generate_sequence (the trainer's --synth-settings)")
    ap.add_argument("--overlap-radius", type=float, default=0.05)
    ap.add_argument("--threads", type=int, default=0)
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    a = ap.parse_args(argv)
    if a.threads > 0:
        torch.set_num_threads(a.threads)
    try:
        model, _ = load_model(a.model)
        surrogate = load_model(a.surrogate)[0] if a.surrogate else None
        seqs = load_sequences(a)
    except (ValueError, FileNotFoundError, TypeError) as e:
        print(f"error: {e}", file=sys.stderr)
        sys.exit(2)
    from .overlap import overlap_matrix
    report = {}
    for name, seq in seqs:
        pred = predict_sequence(model, seq.clouds)
        ov = overlap_matrix(seq, radius=a.overlap_radius)
        entry = {src: registration_metrics(list(p), seq.poses, ov) for src, p in pred.items()}
        # The identity-pose baseline, so that an easy set is seen to be easy.
        entry["identity"] = registration_metrics([np.eye(4)] * len(seq.clouds), seq.poses, ov)
        if surrogate is not None:
            entry["fuser_df"] = registration_metrics(list(refine_with_surrogate(seq.clouds, pred["pose"], surrogate)),
                                                     seq.poses, ov)
        report[name] = entry
    if len(report) > 1:
        report["mean"] = mean_over_sequences(report)
    if a.json:
        print(json.dumps(report, indent=1))
        return
    for name, entry in report.items():
        for src, m in entry.items():
            for subset, v in m.items():
                keys = ["pairs", "RR", "RE@5", "RE@10", "TE@0.1", "RE_median", "TE_median", "failed_pairs"]
                vals = " ".join(f"{k}={v[k]:.3g}" if isinstance(v.get(k), float) else f"{k}={v.get(k, '-')}" for k in keys)
                print(f"{name:32s} {src:9s} {subset:8s} {vals}")


if __name__ == "__main__":
    main()
