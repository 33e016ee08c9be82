// Classical pipeline on synthetic scans cut from a known room with random poses (up to 180 deg).
#include <gtest/gtest.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <random>
#include <set>

#include "classical_test_util.hpp"
#include "pcl_fuser/classical/classical_pipeline.hpp"
#include "pcl_fuser/classical/pose_graph.hpp"
#include "pcl_fuser/classical/preprocess.hpp"
#include "pcl_fuser/core/error.hpp"

using namespace pcl_fuser;
using namespace pcl_fuser::classical;
using classical_test::make_room;
using classical_test::make_scans;
using classical_test::max_pair_errors;

namespace {

const Cloud& room() {
  static const Cloud c = make_room(1);
  return c;
}

constexpr double kVoxel = 0.05;

}  // namespace

TEST(ClassicalSynthetic, FullGraphRecoversRandomPoses) {
  const auto s = make_scans(room(), 5, 2);
  ClassicalOptions opt;
  opt.voxel = kVoxel;
  std::vector<std::string> stages;
  opt.progress = [&](const std::string& st, double f) {
    EXPECT_GE(f, 0.0);
    EXPECT_LE(f, 1.0);
    if (stages.empty() || stages.back() != st) stages.push_back(st);
  };
  const AlignResult r = register_classical(s.scans, opt);
  ASSERT_TRUE(r.converged()) << (r.warnings.empty() ? "" : r.warnings[0]);
  const auto [re, te] = max_pair_errors(r.poses, s.gt);
  EXPECT_LT(re, 1.0);
  EXPECT_LT(te, 2 * kVoxel);
  EXPECT_EQ(r.num_pair_registrations, 10u);
  EXPECT_TRUE(r.poses[0].isApprox(Pose::Identity(), 1e-12));
  EXPECT_GT(r.seconds, 0.0);
  EXPECT_NE(std::find(stages.begin(), stages.end(), "pairs"), stages.end());
  int accepted = 0;
  for (const auto& e : r.edges) {
    EXPECT_LT(e.i, e.j);
    EXPECT_TRUE(e.information.isApprox(e.information.transpose(), 1e-9));
    if (!e.accepted) continue;
    ++accepted;
    EXPECT_GT(Eigen::SelfAdjointEigenSolver<Matrix6d>(e.information).eigenvalues().minCoeff(), 0.0);
    EXPECT_GT(e.score, 0.1);
    // The measured edge agrees with the ground truth.
    const Pose G = se3::inverse(s.gt[e.i]) * s.gt[e.j];
    EXPECT_LT(se3::rotation_error_deg(G.topLeftCorner<3, 3>(), e.T_ij.topLeftCorner<3, 3>()), 2.0);
  }
  EXPECT_GE(accepted, 4);
  for (double f : r.fitness) EXPECT_GT(f, 0.2);
}

TEST(ClassicalSynthetic, SparseGraphUsesFewerPairs) {
  const auto s = make_scans(room(), 8, 5);
  ClassicalOptions opt;
  opt.voxel = kVoxel;
  opt.graph = "sparse";
  opt.sparse_neighbors = 2;
  const AlignResult r = register_classical(s.scans, opt);
  ASSERT_TRUE(r.converged());
  EXPECT_LT(r.num_pair_registrations, 28u);
  EXPECT_GE(r.num_pair_registrations, 7u);
  const auto [re, te] = max_pair_errors(r.poses, s.gt);
  EXPECT_LT(re, 1.0);
  EXPECT_LT(te, 2 * kVoxel);
}

TEST(ClassicalSynthetic, DeterministicAcrossThreadCountsAndReferenceGauge) {
  const auto s = make_scans(room(), 4, 9);
  ClassicalOptions opt;
  opt.voxel = kVoxel;
  opt.graph = "pruned";
  opt.reference = 2;
  opt.threads = 1;
  const AlignResult a = register_classical(s.scans, opt);
  opt.threads = 2;
  const AlignResult b = register_classical(s.scans, opt);
  ASSERT_EQ(a.poses.size(), b.poses.size());
  for (std::size_t k = 0; k < a.poses.size(); ++k) EXPECT_EQ(a.poses[k], b.poses[k]) << k;
  EXPECT_TRUE(a.poses[2].isApprox(Pose::Identity(), 1e-12));
  ASSERT_TRUE(a.converged());
  const auto [re, te] = max_pair_errors(a.poses, s.gt);
  EXPECT_LT(re, 1.0);
  EXPECT_LT(te, 2 * kVoxel);
}

