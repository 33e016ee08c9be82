// Registration metrics: exact values for known perturbations, gauge invariance, failures,
// overlap, and ground truth scoring perfectly on the shared sets.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <random>

#include "foundation_test_util.hpp"
#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/core/metrics.hpp"
#include "pcl_fuser/core/scan_io.hpp"
#include "pcl_fuser/core/se3.hpp"

using namespace pcl_fuser;

namespace {

constexpr double kPi = 3.14159265358979323846;

PoseList random_poses(std::size_t n, unsigned seed) {
  std::mt19937 rng(seed);
  PoseList p;
  for (std::size_t k = 0; k < n; ++k) p.push_back(test_util::random_pose(rng));
  return p;
}

const PairMetric& pair(const MetricsReport& r, int i, int j) {
  for (const auto& p : r.pairs)
    if (p.i == i && p.j == j) return p;
  throw std::runtime_error("no pair");
}

// A planar grid of points (z = 0) spanning [x0, x0 + w] x [0, h] with spacing s.
Cloud plane(double x0, double w, double h, double s) {
  Cloud c;
  for (double x = x0; x <= x0 + w + 1e-9; x += s)
    for (double y = 0; y <= h + 1e-9; y += s) c.emplace_back(static_cast<float>(x), static_cast<float>(y), 0.0f);
  return c;
}

}  // namespace

TEST(Metrics, GroundTruthScoresPerfectly) {
  const PoseList gt = random_poses(6, 1);
  const MetricsReport r = evaluate_poses(gt, gt);
  EXPECT_EQ(r.all.num_pairs, 15u);
  EXPECT_EQ(r.all.num_failed, 0u);
  EXPECT_DOUBLE_EQ(r.all.rr, 100.0);
  for (int k = 0; k < 5; ++k) {
    EXPECT_DOUBLE_EQ(r.all.rotation_ecdf[k], 100.0);
    EXPECT_DOUBLE_EQ(r.all.translation_ecdf[k], 100.0);
  }
  EXPECT_LT(r.all.mean_re, 1e-10);
  EXPECT_LT(r.all.mean_te, 1e-12);
  EXPECT_FALSE(r.has_overlap);
  EXPECT_TRUE(std::isnan(r.all.rr_scaled));
}

TEST(Metrics, TranslatingOneScanGivesExactlyThatTE) {
  const PoseList gt = random_poses(5, 2);
  PoseList pred = gt;
  const int k = 2;
  const Eigen::Vector3d d(0.072, -0.096, 0.0);  // |d| = 0.12 m, world frame
  pred[k] = se3::make_pose(Eigen::Matrix3d::Identity(), d) * gt[k];
  const MetricsReport r = evaluate_poses(pred, gt);
  for (const auto& p : r.pairs) {
    const bool involved = p.i == k || p.j == k;
    EXPECT_NEAR(p.rotation_error_deg, 0.0, 1e-9);
    EXPECT_NEAR(p.translation_error_m, involved ? 0.12 : 0.0, 1e-12) << p.i << "," << p.j;
  }
  EXPECT_DOUBLE_EQ(r.all.rr, 100.0);  // 0.12 < 0.3
  // TE ECDF: 6 of 10 pairs are exact, 4 at 0.12 m (not below 0.05 or 0.1, below 0.25).
  EXPECT_DOUBLE_EQ(r.all.translation_ecdf[0], 60.0);
  EXPECT_DOUBLE_EQ(r.all.translation_ecdf[1], 60.0);
  EXPECT_DOUBLE_EQ(r.all.translation_ecdf[2], 100.0);
  EXPECT_NEAR(r.all.mean_te, 0.048, 1e-12);
  EXPECT_NEAR(r.all.median_te, 0.0, 1e-12);
}

