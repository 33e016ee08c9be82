#!/usr/bin/python3
"""Held-out synthetic sequences: the FUSER methods of one or more model folders, side by side.

    bench/heldout.py --models DIR[,DIR...] [--methods fuser,fuser+icp,fuser-df]
                     [--set rooms|fresh|fragments|near|cluttered | --seeds 900000200-900000209 [--scans 8] [--synth-args "ARGS"]]
                     [--build DIR] [--threads N] [--align-args "ARGS"] [--out FILE]

Each DIR holds fuser_small_prior.safetensors and, for fuser-df, fuser_small_surrogate.safetensors
(the shipped surrogate when it has none); `models` is the shipped pair. The sequences are
fuser_train.synth --seed S --scans N (never seen in training, which uses seeds < 10^6), generated
once under --work; --synth-args adds generator options (e.g. "--mode scan --frame-gap 1.0 2.5
--fragment-frames 8 20" for fused fragments like 3DMatch's); --align-args adds fuser_align options
to every run (e.g. "--steps 3" to compare FUSER-DF step counts). --set names one of the
held-out sets a ship decision is measured on (SETS below: 30 sequences each) instead of
--seeds / --scans / --synth-args. Every run is fuser_align, scored by
fuser_eval; the table gives, per model and method, the mean over sequences of RR, median RE and TE,
RE < 3 deg and TE < 0.05 m (all pairs), with the identity baseline. This is how a candidate prior is
compared with the shipped one before the real-data benchmark (bench/run --models DIR). Classical
methods (e.g. classical-sparse) may be listed too, as a baseline on the same sequences; they ignore
the model folder.
"""
import argparse
import hashlib
import json
import os
import shlex
import subprocess
import sys
import tempfile

BENCH_DIR = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(BENCH_DIR)
sys.path.insert(0, BENCH_DIR)
sys.path.insert(0, os.path.join(REPO, "training"))

from benchlib import methods as meth  # noqa: E402
from benchlib.datasets import _run_python  # noqa: E402
from benchlib.scoring import run_fuser_eval  # noqa: E402

PRIOR, SURROGATE = "fuser_small_prior.safetensors", "fuser_small_surrogate.safetensors"
SCANS = 8
# The held-out sets of the ship decisions since session 44: two sets of single-frame rooms (so
# that a decision is not tuned to one) and fused fragments like 3DMatch's; since session 47 also
# rooms seen by a short-range sensor, as the real RGB-D sets are (bench/scan_stats.py); since session
# 48 rooms cluttered with surfaces off their axes (synth --tilt 1), as real rooms are more than tilt-0 ones.
SETS = {
    "rooms": ("900000200-900000229", 8, ""),
    "fresh": ("900000300-900000329", 8, ""),
    "fragments": ("900000400-900000429", 6, "--mode scan --frame-gap 1.0 2.5 --fragment-frames 8 20"),
    "near": ("900000500-900000529", 8, "--max-range 2.5 3.5"),
    "cluttered": ("900000600-900000629", 8, "--tilt 1"),
}


def row_key(model_label, method):
    """The per_sequence key of the table's JSON (bench/heldout_paired.py reads the same keys)."""
    return f"{model_label} | {method}"


def parse_seeds(text):
    from fuser_train.evaluate import parse_seeds as parse
    try:
        return parse(text)
    except ValueError:
        raise SystemExit(f"heldout.py: --seeds expects A-B or a comma list of integers, got '{text}'") from None


def models_of(folder):
    prior = os.path.join(folder, PRIOR)
    if not os.path.isfile(prior):
        raise SystemExit(f"heldout.py: {folder} has no {PRIOR}")
    surrogate = os.path.join(folder, SURROGATE)
    if not os.path.isfile(surrogate):
        surrogate = os.path.join(REPO, "models", SURROGATE)
    return meth.Models(prior, surrogate, True, os.path.relpath(folder))


def sequence_folder(work, seed, scans, python, synth_args=()):
    """The generated sequence (cached under ``work``; generator options give their own folder)."""
    tag = "_" + hashlib.sha1(" ".join(synth_args).encode()).hexdigest()[:8] if synth_args else ""
    folder = os.path.join(work, f"seed{seed}_n{scans}{tag}")
    if not os.path.isfile(os.path.join(folder, "poses.txt")):
        _run_python(python, REPO, ["-m", "fuser_train.synth", "--seed", str(seed), "--scans", str(scans),
                                   *synth_args, "--out", folder])
    return folder


def passed_on(flag, text, taken):
    """The options in ``text`` for another tool, refused where they set one heldout.py sets itself."""
    args = shlex.split(text)
    if any(x.split("=")[0] in taken for x in args):
        raise SystemExit(f"heldout.py: {flag} may not set {', '.join(taken)} (heldout.py sets them)")
    return args


def scores(ev):
    a = ev["all"]
    return {"RR": a["rr"], "RE": a["median_re_deg"], "TE": a["median_te_m"],
            "RE<3": a["rotation_ecdf_deg"]["3"], "TE<0.05": a["translation_ecdf_m"]["0.05"]}


