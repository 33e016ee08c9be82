#!/bin/bash
# Session 33: prior p17 (p16 continued 98 min, seed 23, on p15's mix) with surrogate s22 (s21 trained
# 98 min against p16, seed 29, same mix), plain, with ICP and with FUSER-DF, against the shipped pair
# (p16 + s21) in the same run. P17 / S22 = the F16 exports of training/runs/p17 and training/runs/s22
# (fuser_train.export --ckpt training/runs/p17/ckpt.pt --out P17 --role prior --f16;
#  fuser_train.export --ckpt training/runs/s22/ckpt.pt --out S22 --role surrogate --f16).
# ~6 min on 2 cores.
set -e
cd "$(dirname "$0")/../../.."
P17=${P17:-training/checkpoints/p17_prior_f16.safetensors}
S22=${S22:-training/checkpoints/s22_surrogate_f16.safetensors}
CANDIDATE_DATASETS=3dmatch_redkitchen_frag6,3dmatch_toolbox_rgbd_clip10,rgbd_every2,rgbd_every7 \
  bench/candidate.sh "$P17" "$S22" bench/results/2026-12-23-session33 fuser,fuser+icp,fuser-df held_p17_s22.md
# A second, fresh held-out set (seeds 900000300-329, never used to pick a model before session 33),
# so that the ship decision is not tuned to the first set.
candidate=/tmp/candidate_fresh
mkdir -p "$candidate"
cp "$P17" "$candidate/fuser_small_prior.safetensors"
cp "$S22" "$candidate/fuser_small_surrogate.safetensors"
/usr/bin/python3 bench/heldout.py --build build-foundation/bin --work /tmp/held --models "models,$candidate" \
  --methods fuser,fuser-df --seeds 900000300-900000329 --threads 2 \
  --out bench/results/2026-12-23-session33/held_fresh_p17_s22.md
rm -rf "$candidate"
cat bench/results/2026-12-23-session33/held_fresh_p17_s22.md