TEST(Metrics, RotatingOneScanGivesExactlyThatRE) {
  const PoseList gt = random_poses(5, 3);
  PoseList pred = gt;
  const int k = 1;
  const double alpha = 20.0;  // degrees, about the scan's own origin
  const Eigen::Vector3d axis = Eigen::Vector3d(1, 2, 2).normalized();
  const Eigen::Matrix3d D = se3::so3_exp(alpha * kPi / 180.0 * axis);
  pred[k] = gt[k] * se3::make_pose(D, Eigen::Vector3d::Zero());
  const MetricsReport r = evaluate_poses(pred, gt);
  std::size_t failing = 0;
  for (const auto& p : r.pairs) {
    const Pose Tij = se3::inverse(gt[p.i]) * gt[p.j];
    double te = 0.0;
    if (p.j == k) te = 0.0;  // T_ik D: the origin of scan k does not move
    if (p.i == k) te = (D.transpose() * Tij.topRightCorner<3, 1>() - Tij.topRightCorner<3, 1>()).norm();
    const bool involved = p.i == k || p.j == k;
    EXPECT_NEAR(p.rotation_error_deg, involved ? alpha : 0.0, 1e-9) << p.i << "," << p.j;
    EXPECT_NEAR(p.translation_error_m, te, 1e-12) << p.i << "," << p.j;
    failing += involved;
  }
  EXPECT_EQ(failing, 4u);
  EXPECT_DOUBLE_EQ(r.all.rr, 60.0);            // RE 20 > 15 for the 4 pairs of scan 1
  EXPECT_DOUBLE_EQ(r.all.rotation_ecdf[2], 60.0);  // < 10 deg
  EXPECT_DOUBLE_EQ(r.all.rotation_ecdf[3], 100.0);  // < 30 deg
  EXPECT_NEAR(r.all.mean_re, 8.0, 1e-9);
  EXPECT_NEAR(r.all.median_re, 0.0, 1e-9);
}

TEST(Metrics, GaugeChangeGivesTheSameScores) {
  const PoseList gt = random_poses(6, 4);
  PoseList pred = gt;
  std::mt19937 rng(5);
  for (auto& T : pred) T = T * se3::exp((Vector6d() << 0.05, -0.1, 0.2, 0.1, 0.3, -0.2).finished() * std::uniform_real_distribution<double>(0, 1)(rng));
  const MetricsReport a = evaluate_poses(pred, gt);
  const Pose G = test_util::random_pose(rng, 3.0, 50.0);
  PoseList moved = pred, gt_moved = gt;
  for (auto& T : moved) T = G * T;
  const Pose H = test_util::random_pose(rng);  // the ground truth in another gauge too
  for (auto& T : gt_moved) T = H * T;
  const MetricsReport b = evaluate_poses(moved, gt_moved);
  ASSERT_EQ(a.pairs.size(), b.pairs.size());
  for (std::size_t k = 0; k < a.pairs.size(); ++k) {
    EXPECT_NEAR(a.pairs[k].rotation_error_deg, b.pairs[k].rotation_error_deg, 1e-8);
    EXPECT_NEAR(a.pairs[k].translation_error_m, b.pairs[k].translation_error_m, 1e-10);
  }
  EXPECT_DOUBLE_EQ(a.all.rr, b.all.rr);
  EXPECT_EQ(a.all.rotation_ecdf, b.all.rotation_ecdf);
  // Gauge-fixing to any reference changes nothing either.
  const MetricsReport c = evaluate_poses(se3::gauge_fix(pred, 3), se3::gauge_fix(gt, 5));
  for (std::size_t k = 0; k < a.pairs.size(); ++k)
    EXPECT_NEAR(a.pairs[k].translation_error_m, c.pairs[k].translation_error_m, 1e-10);
}

