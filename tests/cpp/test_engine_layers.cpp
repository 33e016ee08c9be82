// Dense layers vs naive double-precision loops: Linear, LayerNorm, GELU, attention (vs a full
// softmax), the transformer block (PE inside the branch, q/k norm layout), the PE layout.
#include <gtest/gtest.h>

#include <cmath>

#include "engine_test_util.hpp"
#include "pcl_fuser/engine/attention.hpp"
#include "pcl_fuser/engine/tokens.hpp"
#include "pcl_fuser/engine/transformer_block.hpp"

using namespace pcl_fuser::engine;
using engine_test::max_rel_diff;
using engine_test::random_matrix;

namespace {

Eigen::MatrixXd naive_linear(const Eigen::MatrixXd& x, const Linear& l) {
  Eigen::MatrixXd y(x.rows(), l.out_features());
  for (int r = 0; r < x.rows(); ++r)
    for (int o = 0; o < l.out_features(); ++o) {
      double s = l.bias[o];
      for (int i = 0; i < l.in_features(); ++i) s += x(r, i) * double(l.weight_t(i, o));
      y(r, o) = s;
    }
  return y;
}

Eigen::RowVectorXd naive_ln(const Eigen::RowVectorXd& x, const LayerNorm& n) {
  const double mean = x.mean();
  const double var = (x.array() - mean).square().mean();
  Eigen::RowVectorXd y(x.size());
  for (int i = 0; i < x.size(); ++i)
    y[i] = (x[i] - mean) / std::sqrt(var + n.eps) * n.weight[i] + n.bias[i];
  return y;
}

Eigen::MatrixXd naive_ln_rows(const Eigen::MatrixXd& x, const LayerNorm& n) {
  Eigen::MatrixXd y(x.rows(), x.cols());
  for (int r = 0; r < x.rows(); ++r) y.row(r) = naive_ln(x.row(r), n);
  return y;
}

double naive_gelu(double x) { return 0.5 * x * (1.0 + std::erf(x / std::sqrt(2.0))); }

/// Full softmax attention per segment and head, in double.
Eigen::MatrixXd naive_attention(const Eigen::MatrixXd& qkv, int heads, const std::vector<Segment>& segs) {
  const int d = static_cast<int>(qkv.cols() / 3), hd = d / heads;
  Eigen::MatrixXd out = Eigen::MatrixXd::Zero(qkv.rows(), d);
  for (const Segment& s : segs)
    for (int h = 0; h < heads; ++h) {
      const Eigen::MatrixXd q = qkv.block(s.begin, h * hd, s.size, hd);
      const Eigen::MatrixXd k = qkv.block(s.begin, d + h * hd, s.size, hd);
      const Eigen::MatrixXd v = qkv.block(s.begin, 2 * d + h * hd, s.size, hd);
      Eigen::MatrixXd S = q * k.transpose() / std::sqrt(double(hd));
      for (int r = 0; r < S.rows(); ++r) {
        const double m = S.row(r).maxCoeff();
        S.row(r) = (S.row(r).array() - m).exp();
        S.row(r) /= S.row(r).sum();
      }
      out.block(s.begin, h * hd, s.size, hd) = S * v;
    }
  return out;
}

Linear random_linear(int out, int in, unsigned seed) {
  Linear l;
  l.set_weight(random_matrix(out, in, seed, 1.0f / std::sqrt(float(in))));
  l.bias = random_matrix(out, 1, seed + 1, 0.1f);
  return l;
}

LayerNorm random_norm(int n, unsigned seed, double eps) {
  LayerNorm l;
  l.weight = (random_matrix(n, 1, seed, 0.1f).array() + 1.0f).matrix();
  l.bias = random_matrix(n, 1, seed + 1, 0.1f);
  l.eps = eps;
  return l;
}

}  // namespace

TEST(EngineLayers, LinearMatchesNaive) {
  const Linear l = random_linear(37, 19, 1);
  const MatrixRM x = random_matrix(70, 19, 2);
  MatrixRM y;
  l.forward(x, y);
  EXPECT_LT(max_rel_diff(y, naive_linear(x.cast<double>(), l)), 1e-5);
}

