// Voxeliser, coordinate hash, kernel maps, strided coordinates and the sparse convolution vs
// brute force; translation equivariance of the encoder.
#include <gtest/gtest.h>

#include <map>
#include <random>
#include <set>

#include "engine_test_util.hpp"
#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/engine/encoder.hpp"
#include "pcl_fuser/engine/random_weights.hpp"
#include "pcl_fuser/engine/weights.hpp"

using namespace pcl_fuser;
using namespace pcl_fuser::engine;
using engine_test::random_matrix;

namespace {

/// Random unique coordinates, multiples of `stride`, in a small box (so neighbours exist).
std::vector<Eigen::Vector3i> random_coords(int n, int box, int stride, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_int_distribution<int> u(-box, box);
  std::set<std::tuple<int, int, int>> seen;
  std::vector<Eigen::Vector3i> c;
  while (static_cast<int>(c.size()) < n) {
    Eigen::Vector3i v(u(rng) * stride, u(rng) * stride, u(rng) * stride);
    if (seen.insert({v.x(), v.y(), v.z()}).second) c.push_back(v);
  }
  std::sort(c.begin(), c.end(), coord_less);
  return c;
}

/// out[o] = sum_k sum_{i: c_i = o + d_k s} in[i] W[k] + b, by brute-force search, in double.
Eigen::MatrixXd brute_conv(const std::vector<Eigen::Vector3i>& in_c, const MatrixRM& in,
                           const std::vector<Eigen::Vector3i>& out_c, int in_stride,
                           const SparseConv& conv) {
  const int ci = conv.cin(), co = conv.cout();
  Eigen::MatrixXd out(out_c.size(), co);
  for (std::size_t o = 0; o < out_c.size(); ++o) {
    Eigen::VectorXd acc = conv.bias.cast<double>();
    for (int k = 0; k < 27; ++k) {
      const Eigen::Vector3i q = out_c[o] + kernel_offset(k) * in_stride;
      for (std::size_t i = 0; i < in_c.size(); ++i)
        if (in_c[i] == q)
          acc += (in.row(i).cast<double>() * conv.weight.middleRows(k * ci, ci).cast<double>()).transpose();
    }
    out.row(o) = acc.transpose();
  }
  return out;
}

SparseConv random_conv(int ci, int co, unsigned seed) {
  SparseConv c;
  c.weight = random_matrix(27 * ci, co, seed, 0.3f);
  c.bias = random_matrix(co, 1, seed + 1, 0.1f);
  return c;
}

}  // namespace

TEST(EngineSparse, KernelOffsetOrder) {
  EXPECT_EQ(kernel_offset(0), Eigen::Vector3i(-1, -1, -1));
  EXPECT_EQ(kernel_offset(1), Eigen::Vector3i(0, -1, -1));  // x fastest
  EXPECT_EQ(kernel_offset(3), Eigen::Vector3i(-1, 0, -1));
  EXPECT_EQ(kernel_offset(9), Eigen::Vector3i(-1, -1, 0));
  EXPECT_EQ(kernel_offset(13), Eigen::Vector3i(0, 0, 0));
  EXPECT_EQ(kernel_offset(26), Eigen::Vector3i(1, 1, 1));
  EXPECT_EQ(floor_div(-1, 2), -1);
  EXPECT_EQ(floor_div(-2, 2), -1);
  EXPECT_EQ(floor_div(-3, 2), -2);
  EXPECT_EQ(floor_div(3, 2), 1);
}

TEST(EngineSparse, VoxelizeFloorMeanOrderAndDrops) {
  const float nan = std::numeric_limits<float>::quiet_NaN();
  Cloud c{{0.01f, 0.01f, 0.01f}, {-0.01f, 0.02f, 0.0f}, {0.03f, 0.04f, 0.02f}, {nan, 0.0f, 0.0f},
          {0.0f, std::numeric_limits<float>::infinity(), 0.0f}, {-0.06f, 0.0f, 0.0f}, {1e30f, 0.0f, 0.0f}};
  const VoxelizeResult r = voxelize(c, 0.05);
  EXPECT_EQ(r.dropped_non_finite, 2u);
  EXPECT_EQ(r.dropped_out_of_range, 1u);
  ASSERT_EQ(r.voxels.size(), 3u);
  EXPECT_EQ(r.voxels.coords[0], Eigen::Vector3i(-2, 0, 0));  // floor(-1.2) = -2
  EXPECT_EQ(r.voxels.coords[1], Eigen::Vector3i(-1, 0, 0));
  EXPECT_EQ(r.voxels.coords[2], Eigen::Vector3i(0, 0, 0));
  EXPECT_FLOAT_EQ(r.voxels.means[2].x(), float((0.01 + 0.03) / 2));
  EXPECT_FLOAT_EQ(r.voxels.means[2].y(), float((double(0.01f) + double(0.04f)) / 2));
  // floor in double: double(0.35f) / 0.05 = 6.99999988 -> 6 (float division would round to 7)
  const VoxelizeResult r2 = voxelize({{0.35f, 0.0f, 0.0f}}, 0.05);
  EXPECT_EQ(r2.voxels.coords[0].x(), 6);
}

