// fuser+icp's geometric half: refine an approximate layout on the pairs it says overlap.
#include <gtest/gtest.h>

#include <filesystem>
#include <limits>
#include <random>

#include "pcl_fuser/classical/layout_refinement.hpp"
#include "pcl_fuser/classical/pairwise.hpp"
#include "pcl_fuser/classical/preprocess.hpp"
#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/core/pair_selection.hpp"
#include "pcl_fuser/core/pose_io.hpp"
#include "pcl_fuser/core/scan_io.hpp"
#include "pcl_fuser/core/se3.hpp"
#include "pcl_fuser/multiview_registration.hpp"

using namespace pcl_fuser;

namespace {

const std::string kSample = std::string(PCL_FUSER_SOURCE_DIR) + "/examples/data/synthetic_room";

struct Sample {
  ScanSequence seq;
  PoseList gt;
};

const Sample& sample() {
  static const Sample s = [] {
    Sample out;
    out.seq = load_scan_folder(kSample);
    out.gt = load_ground_truth(kSample, out.seq.names);
    return out;
  }();
  return s;
}

/// A layout saved under tests/data, in the sample's scan order.
PoseList saved_layout(const std::string& file) {
  return poses_for_scans(read_poses(std::string(PCL_FUSER_SOURCE_DIR) + "/tests/data/" + file), sample().seq.names);
}

/// FUSER-like error: each scan's pose moved by a random rotation up to max_deg about its own
/// sensor origin and a translation up to max_m.
PoseList perturb(const PoseList& gt, double max_deg, double max_m, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  PoseList out;
  for (const auto& T : gt) {
    Eigen::Vector3d axis(u(rng), u(rng), u(rng));
    Eigen::Vector3d dir(u(rng), u(rng), u(rng));
    Vector6d xi;
    xi << axis.normalized() * (max_deg * M_PI / 180.0) * std::abs(u(rng)),
        dir.normalized() * max_m * std::abs(u(rng));
    out.push_back(T * se3::exp(xi));
  }
  return out;
}

void expect_close_to_gt(const PoseList& pred, const PoseList& gt, const std::vector<int>& scans, double max_deg,
                        double max_m) {
  const PoseList g = se3::gauge_fix(gt, 0);
  const PoseList p = se3::gauge_fix(pred, 0);
  for (int i : scans) {
    EXPECT_LT(se3::rotation_error_deg(p[i].block<3, 3>(0, 0), g[i].block<3, 3>(0, 0)), max_deg) << "scan " << i;
    EXPECT_LT(se3::translation_error(p[i].block<3, 1>(0, 3), g[i].block<3, 1>(0, 3)), max_m) << "scan " << i;
  }
}

}  // namespace

TEST(PairSelection, KeepsSpanningTreeAndBestPartners) {
  // 5 scans on a line: i overlaps i+1 strongly, i+2 weakly.
  std::vector<std::vector<double>> ov(5, std::vector<double>(5, 0.0));
  for (int i = 0; i < 5; ++i) {
    ov[i][i] = 1;
    if (i + 1 < 5) ov[i][i + 1] = ov[i + 1][i] = 0.6;
    if (i + 2 < 5) ov[i][i + 2] = ov[i + 2][i] = 0.02;  // below min_overlap
  }
  PairSelectionOptions o;
  o.neighbors = 1;
  const auto pairs = select_pairs(ov, o);
  ASSERT_EQ(pairs.size(), 4u);
  for (int k = 0; k < 4; ++k) {
    EXPECT_EQ(pairs[k].i, k);
    EXPECT_EQ(pairs[k].j, k + 1);
  }
}

TEST(PairSelection, LayoutOverlapSeesOverlapOnlyWhenPlacedTogether) {
  const auto& s = sample();
  PairSelectionOptions o;
  const auto good = layout_overlap(s.seq.clouds, s.gt, o);
  PoseList apart = s.gt;
  apart[1].block<3, 1>(0, 3) += Eigen::Vector3d(100, 0, 0);
  const auto bad = layout_overlap(s.seq.clouds, apart, o);
  EXPECT_GT(good[0][1], 0.2);
  EXPECT_EQ(bad[0][1], 0.0);
}