TEST(EngineLayers, LayerNormMatchesNaive) {
  const LayerNorm n = random_norm(48, 3, 1e-6);
  MatrixRM x = random_matrix(20, 48, 4, 3.0f);
  x.array() += 5.0f;  // a large mean: the variance must not cancel badly
  MatrixRM y;
  n.forward(x, y);
  EXPECT_LT(max_rel_diff(y, naive_ln_rows(x.cast<double>(), n)), 1e-5);
  // constant row: output = bias (variance 0, eps keeps it finite)
  MatrixRM c = MatrixRM::Constant(1, 48, 2.5f), yc;
  n.forward(c, yc);
  for (int i = 0; i < 48; ++i) EXPECT_NEAR(yc(0, i), n.bias[i], 1e-5);
}

TEST(EngineLayers, GeluIsErfForm) {
  MatrixRM x(1, 9);
  x << -6.0f, -3.0f, -1.0f, -0.3f, 0.0f, 0.2f, 1.0f, 2.5f, 8.0f;
  MatrixRM y = x;
  gelu_inplace(y);
  for (int i = 0; i < 9; ++i) {
    EXPECT_NEAR(y(0, i), naive_gelu(x(0, i)), 2e-6 * std::max(1.0f, std::fabs(x(0, i)))) << x(0, i);
    EXPECT_NEAR(gelu_erf(x(0, i)), naive_gelu(x(0, i)), 2e-6 * std::max(1.0f, std::fabs(x(0, i))));
  }
  // the tanh approximation differs from erf-GELU by ~1e-4 at x = -3 (so this test can tell)
  EXPECT_GT(std::fabs(naive_gelu(-3.0) -
                      0.5 * -3.0 * (1 + std::tanh(std::sqrt(2 / M_PI) * (-3.0 - 0.044715 * 27)))), 1e-5);
}

TEST(EngineLayers, AttentionMatchesFullSoftmax) {
  // segments longer than a key block (256) and than a query block (64), plus short ones
  const int d = 32, heads = 4;
  const std::vector<Segment> segs{{0, 7}, {7, 300}, {307, 65}, {372, 1}};
  const MatrixRM qkv = random_matrix(373, 3 * d, 5, 1.5f);
  MatrixRM out;
  multi_head_attention(qkv, heads, segs, out, 2);
  EXPECT_LT(max_rel_diff(out, naive_attention(qkv.cast<double>(), heads, segs)), 1e-5);
  // one segment over everything (cross-scan attention)
  const std::vector<Segment> whole{{0, 373}};
  multi_head_attention(qkv, heads, whole, out, 3);
  EXPECT_LT(max_rel_diff(out, naive_attention(qkv.cast<double>(), heads, whole)), 1e-5);
}

TEST(EngineLayers, AttentionLargeLogitsStable) {
  const int d = 16, heads = 2;
  const MatrixRM qkv = random_matrix(600, 3 * d, 6, 30.0f);  // logits in the thousands
  MatrixRM out;
  multi_head_attention(qkv, heads, {{0, 600}}, out, 2);
  ASSERT_TRUE(out.allFinite());
  EXPECT_LT(max_rel_diff(out, naive_attention(qkv.cast<double>(), heads, {{0, 600}})), 1e-4);
}

