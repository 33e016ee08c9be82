#!/bin/bash
# Session 21: the p10 prior (continued from p9 with translation weight 0.3), plain, with ICP and
# with the s8 surrogate (FUSER-DF), against the shipped pair (v1 prior, v2 surrogate) in the same run.
set -e
cd "$(dirname "$0")/../../.."
# s8 left training/checkpoints/ in session 22 (replaced by s10); the history has it.
s8=/tmp/s8_surrogate_f16.safetensors
git show f7cd116:training/checkpoints/s8_surrogate_f16.safetensors > "$s8"
bench/candidate.sh training/checkpoints/p10_prior_f16.safetensors "$s8" \
  bench/results/2026-12-21-session21-candidate fuser,fuser+icp,fuser-df held_p10.md
rm -f "$s8"
