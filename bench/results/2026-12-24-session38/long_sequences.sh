#!/bin/bash
# Session 38: long synthetic sequences (loops walked twice, fused-fragment runs), one method per
# binary folder, scored by fuser_eval (RR % over all pairs) with the wall / CPU time.
#   bench/results/2026-12-24-session38/long_sequences.sh BIN_DIR TAG WORK_DIR METHOD...
# BIN_DIR holds fuser_align and fuser_eval; sequences are generated once under WORK_DIR.
set -e
cd "$(dirname "$0")/../../.."
B=$1; tag=$2; work=$3; shift 3
METHODS="$*"
for spec in "900000060 60 --mode loop" "900000061 60 --mode loop" "900000062 60 --mode loop" \
            "900000063 48 --mode loop" "900000065 40 --mode loop" \
            "900000461 40 --mode scan --frame-gap 1.0 2.5 --fragment-frames 8 20" \
            "900000462 40 --mode scan --frame-gap 1.0 2.5 --fragment-frames 8 20"; do
  set -- $spec; seed=$1; n=$2; shift 2
  d=$work/L$seed
  [ -f $d/data/poses.txt ] || PYTHONPATH=training /usr/bin/python3 -m fuser_train.synth --seed $seed --scans $n \
      --out $d/data "$@" > /dev/null
  for m in ${METHODS:-fuser+icp}; do
    o=$d/$m.$tag
    [ -f $o.txt ] || /usr/bin/time -f "%e s wall %U s user" $B/fuser_align --method $m --threads 2 --quiet \
        --out $o.txt $d/data > $o.log 2>&1
    echo "$seed $n $m $tag RR $($B/fuser_eval --data $d/data --pred $o.txt | grep -m1 'RR % (RE' | awk '{print $(NF-1)}') $(tail -1 $o.log)"
  done
done
