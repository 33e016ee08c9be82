#!/bin/bash
# Session 19: the p8 prior with the s8 surrogate (FUSER-DF) against the shipped pair (v1 prior, v2 surrogate).
set -e
cd "$(dirname "$0")/../../.."
# s8 left training/checkpoints/ in session 22 (replaced by s10); the history has it.
s8=/tmp/s8_surrogate_f16.safetensors
git show f7cd116:training/checkpoints/s8_surrogate_f16.safetensors > "$s8"
# p8 left training/checkpoints/ in session 20 (replaced by p9); the history has it.
p8=/tmp/p8_prior_f16.safetensors
git show 426ef97:training/checkpoints/p8_prior_f16.safetensors > "$p8"
bench/candidate.sh "$p8" "$s8" \
  bench/results/2026-12-21-session19-candidate fuser-df held_s8_df.md
rm -f "$p8" "$s8"
