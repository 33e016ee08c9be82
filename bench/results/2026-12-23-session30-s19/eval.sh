#!/bin/bash
# Session 30: the pair p13 + s19 (s19 = the shipped s16 continued against p13 on p13's mix at
# translation weight 1.0, 48 min) against the shipped pair: FUSER-DF on the 30 held-out sequences and
# the real sets. S19 = training/checkpoints/s19_surrogate_f16.safetensors, the F16 export of training/runs/s19
# (fuser_train.export --ckpt training/runs/s19/ckpt.pt --out S19 --role surrogate --f16). ~3 min on 2 cores.
set -e
cd "$(dirname "$0")/../../.."
P13=${P13:-training/checkpoints/p13_prior_f16.safetensors}
S19=${S19:-training/checkpoints/s19_surrogate_f16.safetensors}
CANDIDATE_DATASETS=3dmatch_redkitchen_frag6,3dmatch_toolbox_rgbd_clip10,rgbd_every2,rgbd_every7 CANDIDATE_METHODS=identity,fuser-df \
  bench/candidate.sh "$P13" "$S19" bench/results/2026-12-23-session30-s19 fuser-df held_s19_df.md
