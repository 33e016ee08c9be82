#!/bin/bash
# Session 20: the p9 prior (continued from p8), plain, with ICP and with the s8 surrogate (FUSER-DF),
# against the shipped pair (v1 prior, v2 surrogate) in the same run.
set -e
cd "$(dirname "$0")/../../.."
bench/candidate.sh training/checkpoints/p9_prior_f16.safetensors training/checkpoints/s8_surrogate_f16.safetensors \
  bench/results/2026-12-21-session20-candidate fuser,fuser+icp,fuser-df held_p9.md
