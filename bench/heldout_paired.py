#!/usr/bin/python3
"""Paired comparison of two rows of a bench/heldout.py table, sequence by sequence.

    bench/heldout_paired.py TABLE.json[,...] BASE_MODEL CANDIDATE_MODEL [--methods fuser,fuser+icp,fuser-df]
                            [--candidate-table OTHER.json[,...]]

TABLE.json is the file heldout.py writes beside its table (--out FILE gives FILE.json); the
model names are the table's model column (e.g. models, ../../tmp/candidate_p10_prior_f16). Per
method and metric: the mean over sequences of candidate - base, its standard error, and on how
many sequences the candidate is better / worse / the same. Both rows come from the same sequences,
so the pairing removes most of the spread between sequences that the table's means carry.
--candidate-table takes the candidate row from a second heldout.py run on the same seeds (e.g. two
sessions' candidates that share a model name); the seeds and scan counts must match.
Several held-out sets at once: comma-separated TABLE.json files (and as many --candidate-table
files, in the same order) print each set's table and then one pooled over all their sequences.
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
    tables = args.table.split(",")
    cand_tables = args.candidate_table.split(",") if args.candidate_table else [None] * len(tables)
    if len(cand_tables) != len(tables):
        raise SystemExit(f"heldout_paired.py: {len(tables)} tables but {len(cand_tables)} candidate tables")
    methods = args.methods.split(",")
    pooled = {}
    for table, cand_table in zip(tables, cand_tables):
        if len(tables) > 1:
            print(f"== {table}" + (f" / {cand_table}" if cand_table else ""))
        diffs = paired_differences(table, cand_table, args.base, args.candidate, methods)
        for key, diff in diffs.items():
            pooled.setdefault(key, []).extend(diff)
    if len(tables) > 1:
        n = len(next(iter(pooled.values())))
        print(f"== pooled over {n} sequences of {len(tables)} tables")
        print_rows(pooled, "candidate - base")


def paired_differences(table_path, cand_path, base_model, cand_model, methods):
    """Prints one set's paired table; returns {(method, metric): [candidate - base per sequence]}."""
    base_table = load_table(table_path)
    cand_table = load_table(cand_path) if cand_path else base_table
    cand_path = cand_path or table_path
    for field in ("seeds", "scans"):
        if base_table.get(field) != cand_table.get(field):
            raise SystemExit(f"heldout_paired.py: {table_path} and {cand_path} differ in '{field}': "
                             "the rows are not from the same sequences")
    for path, table, model in ((table_path, base_table, base_model), (cand_path, cand_table, cand_model)):
        rows = table["per_sequence"]
        for key in (row_key(model, method) for method in methods):
            if key not in rows:
                raise SystemExit(f"heldout_paired.py: no row '{key}' in {path} (rows: {', '.join(rows)})")
    cand_label, base_label = cand_model, base_model
    if cand_path != table_path:  # the model names alone may be the same
        cand_label, base_label = f"{cand_model} ({cand_path})", f"{base_model} ({table_path})"
    diffs = {}
    for method in methods:
        base = base_table["per_sequence"][row_key(base_model, method)]
        cand = cand_table["per_sequence"][row_key(cand_model, method)]
        for metric in METRICS:
            diffs[(method, metric)] = [c[metric] - b[metric] for b, c in zip(base, cand)]
    print_rows(diffs, f"{cand_label} - {base_label}")
    return diffs


def print_rows(diffs, label):
    print(f"| method | metric | mean {label} | std. error | better | worse | same |")
    print("|---|---|---|---|---|---|---|")
    for (method, metric), diff in diffs.items():
        n = len(diff)
        mean = sum(diff) / n
        se = math.sqrt(sum((d - mean) ** 2 for d in diff) / (n - 1) / n) if n > 1 else float("nan")
        better = sum(d > 0 for d in diff)
        worse = sum(d < 0 for d in diff)
        print(f"| {method} | {metric} | {mean:+.1f} | {se:.1f} | {better} | {worse} | {n - better - worse} |")


def load_table(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError) as e:
        raise SystemExit(f"heldout_paired.py: cannot read the table {path}: {e}")


if __name__ == "__main__":
    main()
