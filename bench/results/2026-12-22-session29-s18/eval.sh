#!/bin/bash
# Session 29: the pair p13 + s18 (s18 = the shipped s16 continued against p13 on p13's mix,
# translation weight 0.6) against the shipped pair: FUSER-DF on the 30 held-out sequences and the
# real sets. P13 / S18 = F16 exports of training/runs/p13 and training/runs/surr18
# (fuser_train.export --ckpt ... --role prior|surrogate --f16). ~3 min on 2 cores.
set -e
cd "$(dirname "$0")/../../.."
P13=${P13:-training/checkpoints/p13_prior_f16.safetensors}
S18=${S18:-/tmp/s18_surrogate_f16.safetensors}
CANDIDATE_DATASETS=3dmatch_redkitchen_frag6,3dmatch_toolbox_rgbd_clip10,rgbd_every2,rgbd_every7 CANDIDATE_METHODS=identity,fuser-df \
  bench/candidate.sh "$P13" "$S18" bench/results/2026-12-22-session29-s18 fuser-df held_s18_df.md
