# Session 48: the translation scale (as translation_scale.py) of plain FUSER on held-out synthetic sets (the first 15
# sequences of rooms and near), v6 against p34; also over the pairs whose rotation is within 5 deg (the real sets' pairs are).
cd /work/main
mkdir -p /tmp/s48/syn
for set in "seed9000002??_n8" "seed9000005??_n8_8ed1ea29"; do
  for f in $(ls -d /tmp/held/$set | head -15); do
    for m in models /tmp/s48/e_p34; do [ -f /tmp/s48/syn/$(basename $f)_$(basename $m).txt ] && continue
      ./build-foundation/bin/fuser_align --method fuser --threads 2 --quiet --model $m/fuser_small_prior.safetensors \
        --out /tmp/s48/syn/$(basename $f)_$(basename $m).txt $f
    done
  done
done
/usr/bin/python3 - <<'PY'
import glob, sys
import numpy as np
sys.path.insert(0, "training")
from fuser_train.data import read_poses_txt
for label, pat in (("rooms", "seed9000002??_n8"), ("near", "seed9000005??_n8_8ed1ea29")):
    for m in ("models", "e_p34"):
        ratios = []
        for f in sorted(glob.glob(f"/tmp/held/{pat}"))[:15]:
            G = read_poses_txt(f + "/poses.txt")[1]
            P = read_poses_txt(f"/tmp/s48/syn/{f.split('/')[-1]}_{m}.txt")[1]
            for i in range(len(G)):
                for j in range(i + 1, len(G)):
                    tg = (np.linalg.inv(G[i]) @ G[j])[:3, 3]; tp = (np.linalg.inv(P[i]) @ P[j])[:3, 3]
                    Rg = (np.linalg.inv(G[i]) @ G[j])[:3, :3]; Rp = (np.linalg.inv(P[i]) @ P[j])[:3, :3]
                    re = np.degrees(np.arccos(np.clip((np.trace(Rg.T @ Rp) - 1) / 2, -1, 1)))
                    if np.linalg.norm(tg) > 0.05:
                        ratios.append((np.dot(tp, tg) / np.dot(tg, tg), re < 5))
        r = np.array(ratios)
        print(f"{label:6s} {m:8s} pairs {len(r):4d} median projected translation ratio pred/gt = {np.median(r[:, 0]):.3f}; "
              f"over the {int(r[:, 1].sum())} pairs with RE < 5 deg: {np.median(r[r[:, 1] > 0, 0]):.3f}")
PY
