// Concurrency, determinism and invariances of the user-facing front ends:
//  - two FuserRegistration objects aligning in parallel threads = one after the other;
//  - same input and settings -> bit-identical poses across runs and thread counts, for fuser
//    (tiny random weights), classical-sparse and fuser+icp;
//  - permuting the scans permutes the poses (classical on a real set);
//  - moving the whole world (every GT pose left-multiplied) leaves the relative-pose errors of a
//    real classical result unchanged.
// (One engine::Fuser shared by threads and the engine's own permutation/thread-count checks are
// in test_engine_fuser.cpp; the metric's gauge invariance on random poses in test_metrics.cpp.)
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <numeric>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include <pcl/point_types.h>

#include "engine_test_util.hpp"
#include "pcl_fuser/core/metrics.hpp"
#include "pcl_fuser/core/ply_io.hpp"
#include "pcl_fuser/core/pose_io.hpp"
#include "pcl_fuser/core/se3.hpp"
#include "pcl_fuser/engine/random_weights.hpp"
#include "pcl_fuser/engine/weights.hpp"
#include "pcl_fuser/multiview_registration.hpp"
#include "pcl_fuser/pcl/fuser_registration.hpp"

namespace fs = std::filesystem;
using namespace pcl_fuser;

namespace {

using CloudXYZ = pcl::PointCloud<pcl::PointXYZ>;
using Reg = FuserRegistration<pcl::PointXYZ>;

// A random tiny model in a file that is removed at exit (an atexit handler reading the path
// would run after the static string's destructor and leave the file behind).
struct TempModelFile {
  std::string path = (fs::temp_directory_path() /
                      ("pcl_fuser_determinism_" + std::to_string(::getpid()) + ".safetensors"))
                         .string();
  TempModelFile() { engine::write_model_file(engine::random_model(engine::ModelConfig::tiny(), 5), path); }
  ~TempModelFile() { std::remove(path.c_str()); }
};

const std::string& tiny_model() {
  static const TempModelFile file;
  return file.path;
}

// Three overlapping synthetic scans: one room seen from three poses.
const std::vector<Cloud>& scans() {
  static const std::vector<Cloud> s = [] {
    const Cloud base = engine_test::synthetic_scan(21, 6000, 2.5f);
    std::vector<Cloud> out;
    for (int k = 0; k < 3; ++k) {
      const Pose T = se3::make_pose(Eigen::AngleAxisd(0.25 * k, Eigen::Vector3d::UnitZ()).toRotationMatrix(),
                                    Eigen::Vector3d(0.15 * k, -0.1 * k, 0.02 * k));
      std::mt19937 rng(100 + k);
      Cloud c;
      for (const auto& p : base)
        if (rng() % 4 != 0) c.push_back((T.block<3, 3>(0, 0) * p.cast<double>() + T.block<3, 1>(0, 3)).cast<float>());
      out.push_back(c);
    }
    return out;
  }();
  return s;
}

AlignOptions options_for(const std::string& method, int threads) {
  AlignOptions o;
  o.method = method;
  o.threads = threads;
  o.voxel = 0.05;
  o.seed = 3;
  if (method.rfind("fuser", 0) == 0) o.model = tiny_model();
  return o;
}

CloudXYZ::Ptr to_pcl(const Cloud& c) {
  CloudXYZ::Ptr out(new CloudXYZ);
  for (const auto& p : c) out->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
  return out;
}

Reg::Matrix4List run_pcl(const std::string& method) {
  Reg reg;
  reg.setMethod(method);
  reg.setModelPath(tiny_model());
  reg.setNumberOfThreads(1);
  reg.setVoxelLeafSize(0.05);
  std::vector<CloudXYZ::ConstPtr> clouds;
  for (const auto& c : scans()) clouds.push_back(to_pcl(c));
  reg.setInputClouds(clouds);
  Reg::Matrix4List poses;
  EXPECT_TRUE(reg.align(poses)) << method;
  return poses;
}

double max_abs_diff(const PoseList& a, const PoseList& b) {
  double d = 0;
  for (std::size_t i = 0; i < a.size(); ++i) d = std::max(d, (a[i] - b[i]).cwiseAbs().maxCoeff());
  return d;
}

}  // namespace

TEST(Determinism, TwoFuserRegistrationsInParallelMatchSequential) {
  for (const std::string method : {"fuser", "classical-sparse"}) {
    SCOPED_TRACE(method);
    const auto a_seq = run_pcl(method);
    const auto b_seq = run_pcl(method);
    Reg::Matrix4List a_par, b_par;
    std::thread ta([&] { a_par = run_pcl(method); });
    std::thread tb([&] { b_par = run_pcl(method); });
    ta.join();
    tb.join();
    ASSERT_EQ(a_seq.size(), 3u);
    ASSERT_EQ(a_par.size(), 3u);
    ASSERT_EQ(b_par.size(), 3u);
    for (std::size_t i = 0; i < 3; ++i) {
      EXPECT_EQ(a_seq[i], b_seq[i]) << i;
      EXPECT_EQ(a_par[i], a_seq[i]) << i;
      EXPECT_EQ(b_par[i], a_seq[i]) << i;
    }
  }
}

