// Synchronisation unit tests: spectral init, robust IRLS vs plain least squares, components.
#include <gtest/gtest.h>

#include <numeric>
#include <random>

#include "classical_test_util.hpp"
#include "pcl_fuser/classical/synchronization.hpp"
#include "pcl_fuser/core/error.hpp"

using namespace pcl_fuser;
using namespace pcl_fuser::classical;
using classical_test::max_pair_errors;
using classical_test::random_rotation;

namespace {

PoseList random_poses(int n, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  PoseList P;
  for (int k = 0; k < n; ++k) P.push_back(se3::make_pose(random_rotation(rng, 180.0), {u(rng), u(rng), u(rng)}));
  return se3::gauge_fix(P, 0);
}

std::vector<RelativePose> complete_edges(const PoseList& P, std::mt19937& rng, double rot_noise_deg,
                                         double trans_noise) {
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<RelativePose> E;
  const int n = int(P.size());
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) {
      Pose T = se3::inverse(P[i]) * P[j];
      if (rot_noise_deg > 0 || trans_noise > 0) {
        Vector6d xi;
        xi << g(rng), g(rng), g(rng), g(rng), g(rng), g(rng);
        xi.head<3>() *= rot_noise_deg * 3.14159265358979 / 180.0;
        xi.tail<3>() *= trans_noise;
        T = se3::exp(xi) * T;
      }
      E.push_back({i, j, T, 1.0});
    }
  return E;
}

}  // namespace

TEST(ClassicalSync, SpectralRecoversExactRotationsFromNoiseFreeEdges) {
  std::mt19937 rng(3);
  const PoseList P = random_poses(8, rng);
  const auto E = complete_edges(P, rng, 0, 0);
  const auto R = spectral_rotations(8, E, 0);
  for (int k = 0; k < 8; ++k) EXPECT_LT(se3::rotation_error_deg(R[k], P[k].topLeftCorner<3, 3>()), 1e-6) << k;
  SyncOptions opt;
  const auto t = solve_translations(8, E, R, opt);
  for (int k = 0; k < 8; ++k) EXPECT_LT((t[k] - P[k].topRightCorner<3, 1>()).norm(), 1e-8) << k;
}

TEST(ClassicalSync, SpectralOnSparseWeightedGraph) {
  std::mt19937 rng(4);
  const PoseList P = random_poses(10, rng);
  std::vector<RelativePose> E;
  for (int i = 0; i < 10; ++i)  // a ring plus chords, varied weights
    for (int d : {1, 3}) {
      const int j = (i + d) % 10;
      E.push_back({i, j, se3::inverse(P[i]) * P[j], 0.2 + 0.1 * i});
    }
  const auto R = spectral_rotations(10, E, 0);
  for (int k = 0; k < 10; ++k) EXPECT_LT(se3::rotation_error_deg(R[k], P[k].topLeftCorner<3, 3>()), 1e-6);
}

TEST(ClassicalSync, RobustIrlsSurvivesTwentyPercentOutliersLeastSquaresDoesNot) {
  std::mt19937 rng(7);
  const int n = 12;
  const PoseList P = random_poses(n, rng);
  auto E = complete_edges(P, rng, 0.5, 0.01);
  // Corrupt 20% of the edges with unrelated poses.
  std::vector<int> order(E.size());
  std::iota(order.begin(), order.end(), 0);
  std::shuffle(order.begin(), order.end(), rng);
  const std::size_t bad = E.size() / 5;
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  std::vector<bool> is_bad(E.size(), false);
  for (std::size_t k = 0; k < bad; ++k) {
    E[order[k]].T_ij = se3::make_pose(random_rotation(rng, 180.0), {u(rng), u(rng), u(rng)});
    is_bad[order[k]] = true;
  }
  SyncOptions robust;
  robust.loss = RobustLoss::Cauchy;
  robust.translation_scale = 0.05;
  const SyncResult r = synchronize(n, E, robust);
  const auto [re, te] = max_pair_errors(r.poses, P);
  EXPECT_LT(re, 1.0);
  EXPECT_LT(te, 0.05);
  int rejected_bad = 0, rejected_good = 0;
  for (std::size_t e = 0; e < E.size(); ++e) (is_bad[e] ? rejected_bad : rejected_good) += !r.edge_accepted[e];
  EXPECT_EQ(rejected_bad, int(bad));
  EXPECT_EQ(rejected_good, 0);

  SyncOptions ls;
  ls.loss = RobustLoss::L2;
  ls.reject_outliers = false;
  const SyncResult l = synchronize(n, E, ls);
  const auto [re_ls, te_ls] = max_pair_errors(l.poses, P);
  EXPECT_GT(re_ls, 10.0);  // plain least squares is dragged off by the outliers
  EXPECT_GT(te_ls, 0.3);

  for (RobustLoss loss : {RobustLoss::Huber, RobustLoss::L1}) {
    SyncOptions o = robust;
    o.loss = loss;
    const auto [re2, te2] = max_pair_errors(synchronize(n, E, o).poses, P);
    EXPECT_LT(re2, 1.0) << int(loss);
    EXPECT_LT(te2, 0.05) << int(loss);
  }
}