TEST(LayoutRefinement, RecoversGroundTruthFromFuserLikeErrors) {
  const auto& s = sample();
  const PoseList init = perturb(s.gt, 10.0, 0.3, 7);
  classical::LayoutRefineOptions o;
  const AlignResult r = classical::refine_layout(s.seq.clouds, init, o);
  const int n = static_cast<int>(s.seq.size());
  ASSERT_EQ(r.poses.size(), s.seq.size());
  EXPECT_LE(r.num_pair_registrations, static_cast<std::size_t>(8 * n));  // two rounds of <= 4 per scan
  std::vector<int> all(n);
  for (int i = 0; i < n; ++i) {
    all[i] = i;
    EXPECT_TRUE(r.registered[i]) << "scan " << i;
  }
  // The initial error is up to 10 deg / 0.3 m; ICP precision is a few centimetres.
  expect_close_to_gt(r.poses, s.gt, all, 1.5, 0.05);
}

TEST(LayoutRefinement, RealFuserLayoutRefinesWithinACentimetreInOneRoundAndInTwo) {
  // A real FUSER layout of the sample a few degrees off. Before line-like neighbourhoods lost their
  // normals, ICP from it settled scans 5-7 ~9 cm off and only the second round (pairs picked again
  // at the refined poses) fixed them; now one round is within a centimetre and the second must
  // keep it there. The pairs of scans 2-4 observe one translation weakly: a degeneracy test that
  // frees it lets them slide 25-40 cm (pairwise.cpp).
  const auto& s = sample();
  const PoseList layout = saved_layout("synthetic_room_fuser_layout.txt");
  classical::LayoutRefineOptions o;
  o.threads = 2;
  o.reselect_round = false;
  const AlignResult one = classical::refine_layout(s.seq.clouds, layout, o);
  o.reselect_round = true;
  const AlignResult two = classical::refine_layout(s.seq.clouds, layout, o);
  const PoseList g = se3::gauge_fix(s.gt, 0), p1 = se3::gauge_fix(one.poses, 0), p2 = se3::gauge_fix(two.poses, 0);
  double worst1 = 0, worst2 = 0, initial = 0;
  const PoseList l = se3::gauge_fix(layout, 0);
  for (std::size_t i = 0; i < g.size(); ++i) {
    initial = std::max(initial, se3::translation_error(l[i].block<3, 1>(0, 3), g[i].block<3, 1>(0, 3)));
    worst1 = std::max(worst1, se3::translation_error(p1[i].block<3, 1>(0, 3), g[i].block<3, 1>(0, 3)));
    worst2 = std::max(worst2, se3::translation_error(p2[i].block<3, 1>(0, 3), g[i].block<3, 1>(0, 3)));
  }
  EXPECT_GT(initial, 0.05) << "the layout is already close; the test would show nothing";
  EXPECT_LT(worst1, 0.01);
  EXPECT_LT(worst2, 0.01);
  EXPECT_GT(two.num_pair_registrations, one.num_pair_registrations);
}

TEST(LayoutRefinement, WildlyWrongScanIsReportedAndOthersUnaffected) {
  const auto& s = sample();
  PoseList init = perturb(s.gt, 5.0, 0.15, 11);
  const int wrong = 3;
  init[wrong].block<3, 1>(0, 3) += Eigen::Vector3d(60, -40, 25);
  classical::LayoutRefineOptions o;
  o.fallback_candidates = 0;  // no geometric fallback: the scan keeps its layout pose
  const AlignResult r = classical::refine_layout(s.seq.clouds, init, o);
  bool reported = false;
  for (const auto& w : r.warnings)
    if (w.find(std::to_string(wrong)) != std::string::npos) reported = true;
  EXPECT_TRUE(reported || !r.registered[wrong]) << "the misplaced scan must be reported";
  std::vector<int> others;
  for (int i = 0; i < static_cast<int>(s.seq.size()); ++i)
    if (i != wrong) others.push_back(i);
  expect_close_to_gt(r.poses, s.gt, others, 1.5, 0.05);
}