TEST(Metrics, MissingAndNonFinitePosesAreFailedPairs) {
  const PoseList gt = random_poses(5, 6);
  PoseList pred = gt;
  pred[0] = invalid_pose();
  pred[3](1, 2) = std::numeric_limits<double>::infinity();
  const MetricsReport r = evaluate_poses(pred, gt);
  EXPECT_EQ(r.num_missing_scans, 2u);
  EXPECT_EQ(r.all.num_pairs, 10u);
  EXPECT_EQ(r.all.num_failed, 7u);  // pairs touching 0 or 3: 4 + 4 - 1
  EXPECT_TRUE(pair(r, 0, 1).failed);
  EXPECT_TRUE(std::isinf(pair(r, 0, 1).rotation_error_deg));
  EXPECT_TRUE(pair(r, 1, 3).failed);
  EXPECT_FALSE(pair(r, 1, 2).failed);
  EXPECT_DOUBLE_EQ(r.all.rr, 30.0);
  EXPECT_DOUBLE_EQ(r.all.rotation_ecdf[4], 30.0);
  EXPECT_DOUBLE_EQ(r.all.translation_ecdf[4], 30.0);
  EXPECT_NEAR(r.all.mean_re, 0.0, 1e-9);  // means over the 3 valid pairs
  // Everything missing: no crash, zero recall, no means.
  const MetricsReport z = evaluate_poses(PoseList(5, invalid_pose()), gt);
  EXPECT_DOUBLE_EQ(z.all.rr, 0.0);
  EXPECT_TRUE(std::isnan(z.all.mean_re));
  EXPECT_TRUE(z.to_json()["all"]["mean_re_deg"].is_null());
  // Missing GT poses are not scored.
  PoseList gt2 = gt;
  gt2[4] = invalid_pose();
  EXPECT_EQ(evaluate_poses(gt, gt2).all.num_pairs, 6u);
  EXPECT_THROW(evaluate_poses(PoseList(4), gt), InvalidInput);
}

TEST(Metrics, OverlapOfSyntheticPlanes) {
  const Cloud a = plane(0.0, 1.0, 1.0, 0.01);
  const Cloud b = plane(0.5, 1.0, 1.0, 0.01);  // half of a's area overlaps b
  const Pose I = Pose::Identity();
  EXPECT_NEAR(pair_overlap(a, I, a, I, 0.03), 1.0, 1e-12);
  EXPECT_NEAR(pair_overlap(a, I, b, I, 0.03), 0.5, 0.04);
  const Pose far = se3::make_pose(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0, 0, 0.5));
  EXPECT_NEAR(pair_overlap(a, I, a, far, 0.03), 0.0, 1e-12);
  // Placing by poses: b moved back onto a overlaps fully.
  const Pose back = se3::make_pose(Eigen::Matrix3d::Identity(), Eigen::Vector3d(-0.5, 0, 0));
  EXPECT_NEAR(pair_overlap(a, I, b, back, 0.03), 1.0, 1e-12);
}

TEST(Metrics, OverlappingSubsetAndScaledRecall) {
  // Three 1 m planes: 0 and 1 overlap fully, 2 lies far away.
  std::vector<Cloud> clouds = {plane(0, 1, 1, 0.02), plane(0, 1, 1, 0.02), plane(0, 1, 1, 0.02)};
  PoseList gt = {Pose::Identity(), Pose::Identity(),
                 se3::make_pose(Eigen::Matrix3d::Identity(), Eigen::Vector3d(3, 0, 0))};
  PoseList pred = gt;
  pred[1] = se3::make_pose(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0.2, 0, 0));  // TE 0.2 on (0,1), (1,2)
  const MetricsReport r = evaluate_poses(pred, gt, clouds);
  ASSERT_TRUE(r.has_overlap);
  EXPECT_NEAR(r.scene_diagonal, std::sqrt(16.0 + 1.0), 1e-6);
  EXPECT_NEAR(r.overlap_radius, 0.03, 1e-12);
  EXPECT_NEAR(pair(r, 0, 1).gt_overlap, 1.0, 1e-12);
  EXPECT_NEAR(pair(r, 0, 2).gt_overlap, 0.0, 1e-12);
  EXPECT_EQ(r.overlapping.num_pairs, 1u);
  EXPECT_NEAR(r.overlapping.mean_te, 0.2, 1e-7);
  // Scaled threshold 5% of 4.12 m = 0.206 m: 0.2 passes.
  EXPECT_NEAR(r.scaled_translation_threshold, 0.05 * std::sqrt(17.0), 1e-6);
  EXPECT_DOUBLE_EQ(r.all.rr_scaled, 100.0);
  // Shrink everything 10x: the same relative error (0.02 m on a 0.41 m scene) still passes the
  // scaled recall; 10% more error fails it while RR (0.3 m) cannot tell.
  for (auto& c : clouds)
    for (auto& p : c) p *= 0.1f;
  for (auto* P : {&gt, &pred})
    for (auto& T : *P) T.topRightCorner<3, 1>() *= 0.1;
  const MetricsReport s = evaluate_poses(pred, gt, clouds);
  EXPECT_NEAR(s.overlap_radius, 0.01 * std::sqrt(17.0) * 0.1, 1e-6);  // 1% of the diagonal
  EXPECT_DOUBLE_EQ(s.all.rr_scaled, 100.0);
  pred[1].topRightCorner<3, 1>() *= 1.1;  // 0.022 m > 5% of 0.412 m
  EXPECT_DOUBLE_EQ(evaluate_poses(pred, gt, clouds).all.rr_scaled, 100.0 / 3.0);
  EXPECT_DOUBLE_EQ(evaluate_poses(pred, gt, clouds).all.rr, 100.0);
}

