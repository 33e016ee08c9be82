#!/bin/sh
# Prints the environment that makes CPU training here 5x faster, for the training process only:
#   eval "$(training/cpu_env.sh [THREADS])"
# - OpenBLAS: Debian's python3-torch calls the netlib reference BLAS (3-5 GFLOP/s a core here);
#   OpenBLAS is ~10x faster on the model's matrix products.
# - jemalloc that keeps freed memory: glibc returns every block over 32 MB to the kernel, and on
#   this VM faulting fresh pages back in costs ~0.3 s per 100 MB; a training step allocates
#   gigabytes of gathered convolution inputs and attention matrices (one 8-scan batch:
#   10.3 -> 4.0 s a step, system time 4.2 -> 0.02 s). If jemalloc cannot be fetched, glibc's
#   transparent-huge-page malloc gets most of it (5.5 s).
# The packages are fetched with apt-get download and only unpacked into a private folder (no
# root install needed).
set -e
threads=${1:-1}
dir=${FUSER_CPU_ENV_DIR:-$HOME/.cache/fuser_cpu_env}
mkdir -p "$dir"
fetch() {  # fetch PACKAGE FILE: unpack the Debian package into $dir unless FILE is there
  [ -f "$dir/$2" ] || (cd "$dir" && apt-get download "$1" >/dev/null 2>&1 && dpkg-deb -x "$1"_*.deb .)
}
blas=usr/lib/x86_64-linux-gnu/openblas-pthread
if fetch libopenblas0-pthread "$blas/libblas.so.3"; then
  echo "export LD_LIBRARY_PATH=$dir/$blas\${LD_LIBRARY_PATH:+:\$LD_LIBRARY_PATH} OPENBLAS_NUM_THREADS=$threads"
else
  echo "echo 'cpu_env.sh: could not fetch libopenblas0-pthread; staying on the default BLAS' >&2"
fi
jemalloc=usr/lib/x86_64-linux-gnu/libjemalloc.so.2
if fetch libjemalloc2 "$jemalloc"; then
  echo "export LD_PRELOAD=$dir/$jemalloc MALLOC_CONF=dirty_decay_ms:-1,muzzy_decay_ms:-1"
else
  echo "export GLIBC_TUNABLES=glibc.malloc.hugetlb=1"
fi
