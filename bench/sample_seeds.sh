#!/bin/bash
# The bundled sample (examples/data/synthetic_room, the quick start's) registered on RANSAC seeds 0-3:
# one markdown row per run, RR % over all pairs.
#   bench/sample_seeds.sh "METHOD LABEL PRIOR" ...     (PRIOR "-": none, the method needs no weights)
# e.g. bench/sample_seeds.sh "fuser+icp v2 models/fuser_small_prior.safetensors" "classical-sparse - -"
cd "$(dirname "$0")/.."
echo "| method | prior | seed 0 | seed 1 | seed 2 | seed 3 |"
echo "|---|---|---|---|---|---|"
for run in "$@"; do
  set -- $run
  row="| $1 | $2 |"
  for s in 0 1 2 3; do
    model=(); [ "$3" != - ] && model=(--model "$3")
    rr=$(build-foundation/bin/fuser_align --method "$1" "${model[@]}" --seed $s --threads 2 \
           --gt examples/data/synthetic_room/poses.txt examples/data/synthetic_room 2>/dev/null |
         awk '/^RR % \(RE/ {print $(NF-1); exit}')
    row="$row $rr |"
  done
  echo "$row"
done
