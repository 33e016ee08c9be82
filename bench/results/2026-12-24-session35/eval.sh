#!/bin/bash
# Session 35: prior p20 (the shipped p16 trained 105 min more, seed 43, 4-12 scans per step, the
# session-32 mix plus fused fragments of scanning clips) with the shipped surrogate s21, plain,
# with ICP and with FUSER-DF, against the shipped pair (p16 + s21) in the same run: both held-out
# sets, the new held-out fragment set (bench/heldout.py --scans 6 --synth-args "--mode scan
# --frame-gap 1.0 2.5 --fragment-frames 8 20", seeds 900000400-429) and four real sets.
# P = the F16 export of training/runs/p20 (fuser_train.export --ckpt training/runs/p20/ckpt.pt
# --out P --role prior --f16). ~15 min on 2 cores.
set -e
cd "$(dirname "$0")/../../.."
P=${P:-training/runs/p20/prior_f16.safetensors}
S=${S:-models/fuser_small_surrogate.safetensors}
TAG=${TAG:-p20_s21}
CANDIDATE_DATASETS=3dmatch_redkitchen_frag6,3dmatch_toolbox_rgbd_clip10,rgbd_every2,rgbd_every7 \
  FRESH_SEEDS=900000300-900000329 FRAG_SEEDS=900000400-900000429 \
  bench/candidate.sh "$P" "$S" bench/results/2026-12-24-session35/$TAG fuser,fuser+icp,fuser-df held.md
