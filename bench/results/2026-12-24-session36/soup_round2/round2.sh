#!/bin/bash
# Round 2: p21 (from v5) and s24 (from v7 against v5) as more soup ingredients.
set -e
cd /work/main
R=training/runs C=training/checkpoints
avg() { PYTHONPATH=training /usr/bin/python3 -m fuser_train.average --f16 "$@"; }
PYTHONPATH=training /usr/bin/python3 -m fuser_train.export --ckpt $R/p21/ckpt.pt --out $R/p21/prior_f16.safetensors --role prior --f16
PYTHONPATH=training /usr/bin/python3 -m fuser_train.export --ckpt $R/s24/ckpt.pt --out $R/s24/surrogate_f16.safetensors --role surrogate --f16
ING="$C/p16_prior_f16.safetensors $C/p17_prior_f16.safetensors $R/p18/prior_f16.safetensors $R/p19/prior_f16.safetensors $R/p20/prior_f16.safetensors"
W=/tmp/soup2; mkdir -p $W/p21 $W/E $W/F
avg --out $W/E/fuser_small_prior.safetensors $ING $R/p21/prior_f16.safetensors
avg --out $W/F/fuser_small_prior.safetensors models/fuser_small_prior.safetensors $R/p21/prior_f16.safetensors
cp $R/p21/prior_f16.safetensors $W/p21/fuser_small_prior.safetensors
for d in p21 E F; do cp models/fuser_small_surrogate.safetensors $W/$d/; done
H="/usr/bin/python3 bench/heldout.py --build build-foundation/bin --work /tmp/held --methods fuser --threads 2"
$H --models models,$W/p21,$W/E,$W/F --seeds 900000200-900000229 --out $W/held_plain.md | tail -6
$H --models models,$W/p21,$W/E,$W/F --seeds 900000300-900000329 --out $W/fresh_plain.md | tail -5
$H --models models,$W/p21,$W/E,$W/F --seeds 900000400-900000429 --scans 6 --synth-args "--mode scan --frame-gap 1.0 2.5 --fragment-frames 8 20" --out $W/frag_plain.md | tail -5
mkdir -p $W/S1 $W/S24
cp models/fuser_small_prior.safetensors $W/S1/ && cp models/fuser_small_prior.safetensors $W/S24/
avg --out $W/S1/fuser_small_surrogate.safetensors $C/s21_surrogate_f16.safetensors $C/s22_surrogate_f16.safetensors $R/s23/surrogate_f16.safetensors $R/s24/surrogate_f16.safetensors
cp $R/s24/surrogate_f16.safetensors $W/S24/fuser_small_surrogate.safetensors
/usr/bin/python3 bench/heldout.py --build build-foundation/bin --work /tmp/held --methods fuser-df --threads 2 --models models,$W/S1,$W/S24 --seeds 900000200-900000229 --out $W/held_df.md | tail -5
date
