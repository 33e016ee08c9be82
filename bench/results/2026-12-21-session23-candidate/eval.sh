#!/bin/bash
# Session 23: the p11 prior (continued from p10, same recipe), plain, with ICP and with the s10
# surrogate (trained against p10), against the shipped pair (v1 prior, v2 surrogate) in the same run.
# p11 left training/checkpoints in session 24: git show ccecde2:training/checkpoints/p11_prior_f16.safetensors
# s10 left training/checkpoints in session 25: git show 2b2e8ba:training/checkpoints/s10_surrogate_f16.safetensors > training/checkpoints/s10_surrogate_f16.safetensors
set -e
cd "$(dirname "$0")/../../.."
bench/candidate.sh training/checkpoints/p11_prior_f16.safetensors training/checkpoints/s10_surrogate_f16.safetensors \
  bench/results/2026-12-21-session23-candidate fuser,fuser+icp,fuser-df held_p11.md
