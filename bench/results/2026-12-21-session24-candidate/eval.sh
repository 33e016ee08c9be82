#!/bin/bash
# Session 24: the p12 prior (p11 continued with hand-held scanning clips in the mix: synth mode
# "scan" with frame_gap), plain, with ICP and with the s10 surrogate (trained against p10), against
# the shipped pair in the same run; then the scanning clips themselves (PyTorch evaluate, in domain).
# p11 is in the history: git show ccecde2:training/checkpoints/p11_prior_f16.safetensors > training/checkpoints/p11_prior_f16.safetensors
# s10 left training/checkpoints in session 25: git show 2b2e8ba:training/checkpoints/s10_surrogate_f16.safetensors > training/checkpoints/s10_surrogate_f16.safetensors
set -e
cd "$(dirname "$0")/../../.."
out=bench/results/2026-12-21-session24-candidate
CANDIDATE_DATASETS=3dmatch_redkitchen_frag6,3dmatch_toolbox_rgbd_clip10,rgbd_every2,rgbd_every7,synth_10 \
  bench/candidate.sh training/checkpoints/p12_prior_f16.safetensors training/checkpoints/s10_surrogate_f16.safetensors \
  $out fuser,fuser+icp,fuser-df held_p12.md
for m in models/fuser_small_prior.safetensors training/checkpoints/p11_prior_f16.safetensors \
         training/checkpoints/p12_prior_f16.safetensors; do
  echo "== $m: scan clips, frame gap 0.1-0.5 s (seeds 900000300-900000319, 10 scans)"
  PYTHONPATH=training /usr/bin/python3 -m fuser_train.evaluate --model $m --synthetic 900000300-900000319 --scans 10 \
    --synth-settings '{"mode":"scan","frame_gap":[0.1,0.5]}' --threads 2 | grep '^mean .*all'
done | tee $out/scan_clips.txt