TEST(ClassicalSync, DisconnectedScanIsReportedUnregistered) {
  std::mt19937 rng(11);
  const PoseList P = random_poses(6, rng);
  std::vector<RelativePose> E;
  for (auto [i, j] : std::vector<std::pair<int, int>>{{0, 1}, {1, 2}, {0, 2}, {3, 4}}) E.push_back({i, j, se3::inverse(P[i]) * P[j], 1.0});
  // scan 5 has no edges; 3-4 is a separate component
  const SyncResult r = synchronize(6, E, SyncOptions{});
  for (int k : {0, 1, 2}) {
    EXPECT_TRUE(r.registered[k]);
    EXPECT_LT(se3::rotation_error_deg(r.poses[k].topLeftCorner<3, 3>(), P[k].topLeftCorner<3, 3>()), 1e-6);
  }
  for (int k : {3, 4, 5}) {
    EXPECT_FALSE(r.registered[k]);
    EXPECT_FALSE(is_valid_pose(r.poses[k]));
  }
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_NE(r.warnings[0].find("3 4 5"), std::string::npos) << r.warnings[0];
  EXPECT_FALSE(r.edge_accepted[3]);
  const auto label = connected_components(6, E);
  EXPECT_EQ(label, (std::vector<int>{0, 0, 0, 3, 3, 5}));
}

TEST(ClassicalSync, ScanWhoseEdgesAllDisagreeKeepsTheBestSupportedOnes) {
  // Held-out seed 900000200 under classical-full: the reference's one right edge (strong) against
  // three weak ones that turn it 180 deg about the vertical, agreeing in rotation but not in
  // translation. The solution took the turn, all four edges failed the residual test at once,
  // and with the reference cut off no scan was registered.
  std::mt19937 rng(21);
  PoseList P;
  for (int k = 0; k < 8; ++k)
    P.push_back(se3::make_pose(Eigen::AngleAxisd(0.3 * k, Eigen::Vector3d::UnitZ()).toRotationMatrix(),
                               {0.4 * k, 0.1 * k, 0.0}));
  P = se3::gauge_fix(P, 0);
  auto edge = [&](int i, int j, double w) { return RelativePose{i, j, se3::inverse(P[i]) * P[j], w}; };
  std::vector<RelativePose> E = {edge(0, 1, 0.35)};
  for (int i = 1; i < 8; ++i)
    for (int j = i + 1; j < std::min(8, i + 4); ++j) E.push_back(edge(i, j, 0.3));
  const Eigen::Matrix3d half_turn = Eigen::AngleAxisd(3.14159265358979, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  const double weight[] = {0.06, 0.10, 0.14};
  for (int j = 2; j <= 4; ++j) {  // scan 0 turned about a different centre by each wrong edge
    const Pose turn = se3::make_pose(half_turn, {0.5 * j, -0.7 * j, 0.0});
    E.push_back({0, j, se3::inverse(turn * P[0]) * P[j], weight[j - 2]});
  }
  SyncOptions opt;
  opt.reject_rotation_deg = 8.0;
  opt.reject_translation = 0.25;
  const SyncResult r = synchronize(8, E, opt);
  for (int k = 0; k < 8; ++k) {
    ASSERT_TRUE(r.registered[k]) << k;
    EXPECT_LT(se3::rotation_error_deg(r.poses[k].topLeftCorner<3, 3>(), P[k].topLeftCorner<3, 3>()), 1e-3) << k;
    EXPECT_LT((r.poses[k].topRightCorner<3, 1>() - P[k].topRightCorner<3, 1>()).norm(), 1e-3) << k;
  }
  EXPECT_TRUE(r.edge_accepted[0]);                                         // the right edge of scan 0
  for (std::size_t e = E.size() - 3; e < E.size(); ++e) EXPECT_FALSE(r.edge_accepted[e]) << e;  // the turns
}

TEST(ClassicalSync, ReferenceGaugeAndBadInput) {
  std::mt19937 rng(5);
  const PoseList P = random_poses(5, rng);
  const auto E = complete_edges(P, rng, 0, 0);
  SyncOptions o;
  o.reference = 3;
  const SyncResult r = synchronize(5, E, o);
  EXPECT_TRUE(r.poses[3].isApprox(Pose::Identity(), 1e-12));
  const auto [re, te] = max_pair_errors(r.poses, P);
  EXPECT_LT(re, 1e-6);
  EXPECT_LT(te, 1e-6);
  o.reference = 5;
  EXPECT_THROW(synchronize(5, E, o), InvalidInput);
  auto bad = E;
  bad[0].j = 9;
  EXPECT_THROW(synchronize(5, bad, SyncOptions{}), InvalidInput);
  EXPECT_THROW(parse_robust_loss("tukey"), InvalidInput);
}
