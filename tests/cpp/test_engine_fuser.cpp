// The whole network on random tiny weights: permutation equivariance, thread-count
// determinism, thread safety, voxel entry point, trace names, input errors.
#include <gtest/gtest.h>

#include <set>
#include <thread>

#include "engine_test_util.hpp"
#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/core/se3.hpp"
#include "pcl_fuser/engine/fuser.hpp"
#include "pcl_fuser/engine/random_weights.hpp"
#include "pcl_fuser/engine/weights.hpp"

using namespace pcl_fuser;
using namespace pcl_fuser::engine;

namespace {

std::vector<Cloud> make_scans(int n) {
  std::vector<Cloud> scans;
  for (int i = 0; i < n; ++i) {
    Cloud c = engine_test::synthetic_scan(100 + i, 2500 + 300 * i);
    const Eigen::Vector3f shift(0.2f * i, -0.1f * i, 0.05f * i);
    for (auto& p : c) p += shift;
    scans.push_back(std::move(c));
  }
  return scans;
}

const Network& tiny_net() {
  static const Network net = build_network(random_model(ModelConfig::tiny(), 42));
  return net;
}

bool bit_equal(const PoseList& a, const PoseList& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i)
    if (std::memcmp(a[i].data(), b[i].data(), sizeof(double) * 16) != 0) return false;
  return true;
}

}  // namespace

TEST(EngineFuser, PredictGivesRotationsAndCounts) {
  const Fuser f(tiny_net(), 2);
  const auto scans = make_scans(3);
  const FuserOutput out = f.predict(scans);
  ASSERT_EQ(out.poses.size(), 3u);
  ASSERT_EQ(out.world_poses.size(), 3u);
  for (int i = 0; i < 3; ++i) {
    EXPECT_TRUE(se3::is_rotation(out.poses[i].topLeftCorner<3, 3>(), 1e-9));
    EXPECT_TRUE(is_valid_pose(out.world_poses[i]));
    EXPECT_TRUE(se3::is_rotation(out.world_poses[i].topLeftCorner<3, 3>(), 1e-9));
    EXPECT_GT(out.num_voxels[i], 100);
    EXPECT_GT(out.num_superpoints[i], 5);
    EXPECT_LT(out.num_superpoints[i], out.num_voxels[i]);
  }
  // different scans give different poses (the network is not constant)
  EXPECT_GT((out.poses[0] - out.poses[1]).norm(), 1e-6);
  EXPECT_GT(out.stats.encoder_flops, 0.0);
  EXPECT_GT(out.stats.aggregator_flops, 0.0);
  EXPECT_GT(out.stats.head_flops, 0.0);
}

TEST(EngineFuser, PermutingScansPermutesPoses) {
  const Fuser f(tiny_net(), 2);
  const auto scans = make_scans(4);
  const std::vector<int> perm{2, 0, 3, 1};
  std::vector<Cloud> permuted;
  for (int p : perm) permuted.push_back(scans[p]);
  const FuserOutput a = f.predict(scans), b = f.predict(permuted);
  for (int j = 0; j < 4; ++j) {
    EXPECT_LT((b.poses[j] - a.poses[perm[j]]).cwiseAbs().maxCoeff(), 1e-5) << j;
    EXPECT_LT((b.world_poses[j] - a.world_poses[perm[j]]).cwiseAbs().maxCoeff(), 1e-4) << j;
  }
  // relative poses do not depend on the scan order
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) {
      const Pose ra = se3::inverse(a.poses[perm[i]]) * a.poses[perm[j]];
      const Pose rb = se3::inverse(b.poses[i]) * b.poses[j];
      EXPECT_LT((ra - rb).cwiseAbs().maxCoeff(), 1e-5);
    }
  // the cross-scan blocks really mix scans: dropping a scan changes the others' poses
  const FuserOutput c = f.predict({scans[0], scans[1], scans[2]});
  EXPECT_GT((c.poses[0] - a.poses[0]).cwiseAbs().maxCoeff(), 1e-7);
}

TEST(EngineFuser, ThreadCountGivesBitIdenticalPoses) {
  const auto scans = make_scans(3);
  const FuserOutput one = Fuser(tiny_net(), 1).predict(scans);
  for (int t : {2, 3, 5}) {
    const FuserOutput many = Fuser(tiny_net(), t).predict(scans);
    EXPECT_TRUE(bit_equal(one.poses, many.poses)) << t;
    EXPECT_TRUE(bit_equal(one.world_poses, many.world_poses)) << t;
  }
  // one scan with several threads parallelises inside the convs instead of over scans
  const std::vector<Cloud> single{engine_test::synthetic_scan(7, 20000, 3.0f)};
  EXPECT_TRUE(bit_equal(Fuser(tiny_net(), 1).predict(single).poses,
                        Fuser(tiny_net(), 3).predict(single).poses));
}

TEST(EngineFuser, ConcurrentPredictOnOneModel) {
  const Fuser f(tiny_net(), 2);
  const auto scans = make_scans(3);
  const FuserOutput ref = f.predict(scans);
  std::vector<FuserOutput> outs(3);
  std::vector<std::thread> workers;
  for (int k = 0; k < 3; ++k) workers.emplace_back([&, k] { outs[k] = f.predict(scans); });
  for (auto& w : workers) w.join();
  for (const auto& o : outs) EXPECT_TRUE(bit_equal(o.poses, ref.poses));
}