def mean(rows):
    """Mean over sequences; a median is undefined (None) where every pair of a sequence failed
    (no valid pose but the reference's): those sequences are left out of that mean."""
    out = {}
    for k in rows[0]:
        vals = [r[k] for r in rows if r[k] is not None]
        out[k] = sum(vals) / len(vals) if vals else float("nan")
    out["undefined"] = sum(r["RE"] is None for r in rows)
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--models", default=os.path.join(REPO, "models"), help="comma list of model folders")
    ap.add_argument("--methods", default="fuser,fuser+icp,fuser-df")
    ap.add_argument("--set", choices=sorted(SETS), help="a named held-out set: " + "; ".join(
        f"{k}: --seeds {v[0]} --scans {v[1]}" + (f' --synth-args "{v[2]}"' if v[2] else "") for k, v in SETS.items()))
    ap.add_argument("--seeds", help="default 900000200-900000209")
    ap.add_argument("--scans", type=int, help=f"default {SCANS}")
    ap.add_argument("--synth-args", help="more fuser_train.synth options, one string")
    ap.add_argument("--align-args", default="", help="more fuser_align options for every run, one string")
    ap.add_argument("--build", default=os.path.join(REPO, "build", "bin"), help="folder with fuser_align, fuser_eval")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--work", default=os.path.join(tempfile.gettempdir(), "pcl_fuser_heldout"))
    ap.add_argument("--python", default="/usr/bin/python3")
    ap.add_argument("--out", help="also write the table (markdown) and the per-sequence scores (FILE.json)")
    a = ap.parse_args()
    if a.set:
        given = [flag for flag, v in (("--seeds", a.seeds), ("--scans", a.scans), ("--synth-args", a.synth_args))
                 if v is not None]
        if given:
            raise SystemExit(f"heldout.py: --set {a.set} fixes the sequences; drop {', '.join(given)}")
        a.seeds, a.scans, a.synth_args = SETS[a.set]
    a.seeds = a.seeds or "900000200-900000209"
    a.scans = SCANS if a.scans is None else a.scans
    a.synth_args = a.synth_args or ""
    methods = [m for m in a.methods.split(",") if m]
    for m in methods:
        if m not in meth.ALL_METHODS:
            raise SystemExit(f"heldout.py: unknown method '{m}' (known: {', '.join(meth.ALL_METHODS)})")
    for tool in ("fuser_align", "fuser_eval"):
        if not os.path.isfile(os.path.join(a.build, tool)):
            raise SystemExit(f"heldout.py: {a.build} has no {tool} (build the project, or pass --build)")
    model_sets = [models_of(d) for d in a.models.split(",") if d]
    seeds = parse_seeds(a.seeds)
    synth_args = passed_on("--synth-args", a.synth_args, ("--seed", "--scans", "--out"))
    align_args = passed_on("--align-args", a.align_args,
                           ("--method", "--threads", "--out", "--model", "--surrogate", "--init"))
    folders = [sequence_folder(a.work, s, a.scans, a.python, synth_args) for s in seeds]

    per_seq = {"identity": []}
    with tempfile.TemporaryDirectory() as tmp:
        pred, ev_path = os.path.join(tmp, "pred.txt"), os.path.join(tmp, "eval.json")
        for k, folder in enumerate(folders):
            meth.write_baseline("identity", folder, pred)
            per_seq["identity"].append(scores(run_fuser_eval(a.build, folder, pred, ev_path)["prediction"]))
            for models in model_sets:
                for m in methods:
                    ctx = {"bin_dir": a.build, "threads": a.threads, "models": models}
                    cmd = meth.command(m, folder, pred, ctx)
                    cmd = cmd[:-1] + align_args + cmd[-1:]  # the data folder stays last
                    r = subprocess.run(cmd, stdout=subprocess.PIPE,
                                       stderr=subprocess.PIPE, text=True)
                    if r.returncode != 0:
                        raise SystemExit(f"heldout.py: {m} on {folder} failed: {r.stderr.strip()}")
                    row = scores(run_fuser_eval(a.build, folder, pred, ev_path)["prediction"])
                    row["pairs"] = meth.parse_output(m, r.stdout).get("num_pair_registrations", 0)
                    per_seq.setdefault(row_key(models.label, m), []).append(row)
            print(f"heldout.py: sequence {k + 1}/{len(folders)} done", file=sys.stderr)

    head = (f"Held-out synthetic sequences{f' (set {a.set})' if a.set else ''}: "
            f"fuser_train.synth --seed {a.seeds} --scans {a.scans}"
            f"{' ' + ' '.join(synth_args) if synth_args else ''} "
            f"({len(folders)} sequences, all pairs); mean over sequences, fuser_align --threads {a.threads}"
            f"{' ' + ' '.join(align_args) if align_args else ''}.")
    lines = [head, "", "| model | method | RR % | median RE (deg) | median TE (m) | RE<3deg % | TE<0.05m % | ICP pairs |",
             "|---|---|---|---|---|---|---|---|"]
    notes = []
    for key, rows in per_seq.items():
        model, _, m = key.rpartition(" | ") if " | " in key else ("-", "", key)
        v = mean(rows)
        pairs = sum(r.get("pairs", 0) for r in rows)
        lines.append(f"| {model} | {m} | {v['RR']:.1f} | {v['RE']:.2f} | {v['TE']:.3f} | {v['RE<3']:.1f} | "
                     f"{v['TE<0.05']:.1f} | {pairs if m != 'identity' else '-'} |")
        if v["undefined"]:
            notes.append(f"{model} {m}: every pair failed in {v['undefined']} sequence(s); "
                         "their median RE / TE are left out of the means (RR counts them as 0)")
    lines += [""] + notes if notes else []
    print("\n".join(lines))
    if a.out:
        with open(a.out, "w") as f:
            f.write("\n".join(lines) + "\n")
        with open(a.out + ".json", "w") as f:
            json.dump({"seeds": seeds, "scans": a.scans, "per_sequence": per_seq}, f, indent=1)


if __name__ == "__main__":
    main()
