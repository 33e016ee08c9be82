#!/bin/bash
# Session 25: FUSER-DF with the p12 prior and the s12 surrogate (trained against p12 on p12's data
# mix, continued from s10), against the shipped pair in the same run; then the scanning clips
# (PyTorch evaluate, in domain) for v1 + v2, p12 + s10 and p12 + s12.
# s10 is in the history: git show 2b2e8ba:training/checkpoints/s10_surrogate_f16.safetensors > /tmp/s10_surrogate_f16.safetensors
# s12 is in the history (replaced by s13 in session 26): git show d1187f1:training/checkpoints/s12_surrogate_f16.safetensors > training/checkpoints/s12_surrogate_f16.safetensors
set -e
cd "$(dirname "$0")/../../.."
out=bench/results/2026-12-22-session25-candidate
s10=${S10:-/tmp/s10_surrogate_f16.safetensors}
[ -f "$s10" ] || git show 2b2e8ba:training/checkpoints/s10_surrogate_f16.safetensors > "$s10"
CANDIDATE_DATASETS=3dmatch_redkitchen_frag6,3dmatch_toolbox_rgbd_clip10,rgbd_every2,rgbd_every7,synth_10 \
  bench/candidate.sh training/checkpoints/p12_prior_f16.safetensors training/checkpoints/s12_surrogate_f16.safetensors \
  $out fuser-df held_s12_df.md
for pair in models/fuser_small_prior.safetensors:models/fuser_small_surrogate.safetensors \
            training/checkpoints/p12_prior_f16.safetensors:$s10 \
            training/checkpoints/p12_prior_f16.safetensors:training/checkpoints/s12_surrogate_f16.safetensors; do
  echo "== ${pair%%:*} + ${pair##*:}: scan clips, frame gap 0.1-0.5 s (seeds 900000300-900000319, 10 scans)"
  PYTHONPATH=training /usr/bin/python3 -m fuser_train.evaluate --model ${pair%%:*} --surrogate ${pair##*:} \
    --synthetic 900000300-900000319 --scans 10 --synth-settings '{"mode":"scan","frame_gap":[0.1,0.5]}' --threads 2 \
    | grep '^mean .*all'
done | tee $out/scan_clips_df.txt
