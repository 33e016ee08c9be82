#pragma once
// Deterministic parallel loops for the engine. Work is cut into chunks whose boundaries depend
// only on the problem size, never on the thread count, and every chunk is computed by one thread
// with single-threaded Eigen kernels: results are bit-identical for any number of threads.
#include <omp.h>

#include <algorithm>
#include <cstdint>

namespace pcl_fuser::engine {

/// threads <= 0 means all cores.
inline int resolve_threads(int threads) { return threads > 0 ? threads : omp_get_num_procs(); }

/// Calls f(begin, end) for the chunks [c * chunk, min(n, (c + 1) * chunk)) in parallel.
template <typename F>
void parallel_chunks(std::int64_t n, std::int64_t chunk, int threads, F&& f) {
  if (n <= 0) return;
  const std::int64_t chunks = (n + chunk - 1) / chunk;
  const int t = static_cast<int>(std::min<std::int64_t>(std::max(1, threads), chunks));
#pragma omp parallel num_threads(t)
  {
    omp_set_num_threads(1);  // Eigen GEMMs inside stay single-threaded (fixed blocking)
#pragma omp for schedule(dynamic, 1)
    for (std::int64_t c = 0; c < chunks; ++c) f(c * chunk, std::min(n, (c + 1) * chunk));
  }
}

/// Calls f(i) for i in [0, n) in parallel (each task on one thread).
template <typename F>
void parallel_tasks(std::int64_t n, int threads, F&& f) {
  parallel_chunks(n, 1, threads, [&](std::int64_t b, std::int64_t) { f(b); });
}

}  // namespace pcl_fuser::engine
