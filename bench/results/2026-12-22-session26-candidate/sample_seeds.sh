#!/bin/bash
# The bundled sample (examples/data/synthetic_room, the quick start's) with fuser+icp from the shipped
# prior v1 and from p12, and with classical-sparse / classical-full, for RANSAC seeds 0-3: RR % over all pairs.
# Prints sample_seeds.md: bash sample_seeds.sh > sample_seeds.md (at 1604164; models/ held v1 then)
cd "$(dirname "$0")/../../.."
bench/sample_seeds.sh "fuser+icp models/fuser_small_prior.safetensors models/fuser_small_prior.safetensors" \
  "fuser+icp training/checkpoints/p12_prior_f16.safetensors training/checkpoints/p12_prior_f16.safetensors" \
  "classical-sparse - -" "classical-full - -"
