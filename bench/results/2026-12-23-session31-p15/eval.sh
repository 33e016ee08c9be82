#!/bin/bash
# Session 31: prior p15 (the shipped p13 continued for 30 min: seed 21, lr 1.5e-4, translation weight 0.5,
# on a mix between p12's and p13's: default 0.45, video 0.1, scan frame_gap 0.1-0.5 s 0.2, scan frame_gap
# 0.3-2.0 s 0.25) with the shipped surrogate s19 (trained against p13), plain, with ICP and with FUSER-DF,
# against the shipped pair (p13 + s19) in the same run. P15 = the F16 export of training/runs/p15 (
# kept as training/checkpoints/p15_prior_f16.safetensors until session 32, then in the history at c71690c) (fuser_train.export --ckpt training/runs/p15/ckpt.pt --out P15 --role prior --f16).
# ~6 min on 2 cores.
set -e
cd "$(dirname "$0")/../../.."
P15=${P15:-training/checkpoints/p15_prior_f16.safetensors}
CANDIDATE_DATASETS=3dmatch_redkitchen_frag6,3dmatch_toolbox_rgbd_clip10,rgbd_every2,rgbd_every7 \
  bench/candidate.sh "$P15" models/fuser_small_surrogate.safetensors bench/results/2026-12-23-session31-p15 fuser,fuser+icp,fuser-df held_p15.md
