// Classical pipeline on the real shared sequences (skipped if the data folder is absent).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "pcl_fuser/classical/classical_pipeline.hpp"
#include "pcl_fuser/core/scan_io.hpp"
#include "pcl_fuser/core/se3.hpp"

using namespace pcl_fuser;

namespace {

struct PairStats {
  double rr = 0, median_re = 0, median_te = 0;
};

double median(std::vector<double> v) {
  if (v.empty()) return INFINITY;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

/// RR (RE < 15 deg, TE < rr_te), median RE/TE over all pairs; missing poses count as failures.
PairStats pair_stats(const PoseList& pred, const PoseList& gt, double rr_te) {
  std::vector<double> re, te;
  int ok = 0, total = 0;
  for (std::size_t i = 0; i < gt.size(); ++i)
    for (std::size_t j = i + 1; j < gt.size(); ++j) {
      ++total;
      if (!is_valid_pose(pred[i]) || !is_valid_pose(pred[j])) {
        re.push_back(INFINITY);
        te.push_back(INFINITY);
        continue;
      }
      const Pose P = se3::inverse(pred[i]) * pred[j], G = se3::inverse(gt[i]) * gt[j];
      re.push_back(se3::rotation_error_deg(P.topLeftCorner<3, 3>(), G.topLeftCorner<3, 3>()));
      te.push_back((P.topRightCorner<3, 1>() - G.topRightCorner<3, 1>()).norm());
      ok += re.back() < 15.0 && te.back() < rr_te;
    }
  return {100.0 * ok / std::max(1, total), median(re), median(te)};
}

struct Case {
  const char* name;
  double rr_te;       ///< translation threshold of RR (scale-aware for the bunny)
  double min_rr;      ///< required RR of classical-full
  double max_med_re;  ///< required median RE (deg)
};

/// Loads the shared data set of the case (skipped where CI has no copy of it).
class ClassicalReal : public ::testing::TestWithParam<Case> {
 protected:
  void SetUp() override {
    const std::string dir = std::string(PCL_FUSER_SHARED_DATA) + "/" + GetParam().name;
    if (!std::filesystem::exists(dir + "/poses.txt")) GTEST_SKIP() << "no data at " << dir;
    seq = load_scan_folder(dir);
    gt = load_ground_truth(dir, seq.names);
  }
  ScanSequence seq;
  PoseList gt;
};

}  // namespace

TEST_P(ClassicalReal, BeatsIdentityWithHighRecall) {
  const Case c = GetParam();
  classical::ClassicalOptions opt;
  const AlignResult r = classical::register_classical(seq.clouds, opt);
  const PairStats s = pair_stats(r.poses, gt, c.rr_te);
  const PairStats id = pair_stats(PoseList(gt.size(), Pose::Identity()), gt, c.rr_te);
  std::printf("[classical-full] %-28s RR %.1f%% (identity %.1f%%)  median RE %.3f deg  TE %.4f m  #pairs %zu  %.1fs\n",
              c.name, s.rr, id.rr, s.median_re, s.median_te, r.num_pair_registrations, r.seconds);
  for (const auto& w : r.warnings) std::printf("  warning: %s\n", w.c_str());
  // Beats the identity baseline: higher RR, or (where identity already scores 100%, a short
  // camera clip) the same RR with a lower median rotation error.
  EXPECT_GE(s.rr, id.rr);
  EXPECT_TRUE(s.rr > id.rr || s.median_re < id.median_re) << s.median_re << " vs " << id.median_re;
  EXPECT_GE(s.rr, c.min_rr);
  EXPECT_LT(s.median_re, c.max_med_re);
  EXPECT_TRUE(r.poses[0].isApprox(Pose::Identity(), 1e-12));
}

TEST_P(ClassicalReal, SparseGraphNeedsLinearlyManyPairs) {
  const Case c = GetParam();
  classical::ClassicalOptions opt;
  opt.graph = "sparse";
  const AlignResult r = classical::register_classical(seq.clouds, opt);
  const PairStats s = pair_stats(r.poses, gt, c.rr_te);
  const std::size_t n = seq.clouds.size(), full = n * (n - 1) / 2;
  std::printf("[classical-sparse] %-28s RR %.1f%%  median RE %.3f deg  TE %.4f m  #pairs %zu of %zu\n", c.name, s.rr,
              s.median_re, s.median_te, r.num_pair_registrations, full);
  // A third of all pairs in the first pass, then bridges and a second partner for every scan
  // held by one consistent edge: O(N), and below all pairs.
  EXPECT_LE(r.num_pair_registrations, 3 * n);
  EXPECT_LT(r.num_pair_registrations, full);
  EXPECT_GE(s.rr, c.min_rr);
  EXPECT_LT(s.median_re, c.max_med_re);
}

INSTANTIATE_TEST_SUITE_P(SharedData, ClassicalReal,
                         ::testing::Values(Case{"3dmatch_redkitchen_frag6", 0.3, 90.0, 3.0},
                                           Case{"3dmatch_toolbox_rgbd_clip10", 0.3, 95.0, 3.0},
                                           Case{"stanford_bunny", 0.01, 80.0, 3.0}),
                         [](const auto& info) { return std::string(info.param.name); });

TEST(ClassicalRealReference, AnIsolatedReferenceNamesOneThatRegistersMore) {
  // Scan 0 (the reference) shares nothing with the others: every other scan stays unregistered
  // (poses are relative to the reference), and the warning says which reference would do better.
  const std::string dir = std::string(PCL_FUSER_SHARED_DATA) + "/3dmatch_toolbox_rgbd_clip10";
  if (!std::filesystem::exists(dir + "/poses.txt")) GTEST_SKIP() << "no data at " << dir;
  ScanSequence seq = load_scan_folder(dir);
  seq.clouds.resize(6);
  Cloud ball;  // a sphere of 1.5 m radius in front of the camera
  for (int k = 0; k < 4000; ++k) {
    const double z = -1.0 + 2.0 * (k + 0.5) / 4000.0, phi = 2.399963 * k, r = std::sqrt(1.0 - z * z);
    ball.push_back(Eigen::Vector3f(1.5 * r * std::cos(phi), 1.5 * r * std::sin(phi), 1.5 * z + 3.0));
  }
  seq.clouds[0] = ball;
  classical::ClassicalOptions opt;
  opt.graph = "sparse";
  const AlignResult r = classical::register_classical(seq.clouds, opt);
  EXPECT_EQ(std::count(r.registered.begin(), r.registered.end(), true), 1);
  bool said = false;
  for (const auto& w : r.warnings)
    said |= w.find("reference scan 0 is linked to 1 of 6 scans (itself included); with reference scan 1, 5 would be "
                   "registered") == 0;
  EXPECT_TRUE(said);
  opt.reference = 1;  // ... and it does
  const AlignResult r1 = classical::register_classical(seq.clouds, opt);
  EXPECT_EQ(std::count(r1.registered.begin(), r1.registered.end(), true), 5);
  for (const auto& w : r1.warnings) EXPECT_EQ(w.find("with reference scan"), std::string::npos) << w;
}

TEST(ClassicalSparseRoom, EveryScanOfTheBundledRoomOnFourRansacSeeds) {
  // A symmetric room: a scan turned by 180 deg overlaps one partner well. The sparse graph used to
  // stop once its edges joined every scan, leaving scans held by one (flipped) edge, or by edges
  // that disagreed and were all rejected: RR 53.6 / 53.6 / 53.6 / 75% on seeds 0-3. Scans with
  // fewer than two consistent edges now get more partners.
  const std::string dir = std::string(PCL_FUSER_SOURCE_DIR) + "/examples/data/synthetic_room";
  const ScanSequence seq = load_scan_folder(dir);
  const PoseList gt = load_ground_truth(dir, seq.names);
  for (std::uint64_t seed = 0; seed < 4; ++seed) {
    classical::ClassicalOptions opt;
    opt.graph = "sparse";
    opt.seed = seed;
    opt.threads = 2;
    const AlignResult r = classical::register_classical(seq.clouds, opt);
    const PairStats s = pair_stats(r.poses, gt, 0.3);
    EXPECT_EQ(s.rr, 100.0) << "seed " << seed;
    EXPECT_LT(r.num_pair_registrations, seq.size() * (seq.size() - 1) / 2) << "seed " << seed;
  }
}
