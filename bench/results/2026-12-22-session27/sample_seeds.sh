#!/bin/bash
# The bundled sample after session 27's support pairs and layout check: fuser+icp from the prior shipped
# before (v1, taken from git at 1604164) and from the one shipped now (v2 = p12), classical-sparse and
# classical-full, RANSAC seeds 0-3.   bash sample_seeds.sh > sample_seeds.md
cd "$(dirname "$0")/../../.."
v1=$(mktemp --suffix=.safetensors)
git show 1604164:models/fuser_small_prior.safetensors > "$v1"
bench/sample_seeds.sh "fuser+icp v1 $v1" "fuser+icp p12 models/fuser_small_prior.safetensors" \
  "classical-sparse - -" "classical-full - -"
rm -f "$v1"
