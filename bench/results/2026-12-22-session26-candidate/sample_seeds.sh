#!/bin/bash
# The bundled sample (examples/data/synthetic_room, the quick start's) with fuser+icp from the shipped
# prior v1 and from p12, and with classical-sparse / classical-full, for RANSAC seeds 0-3: RR % over all pairs.
# Prints sample_seeds.md: bash sample_seeds.sh > sample_seeds.md
cd "$(dirname "$0")/../../.."
echo "| method | prior | seed 0 | seed 1 | seed 2 | seed 3 |"
echo "|---|---|---|---|---|---|"
for run in "fuser+icp models/fuser_small_prior.safetensors" "fuser+icp training/checkpoints/p12_prior_f16.safetensors" \
           "classical-sparse -" "classical-full -"; do
  set -- $run
  row="| $1 | $2 |"
  for s in 0 1 2 3; do
    model=(); [ "$2" != - ] && model=(--model "$2")
    rr=$(build-foundation/bin/fuser_align --method "$1" "${model[@]}" --seed $s --threads 2 \
           --gt examples/data/synthetic_room/poses.txt examples/data/synthetic_room 2>/dev/null |
         awk '/^RR % \(RE/ {print $(NF-1); exit}')
    row="$row $rr |"
  done
  echo "$row"
done
