#!/bin/bash
# Session 30: prior p14 (p12 continued: seed 20, lr 1.5e-4, translation weight 0.5 instead of 0.3,
# on p12's own mix, so that it separates the two changes p13 made at once) with the shipped surrogate s16 (trained
# against p12), plain, with ICP and with FUSER-DF, against the shipped pair in the same run; then the
# scanning clips (PyTorch evaluate, in domain). P14 = the F16 export of training/runs/p14 (not committed: export it first)
# (fuser_train.export --ckpt training/runs/p14/ckpt.pt --out P14 --role prior --f16). ~8 min on 2 cores.
set -e
cd "$(dirname "$0")/../../.."
P14=${P14:-/tmp/p14_prior_f16.safetensors}
out=bench/results/2026-12-23-session30-p14
CANDIDATE_DATASETS=3dmatch_redkitchen_frag6,3dmatch_toolbox_rgbd_clip10,rgbd_every2,rgbd_every7 \
  bench/candidate.sh "$P14" models/fuser_small_surrogate.safetensors $out fuser,fuser+icp,fuser-df held_p14.md
for m in models/fuser_small_prior.safetensors "$P14"; do
  echo "== $m: scan clips, frame gap 0.1-0.5 s (seeds 900000300-900000319, 10 scans)"
  PYTHONPATH=training /usr/bin/python3 -m fuser_train.evaluate --model $m --synthetic 900000300-900000319 --scans 10 \
    --synth-settings '{"mode":"scan","frame_gap":[0.1,0.5]}' --threads 2 | grep '^mean .*all'
done | tee $out/scan_clips.txt
