"""REPORT.md and the ECDF plots from the run records (every number is read from them)."""
import math
import os
import sys

from .methods import BASELINES

NO_MODEL = "no trained model"
ROT_T = ("3", "5", "10", "30", "45")
TRANS_T = ("0.05", "0.1", "0.25", "0.5", "0.75")


def _f(v, prec=1):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    return f"{v:.{prec}f}"


def _ratio(base, x):
    if base is None or x is None or x <= 0:
        return "-"
    return f"{base / x:.2f}x"


def _accuracy_row(r):
    """None when the run has no accuracy to show, else the 'all pairs' summary."""
    if r.get("status") != "ok" or "metrics" not in r:
        return None
    return r["metrics"]["all"]


def _status_text(r):
    if r.get("status") != "ok":
        return f"{r.get('status')}: {r.get('reason', '')}".strip()
    if not r.get("accuracy_valid", True):
        return NO_MODEL
    return ""


def scannet_table(runs):
    head = ("| method | #pairs | RE<3° | RE<5° | RE<10° | RE<30° | RE<45° | mean RE (°) | median RE (°) "
            "| TE<0.05 | TE<0.1 | TE<0.25 | TE<0.5 | TE<0.75 | mean TE (m) | median TE (m) |")
    lines = [head, "|" + "---|" * 16]
    for r in runs:
        pairs = r.get("num_pair_registrations")
        s = _accuracy_row(r)
        note = _status_text(r)
        if s is None or note:
            lines.append(f"| {r['method']} | {pairs if pairs is not None else '-'} | {note} |" + " |" * 13)
            continue
        cells = [_f(s["rotation_ecdf_deg"][t]) for t in ROT_T] + [_f(s["mean_re_deg"], 2), _f(s["median_re_deg"], 2)]
        cells += [_f(s["translation_ecdf_m"][t]) for t in TRANS_T] + [_f(s["mean_te_m"], 3), _f(s["median_te_m"], 3)]
        lines.append(f"| {r['method']} | {pairs} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def rr_table(runs):
    lines = ["| method | RR (%) | RR overlap>30% (%) | RR scaled (%) | mean RE (°) | mean TE (cm) | failed pairs |",
             "|---|---|---|---|---|---|---|"]
    for r in runs:
        s = _accuracy_row(r)
        note = _status_text(r)
        if s is None or note:
            lines.append(f"| {r['method']} | {note} | | | | | |")
            continue
        ov = r["metrics"].get("overlapping")
        te = s["mean_te_m"]
        lines.append(f"| {r['method']} | {_f(s['rr'])} | {_f(ov['rr']) + ' (' + str(ov['num_pairs']) + ' pairs)' if ov else '-'} "
                     f"| {_f(s.get('rr_scaled'))} | {_f(s['mean_re_deg'], 2)} | {_f(te * 100 if te is not None else None, 2)} "
                     f"| {s['num_failed_pairs']}/{s['num_pairs']} |")
    return "\n".join(lines)


def runtime_table(runs):
    by = {r["method"]: r for r in runs if r.get("status") == "ok"}
    base_cf, base_o3 = by.get("classical-full"), by.get("open3d-tutorial")
    lines = ["| method | #pairs | wall (s) | CPU user+sys (s) | peak RSS (MB) | own time (s) "
             "| speed-up vs classical-full (wall / CPU) | speed-up vs Open3D tutorial (wall / CPU) |",
             "|---|---|---|---|---|---|---|---|"]
    for r in runs:
        if r["method"] in BASELINES:
            continue
        if r.get("status") != "ok":
            lines.append(f"| {r['method']} | | {r.get('status')}: {r.get('reason', '')} | | | | | |")
            continue
        sp_cf = sp_o3 = "-"
        if base_cf:
            sp_cf = f"{_ratio(base_cf['wall_s'], r['wall_s'])} / {_ratio(base_cf['cpu_s'], r['cpu_s'])}"
        if base_o3:
            sp_o3 = f"{_ratio(base_o3['wall_s'], r['wall_s'])} / {_ratio(base_o3['cpu_s'], r['cpu_s'])}"
        pairs = r.get("num_pair_registrations")
        lines.append(f"| {r['method']} | {pairs if pairs is not None else '-'} | {_f(r['wall_s'], 2)} | {_f(r['cpu_s'], 2)} "
                     f"| {_f(r['peak_rss_mb'], 0)} | {_f(r.get('internal_seconds'), 2)} | {sp_cf} | {sp_o3} |")
    return "\n".join(lines)


def scaling_table(scaling):
    ns = sorted({r["num_scans"] for r in scaling})
    methods = [m for m in ("fuser", "fuser-df") if any(r["method"] == m for r in scaling)]
    head = "| method | " + " | ".join(f"N={n} wall (s)" for n in ns) + " | " + " | ".join(f"N={n} peak RSS (MB)" for n in ns) + " |"
    lines = [head, "|" + "---|" * (1 + 2 * len(ns))]
    for m in methods:
        cells_t, cells_m = [], []
        for n in ns:
            r = next((x for x in scaling if x["method"] == m and x["num_scans"] == n), None)
            if r is None or r.get("status") != "ok":
                cells_t.append("-" if r is None else r.get("status", "-"))
                cells_m.append("-")
            else:
                cells_t.append(_f(r["wall_s"], 2) + f" (CPU {_f(r['cpu_s'], 1)})")
                cells_m.append(_f(r["peak_rss_mb"], 0))
        lines.append(f"| {m} | " + " | ".join(cells_t) + " | " + " | ".join(cells_m) + " |")
    return "\n".join(lines)


def ecdf_plot(dataset, runs, path):
    """Draws the RE / TE ECDFs; returns how many runs it drew (0 without matplotlib)."""
    try:
        import matplotlib
    except ImportError:
        print(f"bench: matplotlib not installed (apt-get install python3-matplotlib); no ECDF plot for {dataset}",
              file=sys.stderr)
        return 0
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    plotted = 0
    for r in runs:
        if r.get("status") != "ok" or not r.get("accuracy_valid", True) or not r.get("pairs"):
            continue
        for ax, key, xmax in ((axes[0], "re_deg", 45.0), (axes[1], "te_m", 0.75)):
            v = np.array([p[key] if p[key] is not None else np.inf for p in r["pairs"]], float)
            x = np.sort(v)
            y = 100.0 * np.arange(1, len(x) + 1) / len(x)
            fin = np.isfinite(x)
            ax.step(np.concatenate([[0.0], np.minimum(x[fin], xmax * 1.05)]),
                    np.concatenate([[0.0], y[fin]]), where="post", label=r["method"])
        plotted += 1
    axes[0].set(xlabel="rotation error (deg)", ylabel="% of pairs", xlim=(0, 45), ylim=(0, 100), title=f"{dataset}: RE ECDF")
    axes[1].set(xlabel="translation error (m)", ylabel="% of pairs", xlim=(0, 0.75), ylim=(0, 100), title=f"{dataset}: TE ECDF")
    for ax in axes:
        ax.grid(alpha=0.3)
    if plotted:
        axes[1].legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return plotted


def write_report(out_dir, meta, datasets, runs, scaling):
    lines = [f"# pcl_fuser benchmark — {meta['date']}{' (quick)' if meta['quick'] else ''}", ""]
    mi = meta["machine"]
    lines += [f"- Machine: {mi.get('Model name', '?')}, {mi.get('CPU(s)', mi.get('os_cpu_count'))} CPUs, "
              f"{mi.get('mem_total_gb', '?')} GB; threads per method: {meta['threads']}.",
              f"- Load average (1/5/15 min) at start {meta['load_start']}, at end {meta['load_end']} "
              "(other jobs share this machine: wall times include their contention; CPU times less so).",
              f"- Commit {meta['git_commit']}; command `{meta['command']}`; total {meta['total_s']:.0f} s.",
              f"- FUSER models: {meta['models']}." + ("" if meta["models_trained"] else
              f" Runs that use random weights show their accuracy as \"{NO_MODEL}\"; their timings are real (same network size)."),
              f"- Synthetic sequences: fuser_train.synth with benchmark seeds 900000000 + N (training uses seeds < 10^6).",
              "- Metrics: fuser_eval (all pairs i<j, relative poses); cross-checked against fuser_train.metrics: "
              f"{meta['checks_agree']}/{meta['checks_total']} runs agree.", ""]
    for d in datasets:
        lines += [f"## {d.name}" + (f" ({d.num_scans} scans)" if d.path else ""), "", f"{d.note}", ""]
        rs = [r for r in runs if r["dataset"] == d.name]
        if not d.path or not rs:
            continue
        lines += ["(a) ScanNet-style table (all pairs; ECDF values in % of pairs)", "", scannet_table(rs), "",
                  "(b) 3DMatch-style table", "", rr_table(rs), "",
                  "(c) runtime (each method one process: file reading included; own time = the method's own "
                  "registration timer)", "", runtime_table(rs), ""]
        png = f"plots/ecdf_{d.name}.png"
        if ecdf_plot(d.name, rs, os.path.join(out_dir, png)):
            lines += [f"(e) ![ECDF {d.name}]({png})", ""]
    if scaling:
        lines += ["## (d) scaling: FUSER on N synthetic scans", "",
                  f"fuser_align with {meta['models']}; wall time (CPU user+sys) and peak RSS per run.", "",
                  scaling_table(scaling), ""]
    skipped = [r for r in runs if r.get("status") == "skipped"]
    if skipped:
        lines += ["## skipped runs", ""] + [f"- {r['dataset']} / {r['method']}: {r['reason']}" for r in skipped] + [""]
    with open(os.path.join(out_dir, "REPORT.md"), "w") as f:
        f.write("\n".join(lines))