TEST(LayoutRefinement, FallbackRePlacesMisplacedScans) {
  // Two scans far off (one 120 deg turned, one 70 m away): no ICP edge can tie them, FPFH +
  // RANSAC against their layout partners does, and they end at ICP precision like the rest.
  const auto& s = sample();
  PoseList init = perturb(s.gt, 5.0, 0.15, 5);
  Vector6d turn;
  turn << 0, 2.1, 0, 0, 0, 0;
  init[2] = init[2] * se3::exp(turn);
  init[6].block<3, 1>(0, 3) += Eigen::Vector3d(50, 40, -30);
  const AlignResult r = classical::refine_layout(s.seq.clouds, init, {});
  std::vector<int> all(s.seq.size());
  for (int i = 0; i < static_cast<int>(s.seq.size()); ++i) all[i] = i;
  expect_close_to_gt(r.poses, s.gt, all, 1.5, 0.05);
  // First round <= 4 per scan + 4 RANSAC candidates per misplaced scan, reselect round <= 4 per scan.
  EXPECT_LE(r.num_pair_registrations, 8 * s.seq.size() + 2 * 4);
}

TEST(LayoutRefinement, UnreliableLayoutHandsOverToClassicalSparse) {
  // Every scan but the reference 40 m away in its own direction and turned: ICP ties nothing, so
  // the layout is not trusted at all and the descriptor-chosen sparse graph registers the scans.
  const auto& s = sample();
  std::mt19937 rng(21);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  PoseList init = s.gt;
  for (std::size_t i = 1; i < init.size(); ++i) {
    Vector6d xi;
    xi << u(rng), u(rng), u(rng), 40.0 * Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    init[i] = init[i] * se3::exp(xi);
  }
  const AlignResult r = classical::refine_layout(s.seq.clouds, init, {});
  ASSERT_FALSE(r.warnings.empty());
  EXPECT_NE(r.warnings.front().find("classical-sparse"), std::string::npos) << r.warnings.front();
  std::vector<int> all(s.seq.size());
  for (int i = 0; i < static_cast<int>(s.seq.size()); ++i) all[i] = i;
  expect_close_to_gt(r.poses, s.gt, all, 1.5, 0.05);

  classical::LayoutRefineOptions never;
  never.min_tied_fraction = 0.0;
  never.fallback_candidates = 0;
  const AlignResult kept = classical::refine_layout(s.seq.clouds, init, never);
  for (const auto& w : kept.warnings) EXPECT_EQ(w.find("classical-sparse"), std::string::npos) << w;

  classical::LayoutRefineOptions bad;
  bad.min_tied_fraction = 1.5;
  EXPECT_THROW(classical::refine_layout(s.seq.clouds, init, bad), InvalidInput);
}

TEST(LayoutRefinement, LayoutTiedByWrongMinimaIsCheckedAgainstClassicalSparse) {
  // Prior v2's (p12's) layout of this room, scans 2-6 17-66 deg off: ICP ties every scan, but into wrong
  // minima (scan 1 slid 0.5 m, scans 3-4 turned 47 deg), and the synchronisation accepts edges
  // on only 7 of the 16 pairs. Unchecked that result is returned as converged (25% RR);
  // classical-sparse's edges overlap more and its poses are right.
  const auto& s = sample();
  const PoseList layout = saved_layout("synthetic_room_p12_layout.txt");
  classical::LayoutRefineOptions o;
  o.threads = 2;
  const AlignResult r = classical::refine_layout(s.seq.clouds, layout, o);
  ASSERT_FALSE(r.warnings.empty());
  EXPECT_NE(r.warnings.front().find("checked against classical-sparse"), std::string::npos) << r.warnings.front();
  EXPECT_NE(r.warnings.front().find("classical-sparse's poses returned"), std::string::npos) << r.warnings.front();
  std::vector<int> all(s.seq.size());
  for (int i = 0; i < static_cast<int>(s.seq.size()); ++i) all[i] = i;
  expect_close_to_gt(r.poses, s.gt, all, 1.5, 0.05);

  o.min_confirmed_fraction = 0.0;
  const AlignResult unchecked = classical::refine_layout(s.seq.clouds, layout, o);
  const PoseList g = se3::gauge_fix(s.gt, 0), p = se3::gauge_fix(unchecked.poses, 0);
  double worst = 0.0;
  for (std::size_t i = 0; i < g.size(); ++i)
    worst = std::max(worst, se3::translation_error(p[i].block<3, 1>(0, 3), g[i].block<3, 1>(0, 3)));
  EXPECT_GT(worst, 0.3) << "the layout no longer misleads ICP; the test would show nothing";
  EXPECT_LT(unchecked.num_pair_registrations, r.num_pair_registrations);

  o.min_confirmed_fraction = -0.1;
  EXPECT_THROW(classical::refine_layout(s.seq.clouds, layout, o), InvalidInput);
}

