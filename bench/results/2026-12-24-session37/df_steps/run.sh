#!/bin/bash
cd /work/main
H="/usr/bin/python3 bench/heldout.py --build build-foundation/bin --work /tmp/held --methods fuser-df --threads 1 --models models"
for k in 3 8 5; do
  $H --seeds 900000200-900000229 --align-args "--steps $k" --out bench/results/2026-12-24-session37/df_steps/held_k$k.md 2>/dev/null | tail -3
done
for k in 3 8 5; do
  $H --seeds 900000400-900000429 --scans 6 --synth-args "--mode scan --frame-gap 1.0 2.5 --fragment-frames 8 20" --align-args "--steps $k" --out bench/results/2026-12-24-session37/df_steps/frag_k$k.md 2>/dev/null | tail -3
done
date
