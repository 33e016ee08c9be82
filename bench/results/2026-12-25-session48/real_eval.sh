# Session 48: plain FUSER on the real sets with prior v6 (models), p34 and mean(v6, p34) in one session (the surrogate
# is v8 in all three; plain FUSER does not use it), then the translation scale of each (translation_scale.py).
cd /work/main
for m in models /tmp/candidate_p34_prior_f16 /tmp/s48/e_soup34; do
  bench/run --models $m --out /tmp/s48/real/$(basename $m) --build build-foundation/bin --threads 2 \
    --datasets 3dmatch_redkitchen_frag6,3dmatch_toolbox_rgbd_clip10,rgbd_every2,rgbd_every7,rgbd_every1 \
    --scaling none --max-all-pairs-scans 60 --methods fuser
done
/usr/bin/python3 bench/results/2026-12-25-session48/translation_scale.py > bench/results/2026-12-25-session48/real/translation_scale.txt