TEST(LayoutRefinement, FallbackPlacementNoEdgeConfirmsIsChecked) {
  // Scan 4 off by prior p13's error on this room (67 deg, 0.5 m), the rest near the truth: ICP
  // ties all but scan 4, whose FPFH + RANSAC edges against the tied scans turn it 90-120 deg and
  // agree on nothing. Taken unchecked, such a guess was returned as converged. This room is
  // nearly symmetric: scan 4 turned 121 deg overlaps its partners more than at the truth, and
  // only the free-space check (scan 6 sees through it, and it through scan 6) finds it wrong.
  const auto& s = sample();
  PoseList layout = perturb(s.gt, 3.0, 0.05, 7);
  Vector6d p13_error;
  p13_error << -0.098, 1.057, 0.483, 0.414, 0.080, -0.335;
  layout[4] = layout[4] * se3::exp(p13_error);
  classical::LayoutRefineOptions o;
  o.threads = 2;
  const AlignResult r = classical::refine_layout(s.seq.clouds, layout, o);
  ASSERT_FALSE(r.warnings.empty());
  std::vector<int> all(s.seq.size());
  for (int i = 0; i < static_cast<int>(s.seq.size()); ++i) all[i] = i;
  expect_close_to_gt(r.poses, s.gt, all, 1.5, 0.05);

  o.min_confirmed_fraction = 0.0;  // no checks: the guess is returned as it is
  o.free_space.max_violation = 1.0;
  const AlignResult unchecked = classical::refine_layout(s.seq.clouds, layout, o);
  for (const auto& w : unchecked.warnings) EXPECT_EQ(w.find("classical-sparse"), std::string::npos) << w;
  EXPECT_LT(unchecked.num_pair_registrations, r.num_pair_registrations);
  const PoseList g = se3::gauge_fix(s.gt, 0), p = se3::gauge_fix(unchecked.poses, 0);
  EXPECT_GT(se3::rotation_error_deg(p[4].block<3, 3>(0, 0), g[4].block<3, 3>(0, 0)), 15.0)
      << "RANSAC now places scan 4 right; the test would show nothing";
}

TEST(LayoutRefinement, ScanInAnotherScansFreeSpaceIsPlacedAgain) {
  // Prior p17's layout of this room turns scan 4 by 80 deg: ICP ties it at 121 deg / 3.4 m by
  // three edges that agree (scans 0, 1, 7; overlap 0.36-0.38), no edge check fires, and the
  // accepted edges overlap more than classical-sparse's (7.84 vs 7.62). But scan 4 and scan 6,
  // with which it has no edge, each lie in space the other's sensor saw through (14% and 20% of
  // their points): scan 4's edges are cut and RANSAC places it again, refusing placements into
  // observed free space (the wrong turn, agreed by three partners, is one).
  const auto& s = sample();
  const PoseList layout = saved_layout("synthetic_room_p17_layout.txt");
  std::vector<int> all(s.seq.size());
  for (int i = 0; i < static_cast<int>(s.seq.size()); ++i) all[i] = i;
  classical::LayoutRefineOptions o;
  o.threads = 2;
  const AlignResult r = classical::refine_layout(s.seq.clouds, layout, o);
  ASSERT_FALSE(r.warnings.empty());
  EXPECT_NE(r.warnings.front().find("scan 4 contradicted what other scans' sensors saw"), std::string::npos)
      << r.warnings.front();
  expect_close_to_gt(r.poses, s.gt, all, 1.5, 0.05);

  classical::LayoutRefineOptions off = o;
  off.free_space.max_violation = 1.0;
  const AlignResult unchecked = classical::refine_layout(s.seq.clouds, layout, off);
  for (const auto& w : unchecked.warnings) EXPECT_EQ(w.find("contradict"), std::string::npos) << w;
  const PoseList g = se3::gauge_fix(s.gt, 0), p = se3::gauge_fix(unchecked.poses, 0);
  EXPECT_GT(se3::rotation_error_deg(p[4].block<3, 3>(0, 0), g[4].block<3, 3>(0, 0)), 15.0)
      << "ICP now places scan 4 right from this layout; the test would show nothing";

  classical::LayoutRefineOptions report_only = o;  // no fallback, no comparison: only reported
  report_only.fallback_candidates = 0;
  report_only.min_confirmed_fraction = 0.0;
  const AlignResult reported = classical::refine_layout(s.seq.clouds, layout, report_only);
  bool named = false;
  for (const auto& w : reported.warnings)
    named = named || (w.find("4-6") != std::string::npos && w.find("not checked") != std::string::npos);
  EXPECT_TRUE(named) << "the contradicting pair should be named in a warning";
}

