#!/bin/bash
# Builds the C++ library, tools and GoogleTest suite with AddressSanitizer + UBSan
# (-DPCL_FUSER_SANITIZE=ON) and runs every C++ ctest (pytest and the downstream install test are
# excluded, and readme_snippets, which drives the Python module: it would need the ASan runtime
# preloaded into the interpreter).
#
#   scripts/test_sanitized.sh            # build dir build-asan, all cores
#   BUILD_DIR=/tmp/asan JOBS=2 scripts/test_sanitized.sh
#   CTEST_ARGS="-R test_ply_io" scripts/test_sanitized.sh
#
# Exit status: non-zero if the build or any test fails (a sanitizer report aborts the test).
set -euo pipefail
cd "$(dirname "$0")/.."
BUILD_DIR=${BUILD_DIR:-build-asan}
JOBS=${JOBS:-$(nproc)}
start=$(date +%s)

# -g1 (line tables only): sanitizer reports keep file:line while the build is much cheaper than -g.
cmake -S . -B "$BUILD_DIR" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O2 -g1 -DNDEBUG" \
  -DPCL_FUSER_SANITIZE=ON \
  -DPCL_FUSER_BUILD_PYTHON=OFF -DPCL_FUSER_BUILD_EXAMPLES=OFF -DPCL_FUSER_BUILD_BENCH=OFF \
  > "$BUILD_DIR.configure.log"
cmake --build "$BUILD_DIR" -j"$JOBS"
built=$(date +%s)

# Leak checking is on; OpenMP's thread pool and PCL/VTK singletons are not reported as leaks by
# LSan (still reachable). UBSan aborts on the first report (-fno-sanitize-recover=undefined).
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:strict_string_checks=1:detect_stack_use_after_return=1}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
ctest --test-dir "$BUILD_DIR" -E '^(pytest|readme_snippets|downstream_find_package)$' -j"$JOBS" --output-on-failure \
  --timeout 1800 ${CTEST_ARGS:-}
end=$(date +%s)
echo "test_sanitized.sh: build $((built - start)) s, tests $((end - built)) s, total $((end - start)) s"
