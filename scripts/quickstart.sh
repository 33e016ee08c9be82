#!/usr/bin/env bash
# The main job: installs dependencies, builds, registers the bundled sample sequence with the
# shipped FUSER model and prints the accuracy table (with the identity baseline) and the timing.
set -euo pipefail
cd "$(dirname "$0")/.."
bash scripts/install_deps.sh
bash scripts/build.sh -DPCL_FUSER_BUILD_TESTS=OFF
SAMPLE=examples/data/synthetic_room
for method in fuser fuser+icp; do
  echo "== fuser_align --method $method $SAMPLE"
  build/bin/fuser_align --method "$method" --gt "$SAMPLE/poses.txt" --out "build/quickstart_${method/+/_}.txt" "$SAMPLE"
done
