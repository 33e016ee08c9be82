#pragma once
// Single-threaded fp32 GEMM for the engine: C (+)= A * op(B) on row-major matrices.
//
// On CPUs with AVX-512 a packed 12x32 register-blocked kernel runs, on CPUs with AVX2 + FMA a 6x16
// one (selected at run time, so one binary stays portable and no translation unit is compiled for a different ISA than PCL and user
// code: mixing -march settings across Eigen code is what corrupted the heap under -march=native).
// Elsewhere Eigen's product runs. For a given CPU and shape the summation order is fixed and does
// not depend on where a row sits in a larger matrix, so chunked callers stay bit-deterministic; the
// AVX-512 and AVX2 kernels sum in the same order and give the same bits.
#include <Eigen/Core>

namespace pcl_fuser::engine {

/// C[M x N] (+)= A[M x K] * op(B). op(B) = B stored [K x N] (b_transposed = false) or B^T with B
/// stored [N x K] (b_transposed = true, PyTorch's Linear weight layout). Leading dimensions are row
/// strides in floats. accumulate = false overwrites C.
void gemm(int M, int N, int K, const float* A, int lda, const float* B, int ldb, bool b_transposed,
          float* C, int ldc, bool accumulate);

/// The kernel gemm() uses on this CPU: "avx512", "avx2-fma" or "eigen". The environment variable
/// PCL_FUSER_GEMM_KERNEL=avx2|eigen (read once) caps it.
const char* gemm_kernel_name();

namespace detail {
/// Whether the AVX2 + FMA kernels may run: the CPU has both and PCL_FUSER_GEMM_KERNEL is not "eigen".
bool avx2_fma_enabled();
/// Whether the AVX-512 kernels run: the CPU has AVX-512F and PCL_FUSER_GEMM_KERNEL is not set to a
/// narrower kernel.
bool avx512_enabled();
/// The portable Eigen path (always available).
void gemm_eigen(int M, int N, int K, const float* A, int lda, const float* B, int ldb, bool b_transposed,
                float* C, int ldc, bool accumulate);
/// The AVX2 + FMA path; returns false (and does nothing) where the CPU lacks AVX2 or FMA or the
/// environment forces the Eigen path.
bool gemm_avx2(int M, int N, int K, const float* A, int lda, const float* B, int ldb, bool b_transposed,
               float* C, int ldc, bool accumulate);
/// The AVX-512 path; returns false (and does nothing) where avx512_enabled() is false.
bool gemm_avx512(int M, int N, int K, const float* A, int lda, const float* B, int ldb, bool b_transposed,
                 float* C, int ldc, bool accumulate);
}  // namespace detail

/// c (+)= a * b for row-major Eigen matrices, blocks and maps.
template <typename A, typename B, typename C>
void matmul(const A& a, const B& b, C&& c, bool accumulate = false) {
  static_assert(A::IsRowMajor && B::IsRowMajor && std::decay_t<C>::IsRowMajor, "row-major operands");
  eigen_assert(a.cols() == b.rows() && c.rows() == a.rows() && c.cols() == b.cols());
  gemm(static_cast<int>(a.rows()), static_cast<int>(b.cols()), static_cast<int>(a.cols()), a.data(),
       static_cast<int>(a.outerStride()), b.data(), static_cast<int>(b.outerStride()), false, c.data(),
       static_cast<int>(c.outerStride()), accumulate);
}

/// c (+)= a * bt^T for row-major Eigen matrices, blocks and maps.
template <typename A, typename B, typename C>
void matmul_bt(const A& a, const B& bt, C&& c, bool accumulate = false) {
  static_assert(A::IsRowMajor && B::IsRowMajor && std::decay_t<C>::IsRowMajor, "row-major operands");
  eigen_assert(a.cols() == bt.cols() && c.rows() == a.rows() && c.cols() == bt.rows());
  gemm(static_cast<int>(a.rows()), static_cast<int>(bt.rows()), static_cast<int>(a.cols()), a.data(),
       static_cast<int>(a.outerStride()), bt.data(), static_cast<int>(bt.outerStride()), true, c.data(),
       static_cast<int>(c.outerStride()), accumulate);
}

}  // namespace pcl_fuser::engine
