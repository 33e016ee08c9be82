#!/bin/bash
# Session 26: FUSER-DF with the p12 prior and the s13 surrogate (s12 continued against p12 with
# translation weight 0.3), against the shipped pair in the same run; then the scanning clips
# (PyTorch evaluate, in domain) for p12 + s13 (the v1 + v2 and p12 + s12 rows of the same clips are
# in ../2026-12-22-session25-candidate/scan_clips_df.txt: same seeds, deterministic).
set -e
cd "$(dirname "$0")/../../.."
out=bench/results/2026-12-22-session26-candidate
CANDIDATE_DATASETS=3dmatch_redkitchen_frag6,3dmatch_toolbox_rgbd_clip10,rgbd_every2,rgbd_every7,synth_10 \
  bench/candidate.sh training/checkpoints/p12_prior_f16.safetensors training/checkpoints/s13_surrogate_f16.safetensors \
  $out fuser-df held_s13_df.md
echo "== p12 + s13: scan clips, frame gap 0.1-0.5 s (seeds 900000300-900000319, 10 scans)" | tee $out/scan_clips_df.txt
PYTHONPATH=training /usr/bin/python3 -m fuser_train.evaluate --model training/checkpoints/p12_prior_f16.safetensors \
  --surrogate training/checkpoints/s13_surrogate_f16.safetensors \
  --synthetic 900000300-900000319 --scans 10 --synth-settings '{"mode":"scan","frame_gap":[0.1,0.5]}' --threads 2 \
  | grep '^mean .*all' | tee -a $out/scan_clips_df.txt
