#!/bin/bash
# Session 32: prior p16 (p15 continued 95 min, seed 22, on p15's mix) with surrogate s21 (s19 trained
# 95 min against p15, seed 28, same mix), plain, with ICP and with FUSER-DF, against the shipped pair
# (p13 + s19) in the same run. P16 / S21 = the F16 exports of training/runs/p16 and training/runs/s21
# (fuser_train.export --ckpt training/runs/p16/ckpt.pt --out P16 --role prior --f16;
#  fuser_train.export --ckpt training/runs/s21/ckpt.pt --out S21 --role surrogate --f16).
# ~6 min on 2 cores.
set -e
cd "$(dirname "$0")/../../.."
P16=${P16:-training/checkpoints/p16_prior_f16.safetensors}
S21=${S21:-training/checkpoints/s21_surrogate_f16.safetensors}
CANDIDATE_DATASETS=3dmatch_redkitchen_frag6,3dmatch_toolbox_rgbd_clip10,rgbd_every2,rgbd_every7 \
  bench/candidate.sh "$P16" "$S21" bench/results/2026-12-23-session32 fuser,fuser+icp,fuser-df held_p16_s21.md
