#!/bin/bash
# Session 28: surrogate s16 (s15 continued: seed 23, lr 1.5e-4, 90 min alone,
# 821 steps) against the shipped pair (v2 + v3): FUSER-DF on the 30 held-out sequences and the real sets.
# S16 = the F16 export of training/runs/surr16 (fuser_train.export --ckpt training/runs/surr16/ckpt.pt
# --out S16 --role surrogate --f16). ~12 min on 2 cores.
cd "$(dirname "$0")/../../.."
S16=${S16:-/tmp/s16_surrogate_f16.safetensors}
CANDIDATE_DATASETS=3dmatch_redkitchen_frag6,3dmatch_toolbox_rgbd_clip10,rgbd_every2,rgbd_every7 \
  bench/candidate.sh models/fuser_small_prior.safetensors "$S16" bench/results/2026-12-22-session28-s16 fuser-df held_s16_df.md
