#!/bin/bash
# Session 27: surrogate s14 (s13 continued against the shipped prior v2 = p12 with translation weight 0.6,
# 273 steps) against the shipped pair (v2 + v3): FUSER-DF on the 30 held-out sequences and the real sets.
# S14 = the F16 export of training/runs/surr14 (fuser_train.export --ckpt training/runs/surr14/ckpt.pt
# --out S14 --role surrogate --f16). ~12 min on 2 cores.
cd "$(dirname "$0")/../../.."
S14=${S14:-/tmp/s14_surrogate_f16.safetensors}
CANDIDATE_DATASETS=3dmatch_redkitchen_frag6,3dmatch_toolbox_rgbd_clip10,rgbd_every2,rgbd_every7 \
  bench/candidate.sh models/fuser_small_prior.safetensors "$S14" bench/results/2026-12-22-session27-s14 fuser-df held_s14_df.md
