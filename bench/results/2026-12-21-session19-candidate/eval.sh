#!/bin/bash
# Session 19: the p8 prior with the s8 surrogate (FUSER-DF) against the shipped pair (v1 prior, v2 surrogate).
set -e
cd "$(dirname "$0")/../../.."
C=/tmp/cand_s8
mkdir -p $C
# p8 left training/checkpoints/ in session 20 (replaced by p9); the history has it.
git show 426ef97:training/checkpoints/p8_prior_f16.safetensors > $C/fuser_small_prior.safetensors
cp training/checkpoints/s8_surrogate_f16.safetensors $C/fuser_small_surrogate.safetensors
R=bench/results/2026-12-21-session19-candidate
mkdir -p $R
date
/usr/bin/python3 bench/heldout.py --build build-foundation/bin --work /tmp/held --models models,$C --methods fuser-df --seeds 900000200-900000229 --threads 2 --out $R/held_s8_df.md
date
bench/run --models $C --build build-foundation/bin --methods identity,fuser,fuser+icp,fuser-df --datasets 3dmatch_redkitchen_frag6,3dmatch_toolbox_rgbd_clip10,rgbd_every2,synth_10 --scaling none --threads 2 --out $R/pair
date
/usr/bin/python3 bench/readme_table.py $R/pair/summary.json > $R/pair/table.md
cat $R/held_s8_df.md $R/pair/table.md
