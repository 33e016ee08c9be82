#!/bin/bash
# Session 27: surrogate s15 (s14 continued: seed 22, lr 1.5e-4, 30 min alone,
# 282 steps) against the shipped pair (v2 + v3): FUSER-DF on the 30 held-out sequences and the real sets.
# S15 = the F16 export of training/runs/surr15 (fuser_train.export --ckpt training/runs/surr15/ckpt.pt
# --out S15 --role surrogate --f16). ~12 min on 2 cores.
cd "$(dirname "$0")/../../.."
S15=${S15:-/tmp/s15_surrogate_f16.safetensors}
CANDIDATE_DATASETS=3dmatch_redkitchen_frag6,3dmatch_toolbox_rgbd_clip10,rgbd_every2,rgbd_every7 \
  bench/candidate.sh models/fuser_small_prior.safetensors "$S15" bench/results/2026-12-22-session27-s15 fuser-df held_s15_df.md
