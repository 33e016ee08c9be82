#!/bin/bash
# usage: held.sh TAG METHODS BINDIR
cd /work/main
T=$1; M=$2; B=${3:-build-foundation/bin}
/usr/bin/python3 bench/heldout.py --build $B --work /tmp/held --methods $M --threads 2 --models models --seeds 900000200-900000229 --out /tmp/s42/${T}_200.md > /tmp/s42/${T}_200.log 2>&1
/usr/bin/python3 bench/heldout.py --build $B --work /tmp/held --methods $M --threads 2 --models models --seeds 900000300-900000329 --out /tmp/s42/${T}_300.md > /tmp/s42/${T}_300.log 2>&1
/usr/bin/python3 bench/heldout.py --build $B --work /tmp/held --methods $M --threads 2 --models models --seeds 900000400-900000429 --scans 6 --synth-args "--mode scan --frame-gap 1.0 2.5 --fragment-frames 8 20" --out /tmp/s42/${T}_400.md > /tmp/s42/${T}_400.log 2>&1
echo done > /tmp/s42/${T}.done
