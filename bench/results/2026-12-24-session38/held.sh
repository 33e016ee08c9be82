#!/bin/bash
# Session 38: fuser+icp on the three held-out sets with one binary folder (fuser_align, fuser_eval).
#   bench/results/2026-12-24-session38/held.sh BIN_DIR TAG
cd "$(dirname "$0")/../../.."
B=$1; tag=$2; out=bench/results/2026-12-24-session38
/usr/bin/python3 bench/heldout.py --build $B --work /tmp/held --methods fuser+icp --threads 2 --models models \
    --seeds 900000200-900000229 --out $out/held_200_$tag.md
/usr/bin/python3 bench/heldout.py --build $B --work /tmp/held --methods fuser+icp --threads 2 --models models \
    --seeds 900000300-900000329 --out $out/held_300_$tag.md
/usr/bin/python3 bench/heldout.py --build $B --work /tmp/held --methods fuser+icp --threads 2 --models models \
    --seeds 900000400-900000429 --scans 6 --synth-args "--mode scan --frame-gap 1.0 2.5 --fragment-frames 8 20" \
    --out $out/held_400_$tag.md