TEST(Metrics, JsonAndTable) {
  const PoseList gt = random_poses(4, 7);
  PoseList pred = gt;
  pred[2] = invalid_pose();
  const MetricsReport r = evaluate_poses(pred, gt);
  const nlohmann::json j = r.to_json();
  EXPECT_EQ(j["num_scans"], 4);
  EXPECT_EQ(j["all"]["num_failed_pairs"], 3);
  EXPECT_DOUBLE_EQ(j["all"]["rr"].get<double>(), 50.0);
  EXPECT_EQ(j["all"]["rotation_ecdf_deg"].size(), 5u);
  EXPECT_TRUE(j["all"]["rotation_ecdf_deg"].contains("3"));
  EXPECT_TRUE(j["all"]["translation_ecdf_m"].contains("0.05"));
  EXPECT_EQ(j["pairs"].size(), 6u);
  EXPECT_FALSE(j.contains("overlapping"));
  const MetricsReport id = evaluate_poses(PoseList(4, Pose::Identity()), gt);
  const std::string t = format_metrics_table({{"prediction", &r}, {"identity", &id}});
  EXPECT_NE(t.find("prediction"), std::string::npos);
  EXPECT_NE(t.find("identity"), std::string::npos);
  EXPECT_NE(t.find("RR %"), std::string::npos);
  EXPECT_NE(t.find("50.0"), std::string::npos);
  EXPECT_NE(t.find("6 (3)"), std::string::npos);
}

TEST(Metrics, SharedSetsGroundTruthIsPerfect) {
  const auto sets = test_util::shared_sets();
  if (sets.empty()) GTEST_SKIP() << "shared data not found at " << PCL_FUSER_SHARED_DATA;
  for (const auto& s : sets) {
    SCOPED_TRACE(s);
    const ScanSequence seq = load_scan_folder(s);
    const PoseList gt = load_ground_truth(s, seq.names);
    const GroundTruthGeometry geom = compute_gt_geometry(seq.clouds, gt);
    const MetricsReport r = evaluate_poses(gt, gt, &geom);
    const std::size_t n = seq.size();
    EXPECT_EQ(r.all.num_pairs, n * (n - 1) / 2);
    EXPECT_DOUBLE_EQ(r.all.rr, 100.0);
    EXPECT_DOUBLE_EQ(r.all.rr_scaled, 100.0);
    EXPECT_LT(r.all.mean_re, 1e-6);
    EXPECT_LT(r.all.mean_te, 1e-9);
    ASSERT_TRUE(r.has_overlap);
    EXPECT_GT(r.overlapping.num_pairs, 0u);
    EXPECT_DOUBLE_EQ(r.overlapping.rr, 100.0);
    // Identity is a worse prediction wherever the scans are not already aligned.
    const MetricsReport id = evaluate_poses(PoseList(n, Pose::Identity()), gt, &geom);
    EXPECT_GT(id.all.mean_re + id.all.mean_te, 0.01);
    if (s.find("redkitchen") != std::string::npos) {
      // SOURCE.md: the 0 <-> 1 overlap at 3 cm is ~0.8 (gt.log says 0.80).
      EXPECT_NEAR(r.overlap_radius, 0.03, 1e-12);
      EXPECT_NEAR(pair(r, 0, 1).gt_overlap, 0.8, 0.08);
    }
    if (s.find("bunny") != std::string::npos) {
      EXPECT_LT(r.overlap_radius, 0.005);  // object scale
    }
  }
}
