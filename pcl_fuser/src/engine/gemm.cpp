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

// B is packed in kKc x kNc blocks (512 KB, half a Zen/Skylake-SP L2) as NR-column panels; A is
// read in place. Both kernels sum k in the same order with one FMA per term, so they give the
// same bits.
constexpr int kKc = 256;
constexpr int kNc = 512;

// Packs op(B)[k0:k0+kc, n0:n0+nc] as ceil(nc/NR) panels of [kc][NR] floats, zero-padded on the right.
template <int NR>
void pack_b(const float* B, int ldb, bool bt, int k0, int kc, int n0, int nc, float* out) {
  const int panels = (nc + NR - 1) / NR;
  for (int p = 0; p < panels; ++p) {
    float* dst = out + static_cast<std::size_t>(p) * kc * NR;
    const int j0 = n0 + p * NR;
    const int w = std::min(NR, n0 + nc - j0);
    if (!bt) {
      for (int k = 0; k < kc; ++k) {
        const float* src = B + static_cast<std::size_t>(k0 + k) * ldb + j0;
        float* d = dst + k * NR;
        std::memcpy(d, src, sizeof(float) * w);
        for (int j = w; j < NR; ++j) d[j] = 0.0f;
      }
    } else {
      for (int j = 0; j < w; ++j) {
        const float* src = B + static_cast<std::size_t>(j0 + j) * ldb + k0;
        for (int k = 0; k < kc; ++k) dst[k * NR + j] = src[k];
      }
      for (int j = w; j < NR; ++j)
        for (int k = 0; k < kc; ++k) dst[k * NR + j] = 0.0f;
    }
  }
}

// AVX2: C[0:MR, 0:w] (+)= A[0:MR, 0:kc] * panel, the panel being [kc][16]; 12 ymm accumulators.
template <int MR>
__attribute__((target("avx2,fma"))) void avx2_kernel(int kc, const float* A, int lda, const float* panel,
                                                     float* C, int ldc, int w, bool add_to_c) {
  constexpr int NR = 16;
  __m256 lo[MR], hi[MR];
#pragma GCC unroll 6
  for (int r = 0; r < MR; ++r) lo[r] = hi[r] = _mm256_setzero_ps();
  for (int k = 0; k < kc; ++k) {
    const __m256 b0 = _mm256_loadu_ps(panel + k * NR);
    const __m256 b1 = _mm256_loadu_ps(panel + k * NR + 8);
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
    if (w == NR) {
      if (add_to_c) {
        lo[r] = _mm256_add_ps(lo[r], _mm256_loadu_ps(c));
        hi[r] = _mm256_add_ps(hi[r], _mm256_loadu_ps(c + 8));
      }
      _mm256_storeu_ps(c, lo[r]);
      _mm256_storeu_ps(c + 8, hi[r]);
    } else {
      alignas(32) float tmp[NR];
      _mm256_store_ps(tmp, lo[r]);
      _mm256_store_ps(tmp + 8, hi[r]);
      for (int j = 0; j < w; ++j) c[j] = add_to_c ? c[j] + tmp[j] : tmp[j];
    }
  }
}

// AVX-512: the same with a 12 x 32 tile in 24 zmm accumulators; masked stores for the right edge.
template <int MR>
__attribute__((target("avx512f"))) void avx512_kernel(int kc, const float* A, int lda, const float* panel,
                                                      float* C, int ldc, int w, bool add_to_c) {
  constexpr int NR = 32;
  __m512 lo[MR], hi[MR];
#pragma GCC unroll 12
  for (int r = 0; r < MR; ++r) lo[r] = hi[r] = _mm512_setzero_ps();
  for (int k = 0; k < kc; ++k) {
    const __m512 b0 = _mm512_loadu_ps(panel + k * NR);
    const __m512 b1 = _mm512_loadu_ps(panel + k * NR + 16);
#pragma GCC unroll 12
    for (int r = 0; r < MR; ++r) {
      const __m512 a = _mm512_set1_ps(A[static_cast<std::size_t>(r) * lda + k]);
      lo[r] = _mm512_fmadd_ps(a, b0, lo[r]);
      hi[r] = _mm512_fmadd_ps(a, b1, hi[r]);
    }
  }
  const __mmask16 m0 = static_cast<__mmask16>(w >= 16 ? 0xFFFF : (1u << w) - 1u);
  const __mmask16 m1 = static_cast<__mmask16>(w >= NR ? 0xFFFF : w <= 16 ? 0 : (1u << (w - 16)) - 1u);
#pragma GCC unroll 12
  for (int r = 0; r < MR; ++r) {
    float* c = C + static_cast<std::size_t>(r) * ldc;
    if (add_to_c) {
      lo[r] = _mm512_add_ps(lo[r], _mm512_maskz_loadu_ps(m0, c));
      hi[r] = _mm512_add_ps(hi[r], _mm512_maskz_loadu_ps(m1, c + 16));
    }
    _mm512_mask_storeu_ps(c, m0, lo[r]);
    _mm512_mask_storeu_ps(c + 16, m1, hi[r]);
  }
}