TEST(LayoutRefinement, RecoversRealRgbdFramesFromFuserLikeErrors) {
  const std::string dir = std::string(PCL_FUSER_SHARED_DATA) + "/3dmatch_toolbox_rgbd_clip10";
  if (!std::filesystem::exists(dir + "/poses.txt")) GTEST_SKIP() << "no data at " << dir;
  const ScanSequence seq = load_scan_folder(dir);
  const PoseList gt = load_ground_truth(dir, seq.names);
  const AlignResult r = classical::refine_layout(seq.clouds, perturb(gt, 10.0, 0.3, 3), {});
  std::vector<int> all(seq.size());
  for (int i = 0; i < static_cast<int>(seq.size()); ++i) all[i] = i;
  expect_close_to_gt(r.poses, gt, all, 1.5, 0.05);
}

TEST(LayoutRefinement, WrongIcpEdgesOfAnObjectAreCaughtByTheirResidual) {
  // A real FUSER layout of the turntable bunny with several scans 120-160 deg off. The views
  // overlap almost everywhere, so ICP from there finds local minima with fair overlap scores;
  // their point-to-plane RMSE is ~4x that of the correct edges. Such edges must not tie the
  // scans (they were placed wrongly with them: RR 47%); untied, the scans are re-placed.
  const std::string dir = std::string(PCL_FUSER_SHARED_DATA) + "/stanford_bunny";
  if (!std::filesystem::exists(dir + "/poses.txt")) GTEST_SKIP() << "no data at " << dir;
  const ScanSequence seq = load_scan_folder(dir);
  const PoseList gt = load_ground_truth(dir, seq.names);
  const PoseList layout = poses_for_scans(
      read_poses(std::string(PCL_FUSER_SOURCE_DIR) + "/tests/data/stanford_bunny_wrong_layout.txt"), seq.names);
  const AlignResult r = classical::refine_layout(seq.clouds, layout, {});
  std::vector<int> all(seq.size());
  for (int i = 0; i < static_cast<int>(seq.size()); ++i) all[i] = i;
  // The re-placed scans 3, 4 and 9 end 1-2 deg off (the wrong edges had left them 120-160 deg off).
  expect_close_to_gt(r.poses, gt, all, 2.5, 0.003);
}

TEST(LayoutRefinement, ScansOutsideTheTrainingRangeGoStraightToClassicalSparse) {
  // The 25 cm turntable bunny is far below FUSER's training range (0.5-30 m): its layout is off
  // by ~130 deg, so fuser+icp must not spend ICP pairs on it but register like classical-sparse.
  const std::string dir = std::string(PCL_FUSER_SHARED_DATA) + "/stanford_bunny";
  if (!std::filesystem::exists(dir + "/poses.txt")) GTEST_SKIP() << "no data at " << dir;
  const ScanSequence seq = load_scan_folder(dir);
  AlignOptions o;
  o.method = "fuser+icp";
  o.model = std::string(PCL_FUSER_SOURCE_DIR) + "/models/fuser_small_prior.safetensors";
  o.threads = 2;
  const AlignResult hybrid = align_scans(seq.clouds, o);
  o.method = "classical-sparse";
  const AlignResult sparse = align_scans(seq.clouds, o);
  bool warned = false;
  for (const auto& w : hybrid.warnings) warned |= w.find("registered with classical-sparse instead") != std::string::npos;
  EXPECT_TRUE(warned);
  EXPECT_EQ(hybrid.num_pair_registrations, sparse.num_pair_registrations);
  ASSERT_EQ(hybrid.poses.size(), sparse.poses.size());
  for (std::size_t i = 0; i < hybrid.poses.size(); ++i) EXPECT_TRUE(hybrid.poses[i].isApprox(sparse.poses[i], 1e-12)) << i;
  std::vector<int> all(seq.size());
  for (int i = 0; i < static_cast<int>(seq.size()); ++i) all[i] = i;
  expect_close_to_gt(hybrid.poses, load_ground_truth(dir, seq.names), all, 2.0, 0.003);
}

