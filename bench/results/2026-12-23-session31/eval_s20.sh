#!/bin/bash
# Session 31: the pair p13 + s20 (s20 = s19 continued against p13 on p13's mix at translation weight
# 1.0, seed 27, 65 min) against the shipped pair (p12 + s16): FUSER-DF on the 30 held-out sequences and
# the real sets. S20 = the F16 export of training/runs/s20 (not committed: export it first)
# (fuser_train.export --ckpt training/runs/s20/ckpt.pt --out S20 --role surrogate --f16). ~3 min on 2 cores.
# Run before the pair was shipped (models/ = p12 + s16 then).
set -e
cd "$(dirname "$0")/../../.."
P13=${P13:-training/checkpoints/p13_prior_f16.safetensors}
S20=${S20:-/tmp/s20_surrogate_f16.safetensors}
CANDIDATE_DATASETS=3dmatch_redkitchen_frag6,3dmatch_toolbox_rgbd_clip10,rgbd_every2,rgbd_every7 CANDIDATE_METHODS=identity,fuser-df \
  bench/candidate.sh "$P13" "$S20" bench/results/2026-12-23-session31 fuser-df held_s20_df.md