using MicroKernel = void (*)(int, const float*, int, const float*, float*, int, int, bool);

struct Avx2 {
  static constexpr int kMr = 6, kNr = 16;
  static constexpr MicroKernel kernels[kMr + 1] = {nullptr,        avx2_kernel<1>, avx2_kernel<2>, avx2_kernel<3>,
                                                   avx2_kernel<4>, avx2_kernel<5>, avx2_kernel<6>};
};
struct Avx512 {
  static constexpr int kMr = 12, kNr = 32;
  static constexpr MicroKernel kernels[kMr + 1] = {
      nullptr,           avx512_kernel<1>, avx512_kernel<2>, avx512_kernel<3>,  avx512_kernel<4>,
      avx512_kernel<5>,  avx512_kernel<6>, avx512_kernel<7>, avx512_kernel<8>,  avx512_kernel<9>,
      avx512_kernel<10>, avx512_kernel<11>, avx512_kernel<12>};
};

template <typename Isa>
void gemm_packed(int M, int N, int K, const float* A, int lda, const float* B, int ldb, bool b_transposed,
                 float* C, int ldc, bool accumulate) {
  constexpr int MR = Isa::kMr, NR = Isa::kNr;
  thread_local std::vector<float> packed;
  packed.resize(static_cast<std::size_t>(kKc) * kNc);
  for (int n0 = 0; n0 < N; n0 += kNc) {
    const int nc = std::min(kNc, N - n0);
    for (int k0 = 0; k0 < K; k0 += kKc) {
      const int kc = std::min(kKc, K - k0);
      pack_b<NR>(B, ldb, b_transposed, k0, kc, n0, nc, packed.data());
      const bool add_to_c = accumulate || k0 > 0;
      for (int m0 = 0; m0 < M; m0 += MR) {
        const int mr = std::min(MR, M - m0);
        const float* a = A + static_cast<std::size_t>(m0) * lda + k0;
        for (int p = 0; p * NR < nc; ++p)
          Isa::kernels[mr](kc, a, lda, packed.data() + static_cast<std::size_t>(p) * kc * NR,
                           C + static_cast<std::size_t>(m0) * ldc + n0 + p * NR, ldc, std::min(NR, nc - p * NR),
                           add_to_c);
      }
    }
  }
}

enum class Kernel { eigen, avx2, avx512 };

// The widest kernel the CPU runs, capped by PCL_FUSER_GEMM_KERNEL=eigen|avx2 (benchmarks and tests
// compare the paths in one binary).
Kernel active_kernel() {
  static const Kernel k = [] {
    __builtin_cpu_init();
    const bool avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
    const bool avx512 = avx2 && __builtin_cpu_supports("avx512f");
    const char* forced = std::getenv("PCL_FUSER_GEMM_KERNEL");
    const std::string cap = forced ? forced : "";
    if (cap == "eigen") return Kernel::eigen;
    if (avx512 && cap != "avx2") return Kernel::avx512;
    return avx2 ? Kernel::avx2 : Kernel::eigen;
  }();
  return k;
}

}  // namespace

namespace detail {

bool avx2_fma_enabled() { return active_kernel() != Kernel::eigen; }
bool avx512_enabled() { return active_kernel() == Kernel::avx512; }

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
  gemm_packed<Avx2>(M, N, K, A, lda, B, ldb, b_transposed, C, ldc, accumulate);
  return true;
}

bool gemm_avx512(int M, int N, int K, const float* A, int lda, const float* B, int ldb, bool b_transposed,
                 float* C, int ldc, bool accumulate) {
  if (!avx512_enabled()) return false;
  gemm_packed<Avx512>(M, N, K, A, lda, B, ldb, b_transposed, C, ldc, accumulate);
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
  if (!detail::gemm_avx512(M, N, K, A, lda, B, ldb, b_transposed, C, ldc, accumulate) &&
      !detail::gemm_avx2(M, N, K, A, lda, B, ldb, b_transposed, C, ldc, accumulate))
    detail::gemm_eigen(M, N, K, A, lda, B, ldb, b_transposed, C, ldc, accumulate);
}

const char* gemm_kernel_name() {
  switch (active_kernel()) {
    case Kernel::avx512: return "avx512";
    case Kernel::avx2: return "avx2-fma";
    default: return "eigen";
  }
}

}  // namespace pcl_fuser::engine
