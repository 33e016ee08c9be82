#!/bin/bash
# Session 20: the p9 prior (continued from p8), plain, with ICP and with the s8 surrogate (FUSER-DF),
# against the shipped pair (v1 prior, v2 surrogate) in the same run.
set -e
cd "$(dirname "$0")/../../.."
# s8 left training/checkpoints/ in session 22 (replaced by s10); the history has it.
s8=/tmp/s8_surrogate_f16.safetensors
git show f7cd116:training/checkpoints/s8_surrogate_f16.safetensors > "$s8"
# p9 left training/checkpoints/ in session 21 (replaced by p10); the history has it.
p9=/tmp/p9_prior_f16.safetensors
git show 80770ae:training/checkpoints/p9_prior_f16.safetensors > "$p9"
bench/candidate.sh "$p9" "$s8" \
  bench/results/2026-12-21-session20-candidate fuser,fuser+icp,fuser-df held_p9.md
rm -f "$p9" "$s8"
