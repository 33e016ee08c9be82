#!/usr/bin/python3
"""Paired comparison of two rows of a bench/heldout.py table, sequence by sequence.

    bench/heldout_paired.py TABLE.json BASE_MODEL CANDIDATE_MODEL [--methods fuser,fuser+icp,fuser-df]
                            [--candidate-table OTHER.json]

TABLE.json is the file heldout.py writes beside its table (--out FILE gives FILE.json); the
model names are the table's model column (e.g. models, ../../tmp/candidate_p10_prior_f16). Per
method and metric: the mean over sequences of candidate - base, its standard error, and on how
many sequences the candidate is better / worse / the same. Both rows come from the same sequences,
so the pairing removes most of the spread between sequences that the table's means carry.
--candidate-table takes the candidate row from a second heldout.py run on the same seeds (e.g. two
sessions' candidates that share a model name); the seeds and scan counts must match.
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
    ap.add_argument("--candidate-table", default=None, help="heldout.py JSON holding the candidate row")
    args = ap.parse_args()
    base_table = json.load(open(args.table))
    cand_path = args.candidate_table or args.table
    cand_table = json.load(open(cand_path)) if args.candidate_table else base_table
    for field in ("seeds", "scans"):
        if base_table.get(field) != cand_table.get(field):
            raise SystemExit(f"heldout_paired.py: {args.table} and {cand_path} differ in '{field}': "
                             "the rows are not from the same sequences")
    methods = args.methods.split(",")
    for path, table, model in ((args.table, base_table, args.base), (cand_path, cand_table, args.candidate)):
        rows = table["per_sequence"]
        for key in (row_key(model, method) for method in methods):
            if key not in rows:
                raise SystemExit(f"heldout_paired.py: no row '{key}' in {path} (rows: {', '.join(rows)})")
    cand_label, base_label = args.candidate, args.base
    if args.candidate_table:  # the model names alone may be the same
        cand_label, base_label = f"{args.candidate} ({cand_path})", f"{args.base} ({args.table})"
    print(f"| method | metric | mean {cand_label} - {base_label} | std. error | better | worse | same |")
    print("|---|---|---|---|---|---|---|")
    for method in methods:
        base = base_table["per_sequence"][row_key(args.base, method)]
        cand = cand_table["per_sequence"][row_key(args.candidate, method)]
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
