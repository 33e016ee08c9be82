// The blockwise online softmax step (portable, AVX2 and AVX-512 paths) against a double-precision
// softmax over the concatenated key blocks: tails that are not a multiple of 8 or 16, padding past the row left alone, the -inf start,
// scores far below the row maximum (exp underflow), and many blocks in a row.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "pcl_fuser/engine/softmax.hpp"

using namespace pcl_fuser::engine;

namespace {

using Step = void (*)(float*, int, int, int, float, float*, float*, float*);

void avx2_or_skip(float* S, int rows, int cols, int ld, float scale, float* mx, float* sum, float* corr) {
  if (!detail::online_softmax_block_avx2(S, rows, cols, ld, scale, mx, sum, corr))
    GTEST_SKIP() << "AVX2 path unavailable";
}

void avx512_or_skip(float* S, int rows, int cols, int ld, float scale, float* mx, float* sum, float* corr) {
  if (!detail::online_softmax_block_avx512(S, rows, cols, ld, scale, mx, sum, corr))
    GTEST_SKIP() << "AVX-512 path unavailable";
}

// Runs the online softmax over `blocks` key blocks of the scores and checks the normalised
// probabilities (accumulated as the attention does, with the correction factors) per row.
void check(Step step, const char* name) {
  std::mt19937 rng(3);
  std::normal_distribution<float> n(0.0f, 4.0f);
  for (int cols : {1, 7, 8, 13, 16, 17, 31, 64, 250}) {
    const int rows = 5, blocks = 3, ld = cols + 3;
    const float scale = 0.17f;
    std::vector<std::vector<float>> scores(blocks, std::vector<float>(rows * ld));
    for (auto& b : scores)
      for (float& v : b) v = n(rng);
    scores[1][0] = -1e4f;  // exp underflows to 0 for this entry
    std::vector<float> mx(rows, -std::numeric_limits<float>::infinity()), sum(rows, 0.0f), corr(rows);
    std::vector<std::vector<double>> prob(rows);  // running unnormalised weights, rescaled like acc
    for (int b = 0; b < blocks; ++b) {
      std::vector<float> S = scores[b];
      step(S.data(), rows, cols, ld, scale, mx.data(), sum.data(), corr.data());
      if (::testing::Test::IsSkipped()) return;
      for (int r = 0; r < rows; ++r)
        for (int j = cols; j < ld; ++j)
          EXPECT_EQ(S[r * ld + j], scores[b][r * ld + j]) << name << ": wrote past the row, cols " << cols;
      for (int r = 0; r < rows; ++r) {
        if (b == 0) EXPECT_EQ(corr[r], 0.0f) << name << ": correction from -inf";
        for (double& p : prob[r]) p *= corr[r];
        for (int j = 0; j < cols; ++j) prob[r].push_back(S[r * ld + j]);
      }
    }
    for (int r = 0; r < rows; ++r) {
      double m = -1e300, z = 0.0;
      for (int b = 0; b < blocks; ++b)
        for (int j = 0; j < cols; ++j) m = std::max(m, double(scale) * scores[b][r * ld + j]);
      for (int b = 0; b < blocks; ++b)
        for (int j = 0; j < cols; ++j) z += std::exp(double(scale) * scores[b][r * ld + j] - m);
      EXPECT_NEAR(mx[r], m, 1e-5 * std::max(1.0, std::abs(m))) << name << " cols " << cols;
      EXPECT_NEAR(sum[r] / z, 1.0, 2e-6 * std::sqrt(double(blocks * cols))) << name << " cols " << cols;
      for (int b = 0, q = 0; b < blocks; ++b)
        for (int j = 0; j < cols; ++j, ++q) {
          const double want = std::exp(double(scale) * scores[b][r * ld + j] - m) / z;
          EXPECT_NEAR(prob[r][q] / sum[r], want, 1e-6 + 2e-6 * want) << name << " cols " << cols << " entry " << q;
        }
    }
  }
}

}  // namespace

TEST(EngineSoftmax, PortablePathMatchesDoubleSoftmax) { check(detail::online_softmax_block_portable, "portable"); }

TEST(EngineSoftmax, Avx2PathMatchesDoubleSoftmax) { check(avx2_or_skip, "avx2"); }

TEST(EngineSoftmax, Avx512PathMatchesDoubleSoftmax) { check(avx512_or_skip, "avx512"); }

TEST(EngineSoftmax, DispatcherMatchesDoubleSoftmax) { check(online_softmax_block, "dispatch"); }