TEST(ClassicalSynthetic, RefineWithPairsPullsInPerturbedPosesAndFallsBack) {
  auto s = make_scans(room(), 5, 13);
  // A sixth scan far outside the room: no pair with it can converge.
  Cloud far = s.scans[0];
  s.scans.push_back(far);
  s.gt.push_back(se3::make_pose(Eigen::Matrix3d::Identity(), {200.0, 0.0, 0.0}));
  std::mt19937 rng(21);
  PoseList init = s.gt;
  for (std::size_t k = 1; k < init.size(); ++k) {
    const Eigen::Matrix3d dR = classical_test::random_rotation(rng, 10.0);
    std::normal_distribution<double> g(0, 1);
    const Eigen::Vector3d dt = 0.3 * Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
    init[k] = se3::make_pose(dR, dt) * init[k];
  }
  std::vector<std::pair<int, int>> pairs;
  for (int i = 0; i < 6; ++i)
    for (int j = i + 1; j < 6; ++j) pairs.emplace_back(i, j);
  RefineOptions opt;
  opt.voxel = kVoxel;
  const AlignResult r = refine_with_pairs(s.scans, init, pairs, opt);
  PoseList first5(r.poses.begin(), r.poses.begin() + 5), gt5(s.gt.begin(), s.gt.begin() + 5);
  const auto [re, te] = max_pair_errors(first5, gt5);
  EXPECT_LT(re, 1.0);
  EXPECT_LT(te, 2 * kVoxel);
  EXPECT_EQ(r.num_pair_registrations, 15u);
  // Scan 5 keeps its (gauge-fixed) initial pose and is reported.
  const Pose expected = se3::inverse(init[0]) * init[5];
  EXPECT_TRUE(r.poses[5].isApprox(expected, 1e-9));
  bool reported = false;
  for (const auto& w : r.warnings) reported = reported || w.find("scan(s) 5") != std::string::npos;
  EXPECT_TRUE(reported);
  // Pairs with an invalid pose and bad pairs.
  EXPECT_THROW(refine_with_pairs(s.scans, init, {{0, 0}}, opt), InvalidInput);
  EXPECT_THROW(refine_with_pairs(s.scans, PoseList(3, Pose::Identity()), pairs, opt), InvalidInput);
  PoseList no_ref = init;
  no_ref[0] = invalid_pose();
  EXPECT_THROW(refine_with_pairs(s.scans, no_ref, pairs, opt), InvalidInput);
}

TEST(ClassicalSynthetic, BadInputIsRejectedClearly) {
  ClassicalOptions opt;
  EXPECT_THROW(register_classical({}, opt), InvalidInput);
  EXPECT_THROW(register_classical({room()}, opt), InvalidInput);
  const Cloud nan_cloud(50, Eigen::Vector3f::Constant(std::numeric_limits<float>::quiet_NaN()));
  try {
    register_classical({room(), nan_cloud}, opt);
    FAIL() << "expected InvalidInput";
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("scan 1"), std::string::npos) << e.what();
  }
  opt.reference = 2;
  EXPECT_THROW(register_classical({room(), room()}, opt), InvalidInput);
  opt.reference = 0;
  opt.graph = "dense";
  EXPECT_THROW(register_classical({room(), room()}, opt), InvalidInput);
  opt.graph = "full";
  opt.voxel = -1;
  EXPECT_THROW(register_classical({room(), room()}, opt), InvalidInput);
  opt.voxel = 1e-7;  // too fine for pcl::VoxelGrid's 32-bit indices
  EXPECT_THROW(register_classical({room(), room()}, opt), InvalidInput);
  opt.voxel = 0;
  opt.graph = "sparse";
  opt.sparse_neighbors = -1;
  EXPECT_THROW(register_classical({room(), room()}, opt), InvalidInput);
  opt.sparse_neighbors = 0;
  opt.joint_neighbors = -2;
  EXPECT_THROW(register_classical({room(), room()}, opt), InvalidInput);
}

TEST(ClassicalSynthetic, SparseGraphTriesConsecutivePairsOfASequence) {
  const auto s = make_scans(room(), 5, 4);
  PreprocessOptions pre;
  pre.voxel = kVoxel;
  const auto feats = preprocess_scans(s.scans, pre);
  PairwiseOptions pw;
  pw.voxel = kVoxel;
  auto tried = [&](int sequence_edges) {
    GraphOptions go;
    go.graph = "sparse";
    go.sparse_neighbors = 1;
    go.sequence_edges = sequence_edges;
    std::set<std::pair<int, int>> out;
    for (const auto& p : build_pose_graph(feats, pw, go).pairs) out.insert({p.i, p.j});
    return out;
  };
  const auto on = tried(1), off = tried(0), automatic = tried(-1);
  for (int i = 0; i + 1 < 5; ++i) EXPECT_TRUE(on.count({i, i + 1})) << i;
  for (const auto& p : descriptor_neighbour_pairs(feats, 1)) EXPECT_TRUE(on.count(p));  // added to them
  EXPECT_EQ(automatic, off);                           // below kSequenceEdgesFromScans scans: off
  GraphOptions bad;
  bad.graph = "sparse";
  bad.sequence_edges = 2;
  EXPECT_THROW(build_pose_graph(feats, pw, bad), InvalidInput);
}

