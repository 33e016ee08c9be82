#!/bin/bash
# Session 36: weight averages ("model soups", fuser_train.average) against the shipped pair
# (p16 + s21) in the same run: both held-out sets, the held-out fragment set and four real sets.
# P = mean of the priors p16, p17, p18, p19, p20 (sessions 32-35, all trained on from p16);
# S = mean of the surrogates s21, s22, s23 (s22 and s23 trained on from s21):
#   python3 -m fuser_train.average --f16 --out P training/checkpoints/p16_prior_f16.safetensors \
#     training/checkpoints/p17_prior_f16.safetensors training/runs/p18/prior_f16.safetensors \
#     training/runs/p19/prior_f16.safetensors training/runs/p20/prior_f16.safetensors
#   python3 -m fuser_train.average --f16 --out S training/checkpoints/s21_surrogate_f16.safetensors \
#     training/checkpoints/s22_surrogate_f16.safetensors training/runs/s23/surrogate_f16.safetensors
# ~20 min on 2 cores.
set -e
cd "$(dirname "$0")/../../.."
P=${P:-training/runs/soupA_prior_f16.safetensors}
S=${S:-training/runs/soupSA_surrogate_f16.safetensors}
TAG=${TAG:-soupA_SA}
CANDIDATE_DATASETS=3dmatch_redkitchen_frag6,3dmatch_toolbox_rgbd_clip10,rgbd_every2,rgbd_every7 \
  FRESH_SEEDS=900000300-900000329 FRAG_SEEDS=900000400-900000429 \
  bench/candidate.sh "$P" "$S" bench/results/2026-12-24-session36/$TAG fuser,fuser+icp,fuser-df held.md
