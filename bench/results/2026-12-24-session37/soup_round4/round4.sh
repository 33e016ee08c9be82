#!/bin/bash
# Round 4: p25 (per-scan augmentation on) and p26 (lr 3e-4), fine-tunes of p16 with other recipes,
# as ingredients of the p16-p20 mean (v5). Plain FUSER on the three held-out sets; v5 (models/) is
# the baseline in the same run.
set -e
cd /work/main
R=training/runs C=training/checkpoints
avg() { PYTHONPATH=training /usr/bin/python3 -m fuser_train.average --f16 "$@"; }
for p in p25 p26; do
  PYTHONPATH=training /usr/bin/python3 -m fuser_train.export --ckpt $R/$p/ckpt.pt --out $R/$p/prior_f16.safetensors --role prior --f16
done
ING="$C/p16_prior_f16.safetensors $C/p17_prior_f16.safetensors $R/p18/prior_f16.safetensors $R/p19/prior_f16.safetensors $R/p20/prior_f16.safetensors"
W=/tmp/soup4; mkdir -p $W/J $W/K $W/L
avg --out $W/J/fuser_small_prior.safetensors $ING $R/p25/prior_f16.safetensors
avg --out $W/K/fuser_small_prior.safetensors $ING $R/p26/prior_f16.safetensors
avg --out $W/L/fuser_small_prior.safetensors $ING $R/p23/prior_f16.safetensors $R/p24/prior_f16.safetensors $R/p25/prior_f16.safetensors $R/p26/prior_f16.safetensors
for d in J K L; do cp models/fuser_small_surrogate.safetensors $W/$d/; done
sha256sum $R/p25/prior_f16.safetensors $R/p26/prior_f16.safetensors $W/*/fuser_small_prior.safetensors
H="/usr/bin/python3 bench/heldout.py --build build-foundation/bin --work /tmp/held --methods fuser --threads 2"
M=models,$W/J,$W/K,$W/L
$H --models $M --seeds 900000200-900000229 --out $W/held_plain.md | tail -6
$H --models $M --seeds 900000300-900000329 --out $W/fresh_plain.md | tail -6
$H --models $M --seeds 900000400-900000429 --scans 6 --synth-args "--mode scan --frame-gap 1.0 2.5 --fragment-frames 8 20" --out $W/frag_plain.md | tail -6
cd bench
for s in held fresh frag; do for c in J K L; do
  echo "### $s set, $c - v5"; /usr/bin/python3 heldout_paired.py $W/${s}_plain.md.json models ../../tmp/soup4/$c --methods fuser; echo
done; done > $W/paired_vs_v5.md
date
