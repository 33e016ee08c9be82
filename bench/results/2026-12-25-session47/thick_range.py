# Session 47: median patch thickness (mm) and edge share by range bin, real against generated scans (uses bench/scan_stats.py).
# cd /work/main && /usr/bin/python3 bench/results/2026-12-25-session47/thick_range.py clip10_s4=DIR "rooms=/tmp/held/seed9000002??_n8" redkitchen=../shared/data/3dmatch_redkitchen_frag6 "frag=/tmp/held/seed9000004??_n6_*"
import sys, glob, numpy as np
sys.path.insert(0, "bench"); sys.path.insert(0, "training")
import scan_stats as ss
from fuser_train.data import load_folder
bins = [0.5, 1.0, 1.5, 2.0, 2.5, 3.0, 3.5, 4.5]
for spec in sys.argv[1:]:
    name, _, pat = spec.partition("=")
    th = [[] for _ in bins[:-1]]; sv_all = [[] for _ in bins[:-1]]
    for f in sorted(glob.glob(pat)):
        seq = load_folder(f)
        for c in seq.clouds[:3]:
            p = np.asarray(c, np.float64); p = p[np.isfinite(p).all(1)]
            q = ss.cell_means(p, ss.GRID)[0]
            mu, inv, cnt = ss.cell_means(q, ss.CELL)
            sv, thick, n, cov = ss.patch_stats(q)
            r = np.linalg.norm(mu[cnt >= ss.MIN_PATCH], axis=1)
            b = np.digitize(r, bins) - 1
            for k in range(len(bins) - 1):
                m = b == k
                sv_all[k] += list(sv[m]); th[k] += list(thick[m & (sv < 0.05)] * 1000)
    print(name, " ".join(f"{bins[k]}-{bins[k+1]}m: n{len(sv_all[k])} th{np.median(th[k]) if th[k] else float('nan'):.1f} edge{np.mean(np.array(sv_all[k])>0.05) if sv_all[k] else float('nan'):.2f}" for k in range(len(bins)-1)))
