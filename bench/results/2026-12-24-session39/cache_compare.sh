#!/bin/bash
# Session 39: fuser+icp with and without the per-run FPFH cache, on long synthetic sequences
# (session 38's long_sequences.sh set) and held-out ones: poses compared byte for byte, wall and
# CPU time per binary.
#   bench/results/2026-12-24-session39/cache_compare.sh BASE_BIN NEW_BIN WORK_DIR
# Sequences are generated (once) with the generator of the checkout.
set -e
cd "$(dirname "$0")/../../.."
base=$1; new=$2; work=$3
specs=("900000060 60 --mode loop" "900000061 60 --mode loop" "900000062 60 --mode loop"
       "900000063 48 --mode loop" "900000065 40 --mode loop"
       "900000461 40 --mode scan --frame-gap 1.0 2.5 --fragment-frames 8 20"
       "900000462 40 --mode scan --frame-gap 1.0 2.5 --fragment-frames 8 20")
for s in $(seq 900000200 900000209); do specs+=("$s 8"); done
for spec in "${specs[@]}"; do
  set -- $spec; seed=$1; n=$2; shift 2
  d=$work/L$seed
  [ -f $d/data/poses.txt ] || PYTHONPATH=training /usr/bin/python3 -m fuser_train.synth --seed $seed --scans $n \
      --out $d/data "$@" > /dev/null
  line="$seed $n"
  for tag in base new; do
    B=$base; [ $tag = new ] && B=$new
    o=$d/$tag
    /usr/bin/time -f "%e %U" -o $o.time $B/fuser_align --method fuser+icp --threads 2 --quiet --out $o.txt $d/data \
        > $o.log 2>&1
    rr=$($B/fuser_eval --data $d/data --pred $o.txt | grep -m1 'RR % (RE' | awk '{print $(NF-1)}')
    line="$line | $tag RR $rr wall/user $(cat $o.time)"
  done
  cmp -s $d/base.txt $d/new.txt && same=identical || same=DIFFERENT
  echo "$line | $same"
done