// A pair that sees one plane observes no sliding along it: ICP from a shifted start must not
// move along the plane (it used to drift there on any stray correspondence), only across it.
TEST(PointToPlaneIcp, KeepsUnobservedDirectionsAtTheInitialPose) {
  // Two independent samplings of the same noisy plane patch: nothing ties them along the plane.
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  Cloud a, b;
  for (int k = 0; k < 4000; ++k) a.emplace_back(u(rng), u(rng), 0.002f * u(rng));
  for (int k = 0; k < 4000; ++k) b.emplace_back(u(rng), u(rng), 0.002f * u(rng));
  classical::PreprocessOptions pre;
  pre.voxel = 0.04;
  pre.compute_features = false;
  const auto f = classical::preprocess_scans({a, b}, pre);
  Pose init = Pose::Identity();
  init.block<3, 1>(0, 3) = Eigen::Vector3d(0.10, -0.05, 0.06);  // slide in x, y; lift in z
  classical::IcpOptions io;
  io.stages = {{0.2, 1}, {0.06, 1}};
  io.iterations_per_stage = 30;
  const classical::IcpResult r = classical::icp_point_to_plane(f[0], f[1], init, io);
  ASSERT_TRUE(r.valid);
  EXPECT_NEAR(r.T(0, 3), 0.10, 1e-3);
  EXPECT_NEAR(r.T(1, 3), -0.05, 1e-3);
  EXPECT_NEAR(r.T(2, 3), 0.0, 3e-3);
}

namespace {

double mean_translation_error(const PoseList& pred, const PoseList& gt) {
  const PoseList g = se3::gauge_fix(gt, 0), p = se3::gauge_fix(pred, 0);
  double sum = 0;
  for (std::size_t i = 0; i < g.size(); ++i) sum += se3::translation_error(p[i].block<3, 1>(0, 3), g[i].block<3, 1>(0, 3));
  return sum / static_cast<double>(g.size());
}

}  // namespace

TEST(ReselectAndRefine, TightensClassicalSparseOnRealRgbdFrames) {
  // classical-sparse's edges come from RANSAC on descriptor-picked pairs; ICP again on the pairs
  // that overlap most at its poses takes clip10's median TE from 1.25 to 0.83 cm (bench).
  const std::string dir = std::string(PCL_FUSER_SHARED_DATA) + "/3dmatch_toolbox_rgbd_clip10";
  if (!std::filesystem::exists(dir + "/poses.txt")) GTEST_SKIP() << "no data at " << dir;
  const ScanSequence seq = load_scan_folder(dir);
  const PoseList gt = load_ground_truth(dir, seq.names);
  classical::ClassicalOptions co;
  co.graph = "sparse";
  co.threads = 2;
  const AlignResult first = classical::register_classical(seq.clouds, co);
  classical::LayoutRefineOptions lo;
  lo.threads = 2;
  lo.overlap_voxel = 4.0 * classical::auto_voxel(seq.clouds);
  const AlignResult second = classical::reselect_and_refine(seq.clouds, first, lo);
  const double e1 = mean_translation_error(first.poses, gt), e2 = mean_translation_error(second.poses, gt);
  std::printf("[reselect] clip10 mean TE %.2f -> %.2f cm, pairs %zu -> %zu\n", 100 * e1, 100 * e2,
              first.num_pair_registrations, second.num_pair_registrations);
  EXPECT_LT(e2, 0.85 * e1);
  EXPECT_GT(second.num_pair_registrations, first.num_pair_registrations);

  // The method classical-sparse runs that round.
  AlignOptions ao;
  ao.method = "classical-sparse";
  ao.threads = 2;
  const AlignResult via_api = align_scans(seq.clouds, ao);
  EXPECT_EQ(via_api.num_pair_registrations, second.num_pair_registrations);
  EXPECT_LT(mean_translation_error(via_api.poses, gt), 0.85 * e1);

  // Nothing to start from: an invalid pose returns the input unchanged.
  AlignResult broken = first;
  broken.poses[3] = invalid_pose();
  const AlignResult same = classical::reselect_and_refine(seq.clouds, broken, lo);
  EXPECT_EQ(same.num_pair_registrations, broken.num_pair_registrations);
  EXPECT_FALSE(is_valid_pose(same.poses[3]));
}

