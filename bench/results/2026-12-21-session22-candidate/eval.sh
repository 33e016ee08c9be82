#!/bin/bash
# Session 22: FUSER-DF with the p10 prior and the s10 surrogate (trained against p10, continued
# from s8), against the shipped pair (v1 prior, v2 surrogate) in the same run.
# s10 left training/checkpoints in session 25: git show 2b2e8ba:training/checkpoints/s10_surrogate_f16.safetensors > training/checkpoints/s10_surrogate_f16.safetensors
set -e
cd "$(dirname "$0")/../../.."
bench/candidate.sh training/checkpoints/p10_prior_f16.safetensors training/checkpoints/s10_surrogate_f16.safetensors \
  bench/results/2026-12-21-session22-candidate fuser-df held_s10_df.md
