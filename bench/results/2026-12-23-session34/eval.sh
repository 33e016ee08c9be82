#!/bin/bash
# Session 34: prior p18 (p17 continued 92 min, seed 31, session-32 mix) with surrogate s23 (s22
# trained 92 min against p17, seed 37, same mix), plain, with ICP and with FUSER-DF, against the
# shipped pair (p16 + s21) in the same run, on both held-out sets and four real sets. Binaries
# with the free-space check of fuser+icp (commit 4048619). P18 / S23 = the F16 exports of
# training/runs/p18 and training/runs/s23 (fuser_train.export --ckpt training/runs/p18/ckpt.pt
# --out P18 --role prior --f16; the same for s23 with --role surrogate). ~10 min on 2 cores.
set -e
cd "$(dirname "$0")/../../.."
P=${P:-training/checkpoints/p18_prior_f16.safetensors}
S=${S:-training/checkpoints/s23_surrogate_f16.safetensors}
TAG=${TAG:-p18_s23}
CANDIDATE_DATASETS=3dmatch_redkitchen_frag6,3dmatch_toolbox_rgbd_clip10,rgbd_every2,rgbd_every7 \
  FRESH_SEEDS=900000300-900000329 \
  bench/candidate.sh "$P" "$S" bench/results/2026-12-23-session34/$TAG fuser,fuser+icp,fuser-df held.md