// ---- method icp: refine poses the user already has (odometry, GPS/INS, an earlier run) ----

/// Odometry-like initial poses: the true frame-to-frame motions, each with a random error
/// (rotation sigma_deg, translation sigma_m per axis), chained, so the error grows along the
/// sequence; expressed in a map frame far from the scans (UTM-like).
PoseList drifted_odometry(const PoseList& gt, double sigma_deg, double sigma_m, unsigned seed, const Pose& map) {
  std::mt19937 rng(seed);
  std::normal_distribution<double> n(0.0, 1.0);
  PoseList out{map * gt[0]};
  for (std::size_t i = 1; i < gt.size(); ++i) {
    Vector6d xi;
    xi << n(rng), n(rng), n(rng), n(rng), n(rng), n(rng);
    xi.head<3>() *= sigma_deg * M_PI / 180.0;
    xi.tail<3>() *= sigma_m;
    out.push_back(out.back() * se3::inverse(gt[i - 1]) * gt[i] * se3::exp(xi));
  }
  return out;
}

TEST(MethodIcp, RefinesDriftedOdometryOnRealRgbdFrames) {
  const std::string dir = std::string(PCL_FUSER_SHARED_DATA) + "/3dmatch_toolbox_rgbd_clip10";
  if (!std::filesystem::exists(dir + "/poses.txt")) GTEST_SKIP() << "no data at " << dir;
  const ScanSequence seq = load_scan_folder(dir);
  const PoseList gt = load_ground_truth(dir, seq.names);
  const Pose map = se3::make_pose(Eigen::AngleAxisd(1.0, Eigen::Vector3d::UnitZ()).toRotationMatrix(),
                                  Eigen::Vector3d(31000.0, -27000.0, 420.0));
  AlignOptions o;
  o.method = "icp";
  o.threads = 2;
  o.reference = 3;
  o.initial_poses = drifted_odometry(gt, 2.0, 0.04, 5, map);
  std::vector<int> all(seq.size());
  for (int i = 0; i < static_cast<int>(seq.size()); ++i) all[i] = i;
  // The start is several degrees off by the end of the clip ...
  const PoseList start = se3::gauge_fix(o.initial_poses, 0);
  const PoseList truth = se3::gauge_fix(gt, 0);
  EXPECT_GT(se3::rotation_error_deg(start.back().block<3, 3>(0, 0), truth.back().block<3, 3>(0, 0)), 3.0);
  // ... the refined poses are within what ICP reaches on these frames, in the reference's gauge.
  const AlignResult r = align_scans(seq.clouds, o);
  ASSERT_TRUE(r.converged());
  EXPECT_TRUE(r.poses[3].isIdentity(1e-12));
  expect_close_to_gt(r.poses, gt, all, 1.0, 0.03);
  EXPECT_GT(r.num_pair_registrations, 0u);
  // Deterministic.
  const AlignResult again = align_scans(seq.clouds, o);
  for (std::size_t i = 0; i < seq.size(); ++i) EXPECT_TRUE(again.poses[i].isApprox(r.poses[i], 0.0)) << i;
}

TEST(MethodIcp, ScansWithoutAnInitialPoseArePlacedByRansac) {
  // Odometry with gaps (dropped messages, a GPS outage): unknown poses are all NaN.
  const std::string dir = std::string(PCL_FUSER_SHARED_DATA) + "/3dmatch_toolbox_rgbd_clip10";
  if (!std::filesystem::exists(dir + "/poses.txt")) GTEST_SKIP() << "no data at " << dir;
  const ScanSequence seq = load_scan_folder(dir);
  const PoseList gt = load_ground_truth(dir, seq.names);
  AlignOptions o;
  o.method = "icp";
  o.threads = 2;
  o.initial_poses = drifted_odometry(gt, 2.0, 0.04, 5, Pose::Identity());
  o.initial_poses[4] = invalid_pose();
  o.initial_poses[9] = invalid_pose();
  const AlignResult r = align_scans(seq.clouds, o);
  ASSERT_TRUE(r.converged());
  std::vector<int> all(seq.size());
  for (int i = 0; i < static_cast<int>(seq.size()); ++i) all[i] = i;
  expect_close_to_gt(r.poses, gt, all, 1.0, 0.03);
  bool said = false;
  for (const auto& w : r.warnings) said |= w.find("scan(s) 4 9 were misplaced by the initial poses or had no pose") == 0;
  EXPECT_TRUE(said) << "no warning names the placed scans";
}

