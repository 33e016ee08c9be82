#!/bin/bash
# Session 20: the p9 prior (continued from p8), plain and with the s8 surrogate (FUSER-DF),
# against the shipped pair (v1 prior, v2 surrogate) in the same run.
set -e
cd "$(dirname "$0")/../../.."
C=/tmp/cand_p9
mkdir -p $C
cp training/checkpoints/p9_prior_f16.safetensors $C/fuser_small_prior.safetensors
cp training/checkpoints/s8_surrogate_f16.safetensors $C/fuser_small_surrogate.safetensors
R=bench/results/2026-12-21-session20-candidate
mkdir -p $R
date
/usr/bin/python3 bench/heldout.py --build build-foundation/bin --work /tmp/held --models models,$C --methods fuser,fuser-df --seeds 900000200-900000229 --threads 2 --out $R/held_p9.md
/usr/bin/python3 bench/heldout.py --build build-foundation/bin --work /tmp/held --models models,$C --methods fuser+icp --seeds 900000200-900000229 --threads 2 --out $R/held_p9_icp.md
date
bench/run --models $C --build build-foundation/bin --methods identity,fuser,fuser+icp,fuser-df --datasets 3dmatch_redkitchen_frag6,3dmatch_toolbox_rgbd_clip10,rgbd_every2,synth_10 --scaling none --threads 2 --out $R/pair
date
/usr/bin/python3 bench/readme_table.py $R/pair/summary.json > $R/pair/table.md
rm -rf $R/pair/tmp $R/pair/eval $R/pair/plots
cat $R/held_p9.md $R/held_p9_icp.md $R/pair/table.md
