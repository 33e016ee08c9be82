#!/bin/bash
# A candidate prior (and surrogate) against the shipped pair in models/, the way sessions decide
# whether to ship: held-out synthetic sequences (bench/heldout.py) and the real sets (bench/run).
#
#   bench/candidate.sh PRIOR SURROGATE OUT [HELD_METHODS] [HELD_FILE]
#
# PRIOR / SURROGATE: F16 safetensors files; OUT: results folder (per held-out set SET_HELD_FILE,
# HELD_FILE defaulting to held.md, and pair/ with table.md). HELD_METHODS defaults to
# fuser,fuser+icp,fuser-df. Needs the binaries in build-foundation/bin and Debian's /usr/bin/python3.
# HELD_SETS (comma list, default rooms,fresh,fragments,near: bench/heldout.py --set) picks the held-out
# sets, so that a ship decision is not tuned to one set; CANDIDATE_DATASETS (comma list) replaces the
# real sets of the second check, CANDIDATE_METHODS its methods (a surrogate-only candidate needs only
# identity,fuser-df).
set -e
[ $# -ge 3 ] || { sed -n 2,14p "$0"; exit 2; }
prior=$1 surrogate=$2 out=$3 held_methods=${4:-fuser,fuser+icp,fuser-df} held_file=${5:-held.md}
cd "$(dirname "$0")/.."
candidate=/tmp/candidate_$(basename "$prior" .safetensors)   # the model column of the held-out table
mkdir -p "$candidate"
cp "$prior" "$candidate/fuser_small_prior.safetensors"
cp "$surrogate" "$candidate/fuser_small_surrogate.safetensors"
mkdir -p "$out"
date
sets=$(echo "${HELD_SETS:-rooms,fresh,fragments,near}" | tr , ' ')
for set in $sets; do
  /usr/bin/python3 bench/heldout.py --build build-foundation/bin --work /tmp/held --models "models,$candidate" \
    --methods "$held_methods" --set "$set" --threads 2 --out "$out/${set}_$held_file"
  date
done
bench/run --models "$candidate" --build build-foundation/bin --methods "${CANDIDATE_METHODS:-identity,fuser,fuser+icp,fuser-df}" \
  --datasets "${CANDIDATE_DATASETS:-3dmatch_redkitchen_frag6,3dmatch_toolbox_rgbd_clip10,rgbd_every2,synth_10}" --scaling none \
  --threads 2 --out "$out/pair"
date
/usr/bin/python3 bench/readme_table.py "$out/pair/summary.json" > "$out/pair/table.md"
rm -rf "$out/pair/tmp" "$out/pair/eval" "$out/pair/plots" "$candidate"
for set in $sets; do cat "$out/${set}_$held_file"; done
cat "$out/pair/table.md"
