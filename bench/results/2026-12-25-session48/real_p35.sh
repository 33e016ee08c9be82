# Session 48, last minutes: p35 (v6 + 45 min on lineage_cluttered) on the real sets, plain FUSER, as real_eval.sh, and its
# translation scale beside v6's (translation_scale.py reads /tmp/s48/real/<name>).
while [ ! -f /tmp/s49/p35.done ]; do sleep 10; done
cd /work/main
mkdir -p /tmp/s48/e_p35
cp /tmp/s49/p35_prior_f16.safetensors /tmp/s48/e_p35/fuser_small_prior.safetensors
cp models/fuser_small_surrogate.safetensors /tmp/s48/e_p35/
bench/run --models /tmp/s48/e_p35 --out /tmp/s48/real/e_p35 --build build-foundation/bin --threads 2 \
  --datasets 3dmatch_redkitchen_frag6,3dmatch_toolbox_rgbd_clip10,rgbd_every2,rgbd_every7,rgbd_every1 \
  --scaling none --max-all-pairs-scans 60 --methods fuser
sed 's/("models", "candidate_p34_prior_f16", "e_soup34")/("models", "e_p35")/' bench/results/2026-12-25-session48/translation_scale.py \
  | /usr/bin/python3 - > bench/results/2026-12-25-session48/real/translation_scale_p35.txt
/usr/bin/python3 - <<'PY' > bench/results/2026-12-25-session48/real/plain_fuser_p35.md
import json
d = json.load(open("/tmp/s48/real/e_p35/summary.json"))
print("| p35 | " + " | ".join(f"{r['metrics']['all']['rr']:.0f}% {r['metrics']['all']['median_re_deg']:.2f} / "
                             f"{100 * r['metrics']['all']['median_te_m']:.2f}" for r in d["runs"]) + " |")
PY
