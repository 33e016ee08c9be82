#!/bin/sh
# Debian's python3-torch calls the netlib reference BLAS (3-5 GFLOP/s a core here); OpenBLAS
# is ~10x faster on the model's matrix products. This fetches the Debian OpenBLAS package with
# apt (no root install: it is only unpacked into a private folder) and prints the environment
# that makes torch load it instead, for the training process only:
#   eval "$(training/use_openblas.sh [THREADS])"
set -e
threads=${1:-1}
dir=${FUSER_OPENBLAS_DIR:-$HOME/.cache/fuser_openblas}
lib=$dir/usr/lib/x86_64-linux-gnu/openblas-pthread
if [ ! -f "$lib/libblas.so.3" ]; then
  mkdir -p "$dir"
  (cd "$dir" && apt-get download libopenblas0-pthread >/dev/null 2>&1 && dpkg-deb -x libopenblas0-pthread_*.deb .) ||
    { echo "echo 'use_openblas.sh: could not fetch libopenblas0-pthread; staying on the default BLAS' >&2"; exit 0; }
fi
echo "export LD_LIBRARY_PATH=$lib\${LD_LIBRARY_PATH:+:\$LD_LIBRARY_PATH} OPENBLAS_NUM_THREADS=$threads"