TEST(EngineLayers, TransformerBlockMatchesNaive) {
  const int d = 24, heads = 3, hd = d / heads, T = 150;
  TransformerBlock b;
  b.heads = heads;
  b.norm1 = random_norm(d, 10, 1e-6);
  b.qkv = random_linear(3 * d, d, 12);
  b.qk_norm = true;
  b.q_norm = random_norm(hd, 14, 1e-5);
  b.k_norm = random_norm(hd, 16, 1e-5);
  b.proj = random_linear(d, d, 18);
  b.layer_scale = true;
  b.ls1 = random_matrix(d, 1, 20, 0.3f);
  b.ls2 = random_matrix(d, 1, 21, 0.3f);
  b.norm2 = random_norm(d, 22, 1e-6);
  b.fc1 = random_linear(4 * d, d, 24);
  b.fc2 = random_linear(d, 4 * d, 26);
  const MatrixRM x0 = random_matrix(T, d, 28), pe = random_matrix(T, d, 29);
  const std::vector<Segment> segs{{0, 40}, {40, 110}};

  // naive
  const Eigen::MatrixXd x = x0.cast<double>();
  Eigen::MatrixXd qkv = naive_linear(naive_ln_rows(x + pe.cast<double>(), b.norm1), b.qkv);
  for (int r = 0; r < T; ++r)
    for (int h = 0; h < heads; ++h) {
      qkv.block(r, h * hd, 1, hd) = naive_ln(qkv.block(r, h * hd, 1, hd), b.q_norm);
      qkv.block(r, d + h * hd, 1, hd) = naive_ln(qkv.block(r, d + h * hd, 1, hd), b.k_norm);
    }
  Eigen::MatrixXd a = naive_linear(naive_attention(qkv, heads, segs), b.proj);
  Eigen::MatrixXd x1 = x + (a.array().rowwise() * b.ls1.cast<double>().transpose().array()).matrix();
  Eigen::MatrixXd hmid = naive_linear(naive_ln_rows(x1, b.norm2), b.fc1);
  for (int r = 0; r < hmid.rows(); ++r)
    for (int c = 0; c < hmid.cols(); ++c) hmid(r, c) = naive_gelu(hmid(r, c));
  const Eigen::MatrixXd m = naive_linear(hmid, b.fc2);
  const Eigen::MatrixXd x2 = x1 + (m.array().rowwise() * b.ls2.cast<double>().transpose().array()).matrix();

  MatrixRM y = x0;
  b.forward(y, &pe, segs, 2);
  EXPECT_LT(max_rel_diff(y, x2), 1e-4);
  // without PE the result differs (the PE really enters the branch)
  MatrixRM z = x0;
  b.forward(z, nullptr, segs, 2);
  EXPECT_GT((z - y).cwiseAbs().maxCoeff(), 1e-3);
}

TEST(EngineLayers, PositionalEncodingLayout) {
  const int d = 32, F = d / 6;  // 5 frequencies, entries 30, 31 zero
  const std::vector<Eigen::Vector3f> pos{{0.3f, -1.2f, 2.0f}, {10.0f, 0.0f, -0.7f}};
  const MatrixRM pe = positional_encoding(pos, 2, d, 0.5, 50.0);
  ASSERT_EQ(pe.rows(), 4);
  EXPECT_EQ(pe.topRows(2).cwiseAbs().maxCoeff(), 0.0f);  // registers
  for (int t = 0; t < 2; ++t)
    for (int a = 0; a < 3; ++a)
      for (int k = 0; k < F; ++k) {
        const double lambda = 0.5 * std::pow(100.0, double(k) / (F - 1));
        const double ang = 2 * M_PI * double(pos[t][a]) / lambda;
        EXPECT_FLOAT_EQ(pe(2 + t, a * 2 * F + k), float(std::sin(ang)));
        EXPECT_FLOAT_EQ(pe(2 + t, a * 2 * F + F + k), float(std::cos(ang)));
      }
  EXPECT_EQ(pe(2, 30), 0.0f);
  EXPECT_EQ(pe(3, 31), 0.0f);
  // one frequency: lambda_0 = pe_min
  const MatrixRM pe1 = positional_encoding(pos, 0, 6, 0.5, 50.0);
  EXPECT_FLOAT_EQ(pe1(0, 0), float(std::sin(2 * M_PI * double(0.3f) / 0.5)));
  EXPECT_FLOAT_EQ(pe1(0, 1), float(std::cos(2 * M_PI * double(0.3f) / 0.5)));
}

TEST(EngineLayers, SuperpointPosition) {
  const Eigen::Vector3f p = superpoint_position({-8, 0, 16}, 8, 0.05);
  EXPECT_FLOAT_EQ(p.x(), float((-8 + 4) * 0.05));
  EXPECT_FLOAT_EQ(p.y(), float(4 * 0.05));
  EXPECT_FLOAT_EQ(p.z(), float(20 * 0.05));
}
