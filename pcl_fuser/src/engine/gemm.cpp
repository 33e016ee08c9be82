#include "pcl_fuser/engine/gemm.hpp"

#include <immintrin.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

namespace pcl_fuser::engine {
namespace {

using ConstMapRM = Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>, 0,
                              Eigen::OuterStride<>>;
using ConstMapCM = Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor>, 0,
                              Eigen::OuterStride<>>;
using MapRM = Eigen::Map<Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>, 0,
                         Eigen::OuterStride<>>;

// Blocking of the AVX2 path: a 6 x 16 tile of C lives in 12 ymm registers; B is packed in
// kKc x kNc blocks (512 KB, half a Zen/Skylake-SP L2) as 16-column panels; A is read in place.
constexpr int kMr = 6;
constexpr int kNr = 16;
constexpr int kKc = 256;
constexpr int kNc = 512;

// Packs op(B)[k0:k0+kc, n0:n0+nc] as ceil(nc/16) panels of [kc][16] floats, zero-padded on the right.
void pack_b(const float* B, int ldb, bool bt, int k0, int kc, int n0, int nc, float* out) {
  const int panels = (nc + kNr - 1) / kNr;
  for (int p = 0; p < panels; ++p) {
    float* dst = out + static_cast<std::size_t>(p) * kc * kNr;
    const int j0 = n0 + p * kNr;
    const int w = std::min(kNr, n0 + nc - j0);
    if (!bt) {
      for (int k = 0; k < kc; ++k) {
        const float* src = B + static_cast<std::size_t>(k0 + k) * ldb + j0;
        float* d = dst + k * kNr;
        std::memcpy(d, src, sizeof(float) * w);
        for (int j = w; j < kNr; ++j) d[j] = 0.0f;
      }
    } else {
      for (int j = 0; j < w; ++j) {
        const float* src = B + static_cast<std::size_t>(j0 + j) * ldb + k0;
        for (int k = 0; k < kc; ++k) dst[k * kNr + j] = src[k];
      }
      for (int j = w; j < kNr; ++j)
        for (int k = 0; k < kc; ++k) dst[k * kNr + j] = 0.0f;
    }
  }
}

// C[0:MR, 0:w] (+)= A[0:MR, 0:kc] * panel, the panel being [kc][16].
template <int MR>
__attribute__((target("avx2,fma"))) void micro_kernel(int kc, const float* A, int lda, const float* panel,
                                                      float* C, int ldc, int w, bool add_to_c) {
  __m256 lo[MR], hi[MR];
#pragma GCC unroll 6
  for (int r = 0; r < MR; ++r) lo[r] = hi[r] = _mm256_setzero_ps();
  for (int k = 0; k < kc; ++k) {
    const __m256 b0 = _mm256_loadu_ps(panel + k * kNr);
    const __m256 b1 = _mm256_loadu_ps(panel + k * kNr + 8);
#pragma GCC unroll 6
    for (int r = 0; r < MR; ++r) {
      const __m256 a = _mm256_broadcast_ss(A + static_cast<std::size_t>(r) * lda + k);
      lo[r] = _mm256_fmadd_ps(a, b0, lo[r]);
      hi[r] = _mm256_fmadd_ps(a, b1, hi[r]);
    }
  }
#pragma GCC unroll 6
  for (int r = 0; r < MR; ++r) {
    float* c = C + static_cast<std::size_t>(r) * ldc;
    if (w == kNr) {
      if (add_to_c) {
        lo[r] = _mm256_add_ps(lo[r], _mm256_loadu_ps(c));
        hi[r] = _mm256_add_ps(hi[r], _mm256_loadu_ps(c + 8));
      }
      _mm256_storeu_ps(c, lo[r]);
      _mm256_storeu_ps(c + 8, hi[r]);
    } else {
      alignas(32) float tmp[kNr];
      _mm256_store_ps(tmp, lo[r]);
      _mm256_store_ps(tmp + 8, hi[r]);
      for (int j = 0; j < w; ++j) c[j] = add_to_c ? c[j] + tmp[j] : tmp[j];
    }
  }
}

using MicroKernel = void (*)(int, const float*, int, const float*, float*, int, int, bool);
constexpr MicroKernel kKernels[kMr + 1] = {nullptr,          micro_kernel<1>, micro_kernel<2>, micro_kernel<3>,
                                           micro_kernel<4>, micro_kernel<5>, micro_kernel<6>};

}  // namespace

namespace detail {

// PCL_FUSER_GEMM_KERNEL=eigen forces the portable path (benchmarks compare both in one binary).
bool avx2_fma_enabled() {
  static const bool ok = [] {
    const char* forced = std::getenv("PCL_FUSER_GEMM_KERNEL");
    if (forced && std::string(forced) == "eigen") return false;
    __builtin_cpu_init();
    return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  }();
  return ok;
}

void gemm_eigen(int M, int N, int K, const float* A, int lda, const float* B, int ldb, bool b_transposed,
                float* C, int ldc, bool accumulate) {
  MapRM c(C, M, N, Eigen::OuterStride<>(ldc));
  const ConstMapRM a(A, M, K, Eigen::OuterStride<>(lda));
  if (b_transposed) {
    // B stored [N x K] row-major is op(B) = B^T stored [K x N] column-major.
    const ConstMapCM b(B, K, N, Eigen::OuterStride<>(ldb));
    if (accumulate) c.noalias() += a * b;
    else c.noalias() = a * b;
  } else {
    const ConstMapRM b(B, K, N, Eigen::OuterStride<>(ldb));
    if (accumulate) c.noalias() += a * b;
    else c.noalias() = a * b;
  }
}

bool gemm_avx2(int M, int N, int K, const float* A, int lda, const float* B, int ldb, bool b_transposed,
               float* C, int ldc, bool accumulate) {
  if (!avx2_fma_enabled()) return false;
  thread_local std::vector<float> packed;
  packed.resize(static_cast<std::size_t>(kKc) * kNc);
  for (int n0 = 0; n0 < N; n0 += kNc) {
    const int nc = std::min(kNc, N - n0);
    for (int k0 = 0; k0 < K; k0 += kKc) {
      const int kc = std::min(kKc, K - k0);
      pack_b(B, ldb, b_transposed, k0, kc, n0, nc, packed.data());
      const bool add_to_c = accumulate || k0 > 0;
      for (int m0 = 0; m0 < M; m0 += kMr) {
        const int mr = std::min(kMr, M - m0);
        const float* a = A + static_cast<std::size_t>(m0) * lda + k0;
        for (int p = 0; p * kNr < nc; ++p)
          kKernels[mr](kc, a, lda, packed.data() + static_cast<std::size_t>(p) * kc * kNr,
                       C + static_cast<std::size_t>(m0) * ldc + n0 + p * kNr, ldc, std::min(kNr, nc - p * kNr),
                       add_to_c);
      }
    }
  }
  return true;
}

}  // namespace detail

void gemm(int M, int N, int K, const float* A, int lda, const float* B, int ldb, bool b_transposed, float* C,
          int ldc, bool accumulate) {
  if (M <= 0 || N <= 0) return;
  if (K <= 0) {
    if (!accumulate)
      for (int r = 0; r < M; ++r) std::fill_n(C + static_cast<std::size_t>(r) * ldc, N, 0.0f);
    return;
  }
  if (!detail::gemm_avx2(M, N, K, A, lda, B, ldb, b_transposed, C, ldc, accumulate))
    detail::gemm_eigen(M, N, K, A, lda, B, ldb, b_transposed, C, ldc, accumulate);
}

const char* gemm_kernel_name() { return detail::avx2_fma_enabled() ? "avx2-fma" : "eigen"; }

}  // namespace pcl_fuser::engine
