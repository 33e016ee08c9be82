#!/bin/bash
# Session 26: FUSER-DF with the p12 prior and the s13 surrogate (s12 continued against p12 with
# translation weight 0.3), against the shipped pair in the same run; then the scanning clips
# (PyTorch evaluate, in domain) for p12 + s13 (the v1 + v2 and p12 + s12 rows of the same clips are
# in ../2026-12-22-session25-candidate/scan_clips_df.txt: same seeds, deterministic); the paired
# comparisons; and classical-sparse, classical-full and fuser+icp (v1, p12) on the held-out sequences.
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
p=../../tmp/candidate_p12_prior_f16  # the model column bench/candidate.sh gave the held-out table
/usr/bin/python3 bench/heldout_paired.py $out/held_s13_df.md.json models $p --methods fuser-df > $out/paired_s13_vs_v2.md
/usr/bin/python3 bench/heldout_paired.py bench/results/2026-12-22-session25-candidate/held_s12_df.md.json $p $p \
  --candidate-table $out/held_s13_df.md.json --methods fuser-df > $out/paired_s13_vs_s12.md
mkdir -p /tmp/p12m
cp training/checkpoints/p12_prior_f16.safetensors /tmp/p12m/fuser_small_prior.safetensors
cp training/checkpoints/s13_surrogate_f16.safetensors /tmp/p12m/fuser_small_surrogate.safetensors
/usr/bin/python3 bench/heldout.py --build build-foundation/bin --work /tmp/held --models models,/tmp/p12m \
  --methods classical-sparse,classical-full,fuser+icp --seeds 900000200-900000229 --threads 2 --out $out/held_classical_icp.md
/usr/bin/python3 bench/heldout_paired.py $out/held_classical_icp.md.json models ../../tmp/p12m --methods fuser+icp \
  > $out/paired_icp_p12_vs_v1.md
bash $out/sample_seeds.sh > $out/sample_seeds.md
