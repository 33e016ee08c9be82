# Session 48: per real RGB-D set and prior, the median over scan pairs (GT baseline > 5 cm) of the predicted relative
# translation projected on the true one, over the true one's squared length: 1 = the right scale, < 1 too short.
# Reads real_eval.sh's outputs under /tmp/s48/real. Run from the repository root.
import glob
import sys

import numpy as np

sys.path.insert(0, "training")
from fuser_train.data import read_poses_txt  # noqa: E402

for ds in ("3dmatch_toolbox_rgbd_clip10", "rgbd_every2", "rgbd_every7", "rgbd_every1"):
    gt = (glob.glob(f"/tmp/s48/real/models/tmp/data/{ds}/poses.txt") or glob.glob(f"../shared/data/{ds}/poses.txt"))[0]
    G = read_poses_txt(gt)[1]
    for n in ("models", "candidate_p34_prior_f16", "e_soup34"):
        P = read_poses_txt(f"/tmp/s48/real/{n}/tmp/poses/{ds}__fuser.txt")[1]
        ratios = []
        for i in range(len(G)):
            for j in range(i + 1, len(G)):
                tg = (np.linalg.inv(G[i]) @ G[j])[:3, 3]
                tp = (np.linalg.inv(P[i]) @ P[j])[:3, 3]
                if np.linalg.norm(tg) > 0.05:
                    ratios.append(np.dot(tp, tg) / np.dot(tg, tg))
        print(f"{ds:28s} {n:24s} pairs {len(ratios):4d} median projected translation ratio pred/gt = {np.median(ratios):.3f}")
