#!/usr/bin/python3
"""Paired comparison of two rows of a bench/heldout.py table, sequence by sequence.

    bench/heldout_paired.py TABLE.json BASE_MODEL CANDIDATE_MODEL [--methods fuser,fuser+icp,fuser-df]

TABLE.json is the file heldout.py writes beside its table (--out FILE gives FILE.json); the
model names are the table's model column (e.g. models, ../../tmp/candidate_p10_prior_f16). Per
method and metric: the mean over sequences of candidate - base, its standard error, and on how
many sequences the candidate is better / worse / the same. Both rows come from the same sequences,
so the pairing removes most of the spread between sequences that the table's means carry.
"""
import argparse
import json
import math

from heldout import row_key

METRICS = ("RR", "RE<3", "TE<0.05")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("table")
    ap.add_argument("base")
    ap.add_argument("candidate")
    ap.add_argument("--methods", default="fuser,fuser+icp,fuser-df")
    args = ap.parse_args()
    rows = json.load(open(args.table))["per_sequence"]
    methods = args.methods.split(",")
    for key in (row_key(m, method) for method in methods for m in (args.base, args.candidate)):
        if key not in rows:
            raise SystemExit(f"heldout_paired.py: no row '{key}' in {args.table} (rows: {', '.join(rows)})")
    print(f"| method | metric | mean {args.candidate} - {args.base} | std. error | better | worse | same |")
    print("|---|---|---|---|---|---|---|")
    for method in methods:
        base, cand = rows[row_key(args.base, method)], rows[row_key(args.candidate, method)]
        for metric in METRICS:
            diff = [c[metric] - b[metric] for b, c in zip(base, cand)]
            n = len(diff)
            mean = sum(diff) / n
            se = math.sqrt(sum((d - mean) ** 2 for d in diff) / (n - 1) / n) if n > 1 else float("nan")
            better = sum(d > 0 for d in diff)
            worse = sum(d < 0 for d in diff)
            print(f"| {method} | {metric} | {mean:+.1f} | {se:.1f} | {better} | {worse} | {n - better - worse} |")


if __name__ == "__main__":
    main()
