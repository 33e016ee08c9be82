#!/bin/bash
# Session 33, surrogate only: the shipped prior p16 with the new surrogate s22 (s21 trained 98 min
# against p16) against the shipped pair p16 + s21, FUSER-DF on both held-out sets and the real sets.
# ~5 min on 2 cores.
set -e
cd "$(dirname "$0")/../../.."
out=bench/results/2026-12-23-session33-s22
P16=training/checkpoints/p16_prior_f16.safetensors
S22=${S22:-training/checkpoints/s22_surrogate_f16.safetensors}
CANDIDATE_METHODS=identity,fuser-df \
CANDIDATE_DATASETS=3dmatch_redkitchen_frag6,3dmatch_toolbox_rgbd_clip10,rgbd_every2,rgbd_every7 \
  bench/candidate.sh "$P16" "$S22" $out fuser-df held_p16_s22.md
candidate=/tmp/candidate_fresh_s22
mkdir -p "$candidate"
cp "$P16" "$candidate/fuser_small_prior.safetensors"
cp "$S22" "$candidate/fuser_small_surrogate.safetensors"
/usr/bin/python3 bench/heldout.py --build build-foundation/bin --work /tmp/held --models "models,$candidate" \
  --methods fuser-df --seeds 900000300-900000329 --threads 2 --out $out/held_fresh_p16_s22.md
rm -rf "$candidate"
