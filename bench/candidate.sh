#!/bin/bash
# A candidate prior (and surrogate) against the shipped pair in models/, the way sessions decide
# whether to ship: held-out synthetic sequences (bench/heldout.py) and the real sets (bench/run).
#
#   bench/candidate.sh PRIOR SURROGATE OUT [HELD_METHODS] [HELD_FILE]
#
# PRIOR / SURROGATE: F16 safetensors files; OUT: results folder (HELD_FILE, default held.md,
# and pair/ with table.md). HELD_METHODS defaults to fuser,fuser+icp,fuser-df. Needs the
# binaries in build-foundation/bin and Debian's /usr/bin/python3. CANDIDATE_DATASETS (comma list)
# replaces the real sets of the second check, CANDIDATE_METHODS its methods (a surrogate-only
# candidate needs only identity,fuser-df). HELD_SEEDS (default 900000200-900000229) picks the
# held-out sequences; FRESH_SEEDS (e.g. 900000300-900000329) adds a second held-out set, written
# to fresh_HELD_FILE, so that a ship decision is not tuned to one set. FRESH_METHODS: its methods
# (default HELD_METHODS). FRAG_SEEDS (e.g. 900000400-900000429) adds held-out fused fragments,
# written to frag_HELD_FILE: FRAG_SCANS (default 6) scans of fuser_train.synth FRAG_ARGS (default
# "--mode scan --frame-gap 1.0 2.5 --fragment-frames 8 20", like 3DMatch's fragments).
set -e
[ $# -ge 3 ] || { sed -n 2,16p "$0"; exit 2; }
prior=$1 surrogate=$2 out=$3 held_methods=${4:-fuser,fuser+icp,fuser-df} held_file=${5:-held.md}
cd "$(dirname "$0")/.."
candidate=/tmp/candidate_$(basename "$prior" .safetensors)   # the model column of the held-out table
mkdir -p "$candidate"
cp "$prior" "$candidate/fuser_small_prior.safetensors"
cp "$surrogate" "$candidate/fuser_small_surrogate.safetensors"
mkdir -p "$out"
date
heldout() {  # heldout OUT_FILE METHODS SEEDS [more heldout.py options]: both model folders on one set
  local file=$1 methods=$2 seeds=$3
  shift 3
  /usr/bin/python3 bench/heldout.py --build build-foundation/bin --work /tmp/held --models "models,$candidate" \
    --methods "$methods" --seeds "$seeds" --threads 2 --out "$out/$file" "$@"
  date
}
heldout "$held_file" "$held_methods" "${HELD_SEEDS:-900000200-900000229}"
[ -z "$FRESH_SEEDS" ] || heldout "fresh_$held_file" "${FRESH_METHODS:-$held_methods}" "$FRESH_SEEDS"
[ -z "$FRAG_SEEDS" ] || heldout "frag_$held_file" "${FRESH_METHODS:-$held_methods}" "$FRAG_SEEDS" \
  --scans "${FRAG_SCANS:-6}" --synth-args "${FRAG_ARGS:---mode scan --frame-gap 1.0 2.5 --fragment-frames 8 20}"
bench/run --models "$candidate" --build build-foundation/bin --methods "${CANDIDATE_METHODS:-identity,fuser,fuser+icp,fuser-df}" \
  --datasets "${CANDIDATE_DATASETS:-3dmatch_redkitchen_frag6,3dmatch_toolbox_rgbd_clip10,rgbd_every2,synth_10}" --scaling none \
  --threads 2 --out "$out/pair"
date
/usr/bin/python3 bench/readme_table.py "$out/pair/summary.json" > "$out/pair/table.md"
rm -rf "$out/pair/tmp" "$out/pair/eval" "$out/pair/plots" "$candidate"
cat "$out/$held_file"
[ -z "$FRESH_SEEDS" ] || cat "$out/fresh_$held_file"
[ -z "$FRAG_SEEDS" ] || cat "$out/frag_$held_file"
cat "$out/pair/table.md"