TEST(MethodIcp, FarAwayScansTakeTheirInitialPosesAlong) {
  // Scans given in a far frame are centred internally; the initial poses must be moved with them.
  const std::string dir = std::string(PCL_FUSER_SHARED_DATA) + "/3dmatch_toolbox_rgbd_clip10";
  if (!std::filesystem::exists(dir + "/poses.txt")) GTEST_SKIP() << "no data at " << dir;
  const ScanSequence seq = load_scan_folder(dir);
  const PoseList gt = load_ground_truth(dir, seq.names);
  const Pose shift = se3::make_pose(Eigen::Matrix3d::Identity(), Eigen::Vector3d(5000.0, 0.0, -3000.0));
  const PoseList near_start = drifted_odometry(gt, 2.0, 0.04, 5, Pose::Identity());
  std::vector<Cloud> far;
  PoseList far_gt;
  AlignOptions o;
  o.method = "icp";
  o.threads = 2;
  for (std::size_t i = 0; i < seq.size(); ++i) {
    Cloud c;
    for (const auto& p : seq.clouds[i]) c.push_back((shift.cast<float>() * p.homogeneous()).head<3>());
    far.push_back(std::move(c));
    far_gt.push_back(gt[i] * se3::inverse(shift));  // scan points p + s -> world
    o.initial_poses.push_back(near_start[i] * se3::inverse(shift));
  }
  const AlignResult r = align_scans(far, o);
  ASSERT_TRUE(r.converged());
  // No warning at all: not about the frame (icp does not depend on it), and no scan misplaced by
  // the layout (a layout left in the uncentred frame would be kilometres off and hand over to
  // classical-sparse, which would hide the mistake in the poses).
  for (const auto& w : r.warnings) ADD_FAILURE() << w;
  // Compared on the points (a rotation difference is metres of translation 5 km out).
  const PoseList p = se3::gauge_fix(r.poses, 0), g = se3::gauge_fix(far_gt, 0);
  for (std::size_t i = 1; i < seq.size(); ++i) {
    double worst = 0.0;
    for (std::size_t k = 0; k < far[i].size(); k += 101) {
      const Eigen::Vector3d q = far[i][k].cast<double>();
      worst = std::max(worst, ((p[i] * q.homogeneous()).head<3>() - (g[i] * q.homogeneous()).head<3>()).norm());
    }
    EXPECT_LT(worst, 0.06) << "scan " << i;
  }
}

TEST(MethodIcp, InitialPosesAreCheckedAndNamed) {
  const Sample& s = sample();
  AlignOptions o;
  o.method = "icp";
  o.threads = 2;
  auto message = [&](const AlignOptions& opt) {
    try {
      align_scans(s.seq.clouds, opt);
    } catch (const InvalidInput& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(message(o).find("method icp refines initial poses"), std::string::npos) << message(o);
  o.initial_poses = PoseList(s.seq.size() - 1, Pose::Identity());
  EXPECT_NE(message(o).find("initial poses: got 7 for 8 scans"), std::string::npos) << message(o);
  o.initial_poses = s.gt;
  o.initial_poses[2](0, 0) = 2.0;
  EXPECT_NE(message(o).find("initial pose 2 is not a rigid transform"), std::string::npos) << message(o);
  o.initial_poses[2] = s.gt[2];
  o.initial_poses[2](1, 3) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_NE(message(o).find("initial pose 2 has non-finite values"), std::string::npos) << message(o);
  o.initial_poses[2] = s.gt[2];
  o.initial_poses[0] = invalid_pose();  // unknown poses are fine, but not the reference's
  EXPECT_NE(message(o).find("initial pose 0 is unknown (all NaN), but it is the reference scan"), std::string::npos)
      << message(o);
  AlignOptions other;
  other.method = "classical-sparse";
  other.initial_poses = s.gt;
  EXPECT_THROW(MultiviewRegistration{other}, InvalidInput);
  // From the truth itself icp stays there.
  o.initial_poses = s.gt;
  const AlignResult r = align_scans(s.seq.clouds, o);
  std::vector<int> all(s.seq.size());
  for (int i = 0; i < static_cast<int>(s.seq.size()); ++i) all[i] = i;
  expect_close_to_gt(r.poses, s.gt, all, 1.0, 0.03);
}