TEST(ClassicalSynthetic, SparseFirstPassKeepsTheTreeWithinAThirdOfAllPairs) {
  EXPECT_EQ(sparse_first_pass_pairs(1), 0u);
  EXPECT_EQ(sparse_first_pass_pairs(2), 1u);   // a tree needs n - 1 ...
  EXPECT_EQ(sparse_first_pass_pairs(6), 5u);
  EXPECT_EQ(sparse_first_pass_pairs(8), 9u);   // ... beyond that a third of n (n - 1) / 2
  EXPECT_EQ(sparse_first_pass_pairs(60), 590u);
  const auto s = make_scans(room(), 8, 6);
  PreprocessOptions pre;
  pre.voxel = kVoxel;
  const auto feats = preprocess_scans(s.scans, pre);
  const auto tree = descriptor_neighbour_pairs(feats, 0), wide = descriptor_neighbour_pairs(feats, 3);
  const auto capped = descriptor_neighbour_pairs(feats, 3, sparse_first_pass_pairs(8));
  ASSERT_EQ(tree.size(), 7u);
  ASSERT_GT(wide.size(), 9u) << "three neighbours per scan must exceed the cap for the test to mean anything";
  EXPECT_EQ(capped.size(), 9u);
  const std::set<std::pair<int, int>> in_capped(capped.begin(), capped.end()), in_wide(wide.begin(), wide.end());
  for (const auto& p : tree) EXPECT_TRUE(in_capped.count(p)) << p.first << "-" << p.second;
  for (const auto& p : capped) EXPECT_TRUE(in_wide.count(p)) << p.first << "-" << p.second;
  // The pairs kept beyond the tree are the most similar of the neighbour pairs.
  double kept_worst = 0.0, dropped_best = 1e30;
  for (const auto& p : wide) {
    const double d = descriptor_distance(feats[p.first].descriptor, feats[p.second].descriptor);
    if (std::find(tree.begin(), tree.end(), p) != tree.end()) continue;
    if (in_capped.count(p))
      kept_worst = std::max(kept_worst, d);
    else
      dropped_best = std::min(dropped_best, d);
  }
  EXPECT_LE(kept_worst, dropped_best);
}

TEST(ClassicalSynthetic, AutoVoxelScalesWithTheScene) {
  const auto s = make_scans(room(), 3, 2);
  const double v = auto_voxel(s.scans);
  EXPECT_GT(v, 0.02);
  EXPECT_LT(v, 0.12);
  std::vector<Cloud> small = s.scans;  // the same scene at object scale (x 0.03)
  for (auto& c : small)
    for (auto& p : c) p *= 0.03f;
  const double vs = auto_voxel(small);
  EXPECT_NEAR(vs / v, 0.03, 0.01);
}

TEST(ClassicalSynthetic, FpfhCacheComputesEachScanOnceAndMatchesPreprocessScans) {
  const auto s = make_scans(room(), 4, 7);
  PreprocessOptions pre;
  pre.voxel = kVoxel;
  pre.threads = 2;
  const auto direct = preprocess_scans(s.scans, pre);
  PreprocessedScans cache;
  const auto& first = fpfh_features(s.scans, {2, 0}, pre, cache);
  ASSERT_EQ(first.size(), 4u);
  EXPECT_TRUE(first[0].points && first[2].points);
  EXPECT_FALSE(first[1].points || first[3].points);  // only what was asked for
  const auto kept = first[2].points;
  const auto& all = fpfh_features(s.scans, {0, 1, 2, 3}, pre, cache);  // in parallel, two at a time
  EXPECT_EQ(all[2].points, kept);                                      // not recomputed
  for (int k = 0; k < 4; ++k) {  // the same as preprocess_scans, whatever the thread split
    ASSERT_EQ(all[k].points->size(), direct[k].points->size()) << k;
    ASSERT_EQ(all[k].features->size(), direct[k].features->size()) << k;
    for (std::size_t q = 0; q < all[k].points->size(); ++q) {
      EXPECT_EQ((*all[k].points)[q].getVector3fMap(), (*direct[k].points)[q].getVector3fMap()) << k;
      EXPECT_TRUE(std::equal(std::begin((*all[k].features)[q].histogram), std::end((*all[k].features)[q].histogram),
                             std::begin((*direct[k].features)[q].histogram)))
          << k;
    }
    EXPECT_EQ(all[k].descriptor, direct[k].descriptor) << k;
  }
  PreprocessOptions coarser = pre;
  coarser.voxel = 2 * kVoxel;
  const auto& other = fpfh_features(s.scans, {2}, coarser, cache);  // other options: a fresh cache
  EXPECT_NE(other[2].points, kept);
  EXPECT_FALSE(other[0].points);
  EXPECT_DOUBLE_EQ(other[2].voxel, 2 * kVoxel);
  PreprocessOptions no_fpfh = pre;
  no_fpfh.compute_features = false;
  EXPECT_THROW(fpfh_features(s.scans, {0}, no_fpfh, cache), std::logic_error);
}
