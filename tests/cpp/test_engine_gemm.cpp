// The engine's GEMM (AVX-512 or AVX2 + FMA kernels where the CPU has them, Eigen elsewhere) against
// naive double-precision loops: every edge of the 12 x 32 and 6 x 16 register tiles and of the
// 256 x 512 packing blocks, both B layouts, accumulation, row strides, and row-position independence (what keeps
// chunked callers bit-deterministic).
#include <gtest/gtest.h>

#include <cmath>
#include <tuple>

#include "engine_test_util.hpp"
#include "pcl_fuser/engine/gemm.hpp"

using namespace pcl_fuser::engine;
using engine_test::max_rel_diff;
using engine_test::random_matrix;

namespace {

using Gemm = void (*)(int, int, int, const float*, int, const float*, int, bool, float*, int, bool);

void avx2_or_skip(int M, int N, int K, const float* A, int lda, const float* B, int ldb, bool bt, float* C,
                  int ldc, bool acc) {
  if (!detail::gemm_avx2(M, N, K, A, lda, B, ldb, bt, C, ldc, acc)) GTEST_SKIP() << "CPU has no AVX2 + FMA";
}

void avx512_or_skip(int M, int N, int K, const float* A, int lda, const float* B, int ldb, bool bt, float* C,
                    int ldc, bool acc) {
  if (!detail::gemm_avx512(M, N, K, A, lda, B, ldb, bt, C, ldc, acc)) GTEST_SKIP() << "CPU has no AVX-512";
}

// C0 + A * op(B) in double, over the leading M x K / K x N windows of wider storage.
Eigen::MatrixXd reference(const MatrixRM& A, const MatrixRM& B, bool bt, const MatrixRM& C0, int M, int N, int K,
                          bool acc) {
  Eigen::MatrixXd out(M, N);
  for (int i = 0; i < M; ++i)
    for (int j = 0; j < N; ++j) {
      double s = acc ? double(C0(i, j)) : 0.0;
      for (int k = 0; k < K; ++k) s += double(A(i, k)) * double(bt ? B(j, k) : B(k, j));
      out(i, j) = s;
    }
  return out;
}

void check_shapes(Gemm g, const char* name) {
  const std::tuple<int, int, int> shapes[] = {{1, 1, 1},   {5, 15, 3},   {6, 16, 8},    {7, 17, 9},
                                              {13, 33, 31}, {12, 64, 256}, {20, 40, 257}, {9, 530, 300},
                                              {64, 96, 32}, {3, 1030, 5}, {11, 31, 7},  {25, 47, 260},
                                              {12, 32, 16}, {1, 17, 4}};
  unsigned seed = 1;
  for (const auto& [M, N, K] : shapes)
    for (bool bt : {false, true})
      for (bool acc : {false, true}) {
        // Wider storage than the operands: the leading dimensions are not the widths.
        const MatrixRM A = random_matrix(M, K + 3, seed++);
        const MatrixRM B = bt ? random_matrix(N, K + 2, seed++) : random_matrix(K, N + 5, seed++);
        const MatrixRM C0 = random_matrix(M, N + 1, seed++);
        MatrixRM C = C0;
        g(M, N, K, A.data(), int(A.cols()), B.data(), int(B.cols()), bt, C.data(), int(C.cols()), acc);
        if (::testing::Test::IsSkipped()) return;
        const MatrixRM window = C.leftCols(N);
        EXPECT_LT(max_rel_diff(window, reference(A, B, bt, C0, M, N, K, acc)), 2e-6 * std::sqrt(double(K)))
            << name << " M " << M << " N " << N << " K " << K << " bt " << bt << " acc " << acc;
        EXPECT_EQ(C.col(N), C0.col(N)) << name << ": wrote past the last column";
      }
}

}  // namespace

TEST(EngineGemm, EigenPathMatchesNaiveLoops) { check_shapes(detail::gemm_eigen, "eigen"); }

TEST(EngineGemm, Avx2PathMatchesNaiveLoops) { check_shapes(avx2_or_skip, "avx2"); }

TEST(EngineGemm, Avx512PathMatchesNaiveLoops) { check_shapes(avx512_or_skip, "avx512"); }

TEST(EngineGemm, Avx512AndAvx2KernelsGiveTheSameBits) {
  for (bool bt : {false, true}) {
    const int M = 29, N = 75, K = 530;
    const MatrixRM A = random_matrix(M, K, 11), B = bt ? random_matrix(N, K, 12) : random_matrix(K, N, 12);
    MatrixRM wide = random_matrix(M, N, 13), narrow = wide;
    if (!detail::gemm_avx512(M, N, K, A.data(), K, B.data(), int(B.cols()), bt, wide.data(), N, true))
      GTEST_SKIP() << "CPU has no AVX-512";
    ASSERT_TRUE(detail::gemm_avx2(M, N, K, A.data(), K, B.data(), int(B.cols()), bt, narrow.data(), N, true));
    EXPECT_EQ(wide, narrow) << "bt " << bt;
  }
}

TEST(EngineGemm, DispatcherMatchesNaiveLoopsAndHandlesEmptyShapes) {
  check_shapes(gemm, gemm_kernel_name());
  MatrixRM C = MatrixRM::Constant(2, 3, 7.0f);
  const MatrixRM A(2, 0), B(0, 3);
  gemm(2, 3, 0, A.data(), 0, B.data(), 3, false, C.data(), 3, true);
  EXPECT_EQ(C, MatrixRM::Constant(2, 3, 7.0f)) << "K = 0 accumulates nothing";
  gemm(2, 3, 0, A.data(), 0, B.data(), 3, false, C.data(), 3, false);
  EXPECT_EQ(C, MatrixRM::Zero(2, 3)) << "K = 0 without accumulation is a zero product";
}

TEST(EngineGemm, RowResultDoesNotDependOnItsPositionOrOnM) {
  const int K = 300, N = 37;
  const MatrixRM A = random_matrix(23, K, 5), W = random_matrix(N, K, 6);
  MatrixRM all(23, N);
  matmul_bt(A, W, all);
  for (int r = 0; r < 23; ++r) {
    MatrixRM one(1, N);
    matmul_bt(A.middleRows(r, 1), W, one);
    EXPECT_EQ(one.row(0), all.row(r)) << "row " << r << " (kernel " << gemm_kernel_name() << ")";
  }
}

TEST(EngineGemm, EigenWrappersMatchEigenProducts) {
  const MatrixRM A = random_matrix(10, 20, 7), B = random_matrix(20, 30, 8), Bt = random_matrix(30, 20, 9);
  MatrixRM C(10, 30);
  matmul(A, B, C);
  EXPECT_LT((C - A * B).cwiseAbs().maxCoeff(), 1e-4f);
  matmul_bt(A, Bt, C);
  EXPECT_LT((C - A * Bt.transpose()).cwiseAbs().maxCoeff(), 1e-4f);
  const MatrixRM before = C;
  matmul_bt(A, Bt, C, true);
  EXPECT_LT((C - 2.0f * before).cwiseAbs().maxCoeff(), 1e-4f);
}
