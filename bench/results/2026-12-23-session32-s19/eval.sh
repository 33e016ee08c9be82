#!/bin/bash
# Session 32, after shipping: the shipped prior v4 (p16) with the previous surrogate s19 (trained
# against p13) against the shipped pair (p16 + s21): how much of FUSER-DF's gain is the surrogate's.
# FUSER-DF only, ~3 min on 2 cores.
set -e
cd "$(dirname "$0")/../../.."
CANDIDATE_METHODS=identity,fuser-df CANDIDATE_DATASETS=3dmatch_redkitchen_frag6,3dmatch_toolbox_rgbd_clip10,rgbd_every2,rgbd_every7 \
  bench/candidate.sh models/fuser_small_prior.safetensors training/checkpoints/s19_surrogate_f16.safetensors \
  bench/results/2026-12-23-session32-s19 fuser-df held_p16_s19.md
