#!/usr/bin/python3
"""Prints the README's benchmark table (RR % / median RE deg / median TE cm / CPU s (#pairs)) from
one or more bench/run summary.json files; a later file's runs replace an earlier one's (except
where the later run was skipped or failed). --datasets / --methods keep only those columns / rows.
  bench/readme_table.py [--datasets a,b,...] [--methods a,b,...] bench/results/<run>/summary.json [more ...]"""
import json
import sys

TITLES = {"3dmatch_redkitchen_frag6": "redkitchen fragments", "3dmatch_toolbox_rgbd_clip10": "clip10 frames",
          "stanford_bunny": "Stanford bunny", "rgbd_every2": "clip10 raw every 2nd"}


def cell(run):
    if run["status"] != "ok":
        return run["status"]
    a = run["metrics"]["all"]
    s = f"{a['rr']:.0f} / {a['median_re_deg']:.2f} / {100 * a['median_te_m']:.2f}"
    if run["method"] in ("identity", "odometry"):  # benchlib.methods.BASELINES: no process
        return s + " / -"
    s += f" / {run['cpu_s']:.1f} ({run['num_pair_registrations']})"
    return s + ("" if run.get("accuracy_valid", True) else " (untrained)")


def main(argv):
    only, only_methods = None, None
    while argv[:1] in (["--datasets"], ["--methods"]) and len(argv) >= 3:
        if argv[0] == "--datasets":
            only = argv[1].split(",")
        else:
            only_methods = argv[1].split(",")
        argv = argv[2:]
    paths = argv
    runs, datasets, methods = {}, [], []
    for p in paths:
        for r in json.load(open(p))["runs"]:
            if r["dataset"].startswith("scaling") or (only and r["dataset"] not in only) or \
                    (only_methods and r["method"] not in only_methods):
                continue
            key = (r["dataset"], r["method"])
            if r["status"] == "ok" or key not in runs:  # a later skip keeps an earlier result
                runs[key] = r
            if r["dataset"] not in datasets:
                datasets.append(r["dataset"])
            if r["method"] not in methods:
                methods.append(r["method"])
    n = {d: next(r["num_scans"] for (dd, _), r in runs.items() if dd == d) for d in datasets}
    head = [f"{TITLES.get(d, d.replace('synth_', 'synthetic ').split(' ')[0])} ({n[d]})" for d in datasets]
    print("| method | " + " | ".join(head) + " |")
    print("|---" * (len(datasets) + 1) + "|")
    for m in methods:
        print(f"| {m} | " + " | ".join(cell(runs[(d, m)]) if (d, m) in runs else "-" for d in datasets) + " |")


if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] in ("--datasets", "--methods") and len(sys.argv) < 4:
        sys.exit(__doc__)
    main(sys.argv[1:])
