# Session 48: synthetic_scale.sh's ratio over the pairs that overlap (> 30% both ways, fuser_train.overlap) and whose
# rotation is within 5 deg, with their median baseline; reads /tmp/s48/syn (synthetic_scale.sh). Output: overlap_scale.txt.
import glob, sys
import numpy as np
sys.path.insert(0, "training")
from fuser_train.data import read_poses_txt, load_folder
from fuser_train.overlap import overlap_matrix
for label, pat in (("rooms", "seed9000002??_n8"), ("near", "seed9000005??_n8_8ed1ea29")):
    for m in ("models", "e_p34"):
        rows = []
        for f in sorted(glob.glob(f"/tmp/held/{pat}"))[:15]:
            seq = load_folder(f)
            ov = overlap_matrix(seq)
            G = seq.poses
            P = read_poses_txt(f"/tmp/s48/syn/{f.split('/')[-1]}_{m}.txt")[1]
            for i in range(len(G)):
                for j in range(i + 1, len(G)):
                    tg = (np.linalg.inv(G[i]) @ G[j])[:3, 3]; tp = (np.linalg.inv(P[i]) @ P[j])[:3, 3]
                    Rg = (np.linalg.inv(G[i]) @ G[j])[:3, :3]; Rp = (np.linalg.inv(P[i]) @ P[j])[:3, :3]
                    re = np.degrees(np.arccos(np.clip((np.trace(Rg.T @ Rp) - 1) / 2, -1, 1)))
                    if np.linalg.norm(tg) > 0.05:
                        rows.append((np.dot(tp, tg) / np.dot(tg, tg), re < 5, min(ov[i, j], ov[j, i]) > 0.3, np.linalg.norm(tg)))
        r = np.array(rows)
        sel = (r[:, 1] > 0) & (r[:, 2] > 0)
        print(f"{label:6s} {m:8s} pairs {len(r):4d}; overlap > 30%: {int(r[:, 2].sum())}, ratio {np.median(r[r[:, 2] > 0, 0]):.3f}; "
              f"and RE < 5 deg: {int(sel.sum())}, ratio {np.median(r[sel, 0]):.3f}, median |t| {np.median(r[sel, 3]):.2f} m")