TEST(EngineSparse, CanonicalizeSortsAndRejectsDuplicates) {
  VoxelSet v;
  v.coords = {{1, 0, 0}, {0, 5, 0}, {0, 0, 9}};
  v.means = {{1, 1, 1}, {2, 2, 2}, {3, 3, 3}};
  const VoxelSet s = canonicalize_voxels(v, "scan 4");
  EXPECT_EQ(s.coords[0], Eigen::Vector3i(0, 0, 9));
  EXPECT_EQ(s.means[0], Eigen::Vector3f(3, 3, 3));
  v.coords[2] = {1, 0, 0};
  try {
    canonicalize_voxels(v, "scan 4");
    FAIL();
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("scan 4: duplicate voxel"), std::string::npos);
  }
}

TEST(EngineSparse, HashFindsEveryCoordinateAndNothingElse) {
  const auto c = random_coords(2000, 30, 1, 7);
  const CoordHash h(c);
  for (std::size_t i = 0; i < c.size(); ++i) ASSERT_EQ(h.find(c[i]), static_cast<int>(i));
  std::set<std::tuple<int, int, int>> s;
  for (const auto& x : c) s.insert({x.x(), x.y(), x.z()});
  int misses = 0;
  for (int x = -32; x <= 32; x += 3)
    for (int y = -32; y <= 32; y += 3)
      for (int z = -32; z <= 32; z += 3)
        if (!s.count({x, y, z})) {
          EXPECT_EQ(h.find({x, y, z}), -1);
          ++misses;
        }
  EXPECT_GT(misses, 0);
}

TEST(EngineSparse, StridedCoordsMatchBruteForce) {
  for (int s_in : {1, 2, 4}) {
    const auto c = random_coords(500, 12, s_in, 11 + s_in);
    const auto out = strided_coords(c, 2 * s_in);
    std::set<std::tuple<int, int, int>> expect;
    for (const auto& x : c) {
      auto f = [&](int v) { return int(std::floor(double(v) / (2 * s_in))) * 2 * s_in; };
      expect.insert({f(x.x()), f(x.y()), f(x.z())});
    }
    ASSERT_EQ(out.size(), expect.size());
    std::size_t i = 0;
    for (const auto& [x, y, z] : expect) EXPECT_EQ(out[i++], Eigen::Vector3i(x, y, z));  // sorted
  }
}

TEST(EngineSparse, KernelMapMatchesBruteForce) {
  const int s_in = 2;
  const auto in = random_coords(400, 8, s_in, 21);
  const auto out = strided_coords(in, 2 * s_in);
  const CoordHash h(in);
  const KernelMap map = build_kernel_map(h, in.size(), out, s_in, false);
  std::int64_t total = 0;
  for (int k = 0; k < 27; ++k) {
    std::vector<std::pair<int, int>> expect;
    for (std::size_t o = 0; o < out.size(); ++o)
      for (std::size_t i = 0; i < in.size(); ++i)
        if (in[i] == out[o] + kernel_offset(k) * s_in) expect.push_back({int(i), int(o)});
    ASSERT_EQ(map.in[k].size(), expect.size()) << k;
    for (std::size_t j = 0; j < expect.size(); ++j) {
      EXPECT_EQ(map.in[k][j], expect[j].first);
      EXPECT_EQ(map.out[k][j], expect[j].second);
    }
    total += expect.size();
  }
  EXPECT_EQ(map.num_pairs(), total);
  EXPECT_GT(total, static_cast<std::int64_t>(in.size()));  // every input reached at least once
}

