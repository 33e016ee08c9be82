#!/bin/bash
# The bundled sample (examples/data/synthetic_room, the quick start's) after session 27's support pairs and
# layout check: fuser+icp from the prior shipped before (v1, taken from git at 1604164) and from the one shipped
# now (p12), classical-sparse and classical-full, RANSAC seeds 0-3: RR % over all pairs.
#   bash sample_seeds.sh > sample_seeds.md
cd "$(dirname "$0")/../../.."
v1=$(mktemp --suffix=.safetensors)
git show 1604164:models/fuser_small_prior.safetensors > "$v1"
echo "| method | prior | seed 0 | seed 1 | seed 2 | seed 3 |"
echo "|---|---|---|---|---|---|"
for run in "fuser+icp v1 $v1" "fuser+icp p12 models/fuser_small_prior.safetensors" "classical-sparse - -" "classical-full - -"; do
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
rm -f "$v1"
