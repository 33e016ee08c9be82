#include "pcl_fuser/engine/softmax.hpp"

#include <immintrin.h>

#include <Eigen/Core>
#include <algorithm>
#include <cmath>

#include "pcl_fuser/engine/gemm.hpp"

// GCC 12's AVX-512 headers start roundscale and the reductions from _mm512_undefined_ps(), which
// -Wmaybe-uninitialized reports inside the header.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"

namespace pcl_fuser::engine {
namespace {

// exp(x) for 8 floats: Cephes' expf (range reduction by ln 2 split in two constants, degree-5
// polynomial, 2^n by exponent bits), ~2 ulp. x < -87 (incl. -inf) gives 0, where expf underflows.
__attribute__((target("avx2,fma"))) inline __m256 exp8(__m256 x) {
  const __m256 live = _mm256_cmp_ps(x, _mm256_set1_ps(-87.0f), _CMP_GT_OQ);
  x = _mm256_min_ps(_mm256_max_ps(x, _mm256_set1_ps(-87.0f)), _mm256_set1_ps(88.3762626647949f));
  const __m256 fx = _mm256_floor_ps(_mm256_fmadd_ps(x, _mm256_set1_ps(1.44269504088896341f), _mm256_set1_ps(0.5f)));
  x = _mm256_fnmadd_ps(fx, _mm256_set1_ps(0.693359375f), x);
  x = _mm256_fnmadd_ps(fx, _mm256_set1_ps(-2.12194440e-4f), x);
  const __m256 z = _mm256_mul_ps(x, x);
  __m256 y = _mm256_set1_ps(1.9875691500E-4f);
  y = _mm256_fmadd_ps(y, x, _mm256_set1_ps(1.3981999507E-3f));
  y = _mm256_fmadd_ps(y, x, _mm256_set1_ps(8.3334519073E-3f));
  y = _mm256_fmadd_ps(y, x, _mm256_set1_ps(4.1665795894E-2f));
  y = _mm256_fmadd_ps(y, x, _mm256_set1_ps(1.6666665459E-1f));
  y = _mm256_fmadd_ps(y, x, _mm256_set1_ps(5.0000001201E-1f));
  y = _mm256_add_ps(_mm256_fmadd_ps(y, z, x), _mm256_set1_ps(1.0f));
  const __m256i n = _mm256_slli_epi32(_mm256_add_epi32(_mm256_cvttps_epi32(fx), _mm256_set1_epi32(127)), 23);
  return _mm256_and_ps(_mm256_mul_ps(y, _mm256_castsi256_ps(n)), live);
}

__attribute__((target("avx2,fma"))) inline float hmax8(__m256 v) {
  __m128 m = _mm_max_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
  m = _mm_max_ps(m, _mm_movehl_ps(m, m));
  m = _mm_max_ss(m, _mm_shuffle_ps(m, m, 1));
  return _mm_cvtss_f32(m);
}

__attribute__((target("avx2,fma"))) inline float hsum8(__m256 v) {
  __m128 s = _mm_add_ps(_mm256_castps256_ps128(v), _mm256_extractf128_ps(v, 1));
  s = _mm_add_ps(s, _mm_movehl_ps(s, s));
  s = _mm_add_ss(s, _mm_shuffle_ps(s, s, 1));
  return _mm_cvtss_f32(s);
}

// exp of one scalar through the vector routine, so tails agree with the body.
__attribute__((target("avx2,fma"))) inline float exp1(float x) { return _mm256_cvtss_f32(exp8(_mm256_set1_ps(x))); }

__attribute__((target("avx2,fma"))) void softmax_avx2(float* S, int rows, int cols, int ld, float scale,
                                                       float* row_max, float* row_sum, float* correction) {
  const int body = cols & ~7;
  const __m256 vscale = _mm256_set1_ps(scale);
  for (int r = 0; r < rows; ++r) {
    float* s = S + static_cast<std::size_t>(r) * ld;
    __m256 vmax = _mm256_set1_ps(-INFINITY);
    for (int j = 0; j < body; j += 8) vmax = _mm256_max_ps(vmax, _mm256_loadu_ps(s + j));
    float m = hmax8(vmax);
    for (int j = body; j < cols; ++j) m = std::max(m, s[j]);
    const float m_new = std::max(row_max[r], scale * m);
    const __m256 vm = _mm256_set1_ps(m_new);
    __m256 vsum = _mm256_setzero_ps();
    for (int j = 0; j < body; j += 8) {
      const __m256 e = exp8(_mm256_fmsub_ps(_mm256_loadu_ps(s + j), vscale, vm));
      _mm256_storeu_ps(s + j, e);
      vsum = _mm256_add_ps(vsum, e);
    }
    float sum = hsum8(vsum);
    for (int j = body; j < cols; ++j) {
      s[j] = exp1(s[j] * scale - m_new);
      sum += s[j];
    }
    correction[r] = exp1(row_max[r] - m_new);
    row_sum[r] = row_sum[r] * correction[r] + sum;
    row_max[r] = m_new;
  }
}

// exp16: exp8's steps on 16 lanes (the same operations per lane, so the same values).
__attribute__((target("avx512f"))) inline __m512 exp16(__m512 x) {
  const __mmask16 live = _mm512_cmp_ps_mask(x, _mm512_set1_ps(-87.0f), _CMP_GT_OQ);
  x = _mm512_min_ps(_mm512_max_ps(x, _mm512_set1_ps(-87.0f)), _mm512_set1_ps(88.3762626647949f));
  const __m512 fx = _mm512_roundscale_ps(_mm512_fmadd_ps(x, _mm512_set1_ps(1.44269504088896341f), _mm512_set1_ps(0.5f)),
                                         _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC);
  x = _mm512_fnmadd_ps(fx, _mm512_set1_ps(0.693359375f), x);
  x = _mm512_fnmadd_ps(fx, _mm512_set1_ps(-2.12194440e-4f), x);
  const __m512 z = _mm512_mul_ps(x, x);
  __m512 y = _mm512_set1_ps(1.9875691500E-4f);
  y = _mm512_fmadd_ps(y, x, _mm512_set1_ps(1.3981999507E-3f));
  y = _mm512_fmadd_ps(y, x, _mm512_set1_ps(8.3334519073E-3f));
  y = _mm512_fmadd_ps(y, x, _mm512_set1_ps(4.1665795894E-2f));
  y = _mm512_fmadd_ps(y, x, _mm512_set1_ps(1.6666665459E-1f));
  y = _mm512_fmadd_ps(y, x, _mm512_set1_ps(5.0000001201E-1f));
  y = _mm512_add_ps(_mm512_fmadd_ps(y, z, x), _mm512_set1_ps(1.0f));
  const __m512i n = _mm512_slli_epi32(_mm512_add_epi32(_mm512_cvttps_epi32(fx), _mm512_set1_epi32(127)), 23);
  return _mm512_maskz_mul_ps(live, y, _mm512_castsi512_ps(n));
}

// The AVX2 routine on 16 lanes; the ragged right end goes through masked loads and stores.
__attribute__((target("avx512f"))) void softmax_avx512(float* S, int rows, int cols, int ld, float scale,
                                                        float* row_max, float* row_sum, float* correction) {
  const int body = cols & ~15;
  const __mmask16 tail = static_cast<__mmask16>((1u << (cols - body)) - 1u);
  const __m512 vscale = _mm512_set1_ps(scale);
  const __m512 neg_inf = _mm512_set1_ps(-INFINITY);
  for (int r = 0; r < rows; ++r) {
    float* s = S + static_cast<std::size_t>(r) * ld;
    __m512 vmax = _mm512_mask_loadu_ps(neg_inf, tail, s + body);
    for (int j = 0; j < body; j += 16) vmax = _mm512_max_ps(vmax, _mm512_loadu_ps(s + j));
    const float m_new = std::max(row_max[r], scale * _mm512_reduce_max_ps(vmax));
    const __m512 vm = _mm512_set1_ps(m_new);
    __m512 vsum = _mm512_setzero_ps();
    for (int j = 0; j < body; j += 16) {
      const __m512 e = exp16(_mm512_fmsub_ps(_mm512_loadu_ps(s + j), vscale, vm));
      _mm512_storeu_ps(s + j, e);
      vsum = _mm512_add_ps(vsum, e);
    }
    if (tail) {
      const __m512 e = _mm512_maskz_mov_ps(tail, exp16(_mm512_fmsub_ps(_mm512_maskz_loadu_ps(tail, s + body), vscale, vm)));
      _mm512_mask_storeu_ps(s + body, tail, e);
      vsum = _mm512_add_ps(vsum, e);
    }
    correction[r] = _mm512_cvtss_f32(exp16(_mm512_set1_ps(row_max[r] - m_new)));
    row_sum[r] = row_sum[r] * correction[r] + _mm512_reduce_add_ps(vsum);
    row_max[r] = m_new;
  }
}

}  // namespace

namespace detail {

void online_softmax_block_portable(float* S, int rows, int cols, int ld, float scale, float* row_max,
                                   float* row_sum, float* correction) {
  using Map = Eigen::Map<Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>, 0,
                         Eigen::OuterStride<>>;
  Map s(S, rows, cols, Eigen::OuterStride<>(ld));
  s *= scale;
  for (int r = 0; r < rows; ++r) {
    const float m_new = std::max(row_max[r], s.row(r).maxCoeff());
    correction[r] = std::exp(row_max[r] - m_new);  // 0 on the first block
    s.row(r) = (s.row(r).array() - m_new).exp();
    row_sum[r] = row_sum[r] * correction[r] + s.row(r).sum();
    row_max[r] = m_new;
  }
}

bool online_softmax_block_avx2(float* S, int rows, int cols, int ld, float scale, float* row_max, float* row_sum,
                               float* correction) {
  if (!avx2_fma_enabled()) return false;
  softmax_avx2(S, rows, cols, ld, scale, row_max, row_sum, correction);
  return true;
}

bool online_softmax_block_avx512(float* S, int rows, int cols, int ld, float scale, float* row_max, float* row_sum,
                                 float* correction) {
  if (!avx512_enabled()) return false;
  softmax_avx512(S, rows, cols, ld, scale, row_max, row_sum, correction);
  return true;
}

}  // namespace detail

void online_softmax_block(float* S, int rows, int cols, int ld, float scale, float* row_max, float* row_sum,
                          float* correction) {
  if (!detail::online_softmax_block_avx512(S, rows, cols, ld, scale, row_max, row_sum, correction) &&
      !detail::online_softmax_block_avx2(S, rows, cols, ld, scale, row_max, row_sum, correction))
    detail::online_softmax_block_portable(S, rows, cols, ld, scale, row_max, row_sum, correction);
}

}  // namespace pcl_fuser::engine