TEST(Determinism, BitIdenticalAcrossRunsAndThreadCounts) {
  for (const std::string method : {"fuser", "classical-sparse", "fuser+icp"}) {
    SCOPED_TRACE(method);
    const AlignResult ref = align_scans(scans(), options_for(method, 1));
    ASSERT_EQ(ref.poses.size(), 3u);
    for (int threads : {1, 3}) {
      MultiviewRegistration reg(options_for(method, threads));
      for (int run = 0; run < (threads == 1 ? 1 : 2); ++run) {
        const AlignResult r = reg.align(scans());
        ASSERT_EQ(r.poses.size(), 3u);
        for (std::size_t i = 0; i < 3; ++i)
          EXPECT_EQ(r.poses[i], ref.poses[i]) << "threads " << threads << " run " << run << " scan " << i
                                              << " diff " << (r.poses[i] - ref.poses[i]).cwiseAbs().maxCoeff();
        EXPECT_EQ(r.registered, ref.registered);
        EXPECT_EQ(r.edges.size(), ref.edges.size());
      }
    }
  }
}

TEST(Determinism, PermutingScansPermutesPoses) {
  // Synthetic set, FUSER (permutation-equivariant network) and classical-sparse; the gauge
  // follows the reference scan.
  const std::vector<int> perm = {2, 0, 1};  // new position k holds old scan perm[k]
  std::vector<Cloud> permuted;
  for (int k : perm) permuted.push_back(scans()[k]);
  for (const std::string method : {"fuser", "classical-sparse"}) {
    SCOPED_TRACE(method);
    const AlignResult r = align_scans(scans(), options_for(method, 2));
    AlignOptions o = options_for(method, 2);
    o.reference = 1;  // old scan 0
    const AlignResult p = align_scans(permuted, o);
    ASSERT_EQ(p.poses.size(), 3u);
    for (std::size_t k = 0; k < 3; ++k) {
      const Pose& a = r.poses[perm[k]];
      const Pose& b = p.poses[k];
      ASSERT_TRUE(a.allFinite() && b.allFinite()) << k;
      // Not bit-identical: floating-point sums run in another order (attention over the scans,
      // RANSAC pairs visited in another order). Bounded instead.
      EXPECT_LT(se3::rotation_error_deg(a.block<3, 3>(0, 0), b.block<3, 3>(0, 0)), 0.5) << k;
      EXPECT_LT((a.block<3, 1>(0, 3) - b.block<3, 1>(0, 3)).norm(), 0.01) << k;
    }
  }
}

TEST(Determinism, RealSetPermutationAndWorldMotion) {
  const std::string dir = std::string(PCL_FUSER_SHARED_DATA) + "/3dmatch_toolbox_rgbd_clip10";
  if (!fs::exists(dir + "/poses.txt")) GTEST_SKIP() << "no data at " << dir;
  const std::vector<int> ids = {0, 3, 6, 9};
  const PoseFileData gt_file = read_poses(dir + "/poses.txt");
  std::vector<Cloud> clouds;
  PoseList gt;
  for (int k : ids) {
    char name[32];
    std::snprintf(name, sizeof(name), "/scan_%03d.ply", k);
    clouds.push_back(read_ply(dir + name));
    gt.push_back(gt_file.poses.at(k));
  }
  AlignOptions o;
  o.method = "classical-sparse";
  o.voxel = 0.05;
  o.threads = 2;
  const AlignResult r = align_scans(clouds, o);
  ASSERT_TRUE(r.converged());

  // Permuted input: the same relative poses up to RANSAC's order dependence.
  const std::vector<int> perm = {3, 1, 0, 2};
  std::vector<Cloud> permuted;
  for (int k : perm) permuted.push_back(clouds[k]);
  o.reference = 2;  // old scan 0
  const AlignResult p = align_scans(permuted, o);
  ASSERT_TRUE(p.converged());
  for (std::size_t k = 0; k < perm.size(); ++k) {
    EXPECT_LT(se3::rotation_error_deg(r.poses[perm[k]].block<3, 3>(0, 0), p.poses[k].block<3, 3>(0, 0)), 1.0) << k;
    EXPECT_LT((r.poses[perm[k]].block<3, 1>(0, 3) - p.poses[k].block<3, 1>(0, 3)).norm(), 0.03) << k;
  }

  // Moving the whole world: W * T_i for every GT pose leaves every relative-pose error unchanged.
  const MetricsReport base = evaluate_poses(r.poses, gt);
  std::mt19937 rng(9);
  std::normal_distribution<double> g(0.0, 1.0);
  for (int rep = 0; rep < 3; ++rep) {
    Vector6d xi;
    for (int k = 0; k < 6; ++k) xi[k] = (k < 3 ? 2.0 : 50.0) * g(rng);
    const Pose W = se3::exp(xi);
    PoseList moved = gt;
    for (auto& T : moved) T = W * T;
    const MetricsReport m = evaluate_poses(r.poses, moved);
    ASSERT_EQ(m.pairs.size(), base.pairs.size());
    for (std::size_t k = 0; k < m.pairs.size(); ++k) {
      EXPECT_NEAR(m.pairs[k].rotation_error_deg, base.pairs[k].rotation_error_deg, 1e-6);
      EXPECT_NEAR(m.pairs[k].translation_error_m, base.pairs[k].translation_error_m, 1e-6);
    }
    EXPECT_EQ(m.all.rr, base.all.rr);
  }
  EXPECT_GT(base.all.rr, 50.0);  // the classical result is a real registration, not garbage
}