TEST(EngineSparse, ConvStride1MatchesBruteForce) {
  const auto c = random_coords(700, 7, 4, 31);  // > 2 chunks of 256 outputs, dense enough
  const MatrixRM x = random_matrix(c.size(), 5, 32);
  const SparseConv conv = random_conv(5, 6, 33);
  const CoordHash h(c);
  const KernelMap map = build_kernel_map(h, c.size(), c, 4, true);
  MatrixRM y;
  conv.forward(x, map, y, 2);
  EXPECT_LT(engine_test::max_rel_diff(y, brute_conv(c, x, c, 4, conv)), 1e-5);
}

TEST(EngineSparse, ConvStride2MatchesBruteForce) {
  const auto c = random_coords(900, 9, 1, 41);
  const auto out = strided_coords(c, 2);
  const MatrixRM x = random_matrix(c.size(), 3, 42);
  const SparseConv conv = random_conv(3, 7, 43);
  const CoordHash h(c);
  const KernelMap map = build_kernel_map(h, c.size(), out, 1, false);
  MatrixRM y;
  conv.forward(x, map, y, 3);
  ASSERT_EQ(y.rows(), static_cast<Eigen::Index>(out.size()));
  EXPECT_LT(engine_test::max_rel_diff(y, brute_conv(c, x, out, 1, conv)), 1e-5);
}

TEST(EngineSparse, EncoderTranslationByFinalStrideIsEquivariant) {
  const Network net = build_network(random_model(ModelConfig::tiny(), 3));
  const int S = net.config.final_stride();
  const VoxelSet v = voxelize(engine_test::synthetic_scan(5, 3000), 0.05).voxels;
  VoxelSet moved = v;  // same features, coordinates shifted by whole final cells
  const Eigen::Vector3i shift(3 * S, -2 * S, 5 * S);
  for (auto& c : moved.coords) c += shift;
  const EncoderOutput a = net.encoder.forward(v, 1, false);
  const EncoderOutput b = net.encoder.forward(moved, 2, false);
  ASSERT_EQ(a.coords.size(), b.coords.size());
  for (std::size_t i = 0; i < a.coords.size(); ++i) EXPECT_EQ(a.coords[i] + shift, b.coords[i]);
  EXPECT_EQ((a.features - b.features).cwiseAbs().maxCoeff(), 0.0f);
  EXPECT_GT(a.features.cwiseAbs().maxCoeff(), 0.0f);
  // a shift that is not a multiple of S changes the superpoints
  VoxelSet odd = v;
  for (auto& c : odd.coords) c += Eigen::Vector3i(1, 0, 0);
  const EncoderOutput o = net.encoder.forward(odd, 1, false);
  bool differs = o.coords.size() != a.coords.size();
  if (!differs) differs = (o.features - a.features).cwiseAbs().maxCoeff() > 0.0f;
  EXPECT_TRUE(differs);
}

TEST(EngineSparse, BatchNormFoldingMatchesUnfolded) {
  ModelFile m = random_model(ModelConfig::tiny(), 9);
  const Tensor w = m.tensors.at("encoder.stem.conv.weight");
  const auto bn = [&](const char* p) { return m.tensors.at(std::string("encoder.stem.bn.") + p).data; };
  const auto g = bn("weight"), b = bn("bias"), mu = bn("running_mean"), var = bn("running_var");
  const Network net = build_network(m);
  const VoxelSet v = voxelize(engine_test::synthetic_scan(6, 500), 0.05).voxels;
  const MatrixRM x = voxel_features(v);
  const CoordHash h(v.coords);
  const KernelMap map = build_kernel_map(h, v.size(), v.coords, 1, true);
  MatrixRM y;
  net.encoder.stem.forward(x, map, y, 1);
  SparseConv raw;  // unfolded conv, then BN by hand
  raw.weight = Eigen::Map<const MatrixRM>(w.data.data(), 27 * 4, 8);
  raw.bias = Eigen::VectorXf::Zero(8);
  const Eigen::MatrixXd c = brute_conv(v.coords, x, v.coords, 1, raw);
  Eigen::MatrixXd expect(c.rows(), 8);
  for (int r = 0; r < c.rows(); ++r)
    for (int o = 0; o < 8; ++o)
      expect(r, o) = (c(r, o) - mu[o]) / std::sqrt(double(var[o]) + 1e-5) * g[o] + b[o];
  EXPECT_LT(engine_test::max_rel_diff(y, expect), 1e-5);
}