TEST(EngineFuser, VoxelEntryPointMatchesCloudEntryPoint) {
  const Fuser f(tiny_net(), 2);
  const auto scans = make_scans(2);
  std::vector<VoxelSet> voxels;
  for (const auto& s : scans) {
    VoxelSet v = voxelize(s, f.config().voxel).voxels;
    std::reverse(v.coords.begin(), v.coords.end());  // any order is accepted
    std::reverse(v.means.begin(), v.means.end());
    voxels.push_back(std::move(v));
  }
  EXPECT_TRUE(bit_equal(f.predict(scans).poses, f.predict_voxels(voxels).poses));
  voxels[1].coords.push_back(voxels[1].coords[0]);
  voxels[1].means.push_back(voxels[1].means[0]);
  try {
    f.predict_voxels(voxels);
    FAIL();
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("scan 1"), std::string::npos) << e.what();
  }
}

TEST(EngineFuser, InputErrors) {
  const Fuser f(tiny_net(), 2);
  EXPECT_THROW(f.predict({}), InvalidInput);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  auto scans = make_scans(3);
  scans[2] = Cloud(10, Eigen::Vector3f(nan, 0.0f, 0.0f));
  try {
    f.predict(scans);
    FAIL();
  } catch (const InvalidInput& e) {
    EXPECT_NE(std::string(e.what()).find("scan 2 has no finite points"), std::string::npos) << e.what();
  }
  scans[2].clear();
  EXPECT_THROW(f.predict(scans), InvalidInput);
  // non-finite points are dropped, not fatal
  scans = make_scans(2);
  const PoseList ref = f.predict(scans).poses;
  scans[0].push_back({nan, 1.0f, 1.0f});
  const FuserOutput o = f.predict(scans);
  EXPECT_EQ(o.dropped_points[0], 1u);
  EXPECT_TRUE(bit_equal(o.poses, ref));
}

TEST(EngineFuser, TraceHasTheSpecNames) {
  const Fuser f(tiny_net(), 2);
  const auto scans = make_scans(2);
  Trace trace;
  const FuserOutput out = f.predict(scans, &trace);
  const ModelConfig& c = f.config();
  std::set<std::string> names;
  for (const auto& e : trace.entries()) names.insert(e.name);
  std::set<std::string> expect{"poses", "world_poses"};
  for (int i = 0; i < 2; ++i) {
    const std::string p = "scan" + std::to_string(i) + ".";
    for (const char* n : {"voxel_coords", "voxel_feats", "encoder.stem", "superpoint_coords",
                          "superpoint_pos", "tokens", "pe", "pose_feature", "world"})
      expect.insert(p + n);
    for (int l = 0; l < c.levels(); ++l) expect.insert(p + "encoder.level" + std::to_string(l));
    for (int k = 0; k < c.blocks; ++k) expect.insert(p + "decoder" + std::to_string(k));
  }
  EXPECT_EQ(names, expect);
  const auto V = out.num_voxels[1], P = out.num_superpoints[1], R = c.registers;
  using S = std::vector<std::int64_t>;
  EXPECT_TRUE(trace.find("scan1.voxel_coords")->is_int);
  EXPECT_EQ(trace.find("scan1.voxel_coords")->shape, (S{V, 3}));
  EXPECT_EQ(trace.find("scan1.voxel_feats")->shape, (S{V, 4}));
  EXPECT_EQ(trace.find("scan1.encoder.stem")->shape, (S{V, c.enc_channels[0]}));
  EXPECT_EQ(trace.find("scan1.encoder.level2")->shape, (S{P, c.enc_channels[3]}));
  EXPECT_TRUE(trace.find("scan1.superpoint_coords")->is_int);
  EXPECT_EQ(trace.find("scan1.superpoint_pos")->shape, (S{P, 3}));
  EXPECT_EQ(trace.find("scan1.tokens")->shape, (S{R + P, c.dim}));
  EXPECT_EQ(trace.find("scan1.decoder1")->shape, (S{R + P, c.dim}));
  EXPECT_EQ(trace.find("scan1.pose_feature")->shape, (S{c.dim}));
  EXPECT_EQ(trace.find("scan1.world")->shape, (S{P, 4}));
  EXPECT_EQ(trace.find("poses")->shape, (S{2, 4, 4}));
  EXPECT_FLOAT_EQ(trace.find("poses")->values[16 + 3], float(out.poses[1](0, 3)));
  // voxel feature [1, x, y, z]; superpoint coords are multiples of S; registers come first
  EXPECT_EQ(trace.find("scan0.voxel_feats")->values[0], 1.0f);
  for (std::int32_t v : trace.find("scan0.superpoint_coords")->ints) EXPECT_EQ(v % c.final_stride(), 0);
  const auto& tok = trace.find("scan1.tokens")->values;
  const auto& reg = f.network().tokens.registers;
  for (int k = 0; k < c.dim; ++k) EXPECT_EQ(tok[k], reg(0, k));
  const std::string path = ::testing::TempDir() + "engine_trace.safetensors";
  trace.save(path);
  std::remove(path.c_str());
}

TEST(EngineFuser, LoadsFromFileWithRoleCheck) {
  const std::string path = ::testing::TempDir() + "engine_fuser_model.safetensors";
  write_model_file(random_model(ModelConfig::tiny(), 42, "surrogate"), path);
  const Fuser f(path, 1, "surrogate");
  EXPECT_EQ(f.role(), "surrogate");
  EXPECT_EQ(f.config(), ModelConfig::tiny());
  EXPECT_TRUE(bit_equal(f.predict(make_scans(2)).poses,
                        Fuser(tiny_net(), 1).predict(make_scans(2)).poses));
  EXPECT_THROW(Fuser(path, 1, "prior"), InvalidInput);
  std::remove(path.c_str());
}
