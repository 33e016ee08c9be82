#!/bin/bash
# Session 28: surrogate s17 (s16 continued: seed 24, lr 1.5e-4, stopped by SIGTERM at 56 min (lr 8e-6), the first ~25 beside CI,
# 336 steps) against the shipped pair (v2 + v4 = s16): FUSER-DF on the 30 held-out sequences and the real sets.
# S17 = the F16 export of training/runs/surr17 (fuser_train.export --ckpt training/runs/surr17/ckpt.pt
# --out S17 --role surrogate --f16). ~2 min on 2 cores.
cd "$(dirname "$0")/../../.."
S17=${S17:-/tmp/s17_surrogate_f16.safetensors}
CANDIDATE_DATASETS=3dmatch_redkitchen_frag6,3dmatch_toolbox_rgbd_clip10,rgbd_every2,rgbd_every7 \
  bench/candidate.sh models/fuser_small_prior.safetensors "$S17" bench/results/2026-12-22-session28-s17 fuser-df held_s17_df.md
