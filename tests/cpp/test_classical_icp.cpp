// Point-to-plane ICP and the normals it runs on, on scenes whose scale breaks naive choices:
// scenes far from the sensor origin (a LiDAR's 100 m ranges), corridors, line-like neighbourhoods.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "classical_test_util.hpp"
#include "pcl_fuser/classical/pairwise.hpp"
#include "pcl_fuser/classical/preprocess.hpp"
#include "pcl_fuser/core/se3.hpp"

using namespace pcl_fuser;
using namespace pcl_fuser::classical;

namespace {

constexpr double kVoxel = 0.05;

Cloud transformed(const Cloud& c, const Pose& T) {
  Cloud out;
  out.reserve(c.size());
  for (const auto& p : c) out.push_back((T.topLeftCorner<3, 3>() * p.cast<double>() + T.topRightCorner<3, 1>()).cast<float>());
  return out;
}

ScanFeatures prepared(const Cloud& c) {
  PreprocessOptions o;
  o.voxel = kVoxel;
  o.compute_features = false;
  o.threads = 2;
  return preprocess_scan(c, 0, o);
}

IcpOptions icp_options() {
  IcpOptions o;
  o.stages = {{3 * kVoxel, 1}, {1.5 * kVoxel, 1}};
  o.iterations_per_stage = 30;
  return o;
}

std::pair<double, double> pose_error(const Pose& T, const Pose& G) {
  return {se3::rotation_error_deg(T.topLeftCorner<3, 3>(), G.topLeftCorner<3, 3>()),
          (T.topRightCorner<3, 1>() - G.topRightCorner<3, 1>()).norm()};
}

}  // namespace

// The same room and the same misalignment, once next to the sensor origin and once 80 m away
// (a building down a LiDAR's street): ICP must correct the translation in both. Rotation
// eigenvalues about the origin grow with the squared range, so a degeneracy test that compares
// them with the translation ones directly froze all three translations at 80 m.
TEST(PointToPlaneIcp, CorrectsTranslationFarFromTheSensorOrigin) {
  const Cloud target_room = classical_test::make_room(1);
  const Cloud source_room = classical_test::make_room(2);  // the same room, other samples
  const Pose G = se3::make_pose(Eigen::AngleAxisd(1.0 * M_PI / 180.0, Eigen::Vector3d(0.3, 0.5, 0.8).normalized()).toRotationMatrix(),
                                Eigen::Vector3d(0.12, -0.08, 0.05));
  for (const double range : {0.0, 80.0}) {
    SCOPED_TRACE("scene at " + std::to_string(range) + " m");
    const Pose away = se3::make_pose(Eigen::Matrix3d::Identity(), Eigen::Vector3d(range, 0.3 * range, 0.1 * range));
    // target = away * room; source = G^-1 * away * room, so T_target_source = G.
    const Pose G_scene = away * G * se3::inverse(away);
    const ScanFeatures target = prepared(transformed(target_room, away));
    const ScanFeatures source = prepared(transformed(source_room, se3::inverse(G_scene) * away));
    const IcpResult r = icp_point_to_plane(target, source, Pose::Identity(), icp_options());
    ASSERT_TRUE(r.valid);
    const auto [re, te] = pose_error(r.T, G_scene);
    EXPECT_LT(re, 0.05);
    EXPECT_LT(te, 0.005);
  }
}

// A corridor (floor and two walls, no features along it) does not observe sliding: ICP must
// correct the sideways and vertical offsets and leave the one along the corridor where it was,
// instead of letting noise move it. Checked far from the origin too.
TEST(PointToPlaneIcp, LeavesTheUnobservedDirectionOfACorridorAlone) {
  std::mt19937 rng(3);
  Cloud corridor;
  classical_test::add_box(corridor, rng, {0.f, 0.f, 0.f}, {12.f, 2.f, 2.5f}, 0.03f, false);
  Cloud open;  // the two end walls removed: keep x extent only
  for (const auto& p : corridor)
    if (p.x() > 0.01f && p.x() < 11.99f) open.push_back(p);
  std::mt19937 rng2(4);
  Cloud other;
  classical_test::add_box(other, rng2, {0.f, 0.f, 0.f}, {12.f, 2.f, 2.5f}, 0.03f, false);
  Cloud open2;
  for (const auto& p : other)
    if (p.x() > 0.01f && p.x() < 11.99f) open2.push_back(p);
  for (const double range : {0.0, 60.0}) {
    SCOPED_TRACE("corridor at " + std::to_string(range) + " m");
    const Pose away = se3::make_pose(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0.0, range, 0.0));
    const ScanFeatures target = prepared(transformed(open, away));
    const ScanFeatures source = prepared(transformed(open2, away));  // aligned at identity
    const Pose init = se3::make_pose(Eigen::Matrix3d::Identity(), Eigen::Vector3d(0.3, 0.04, -0.03));
    const IcpResult r = icp_point_to_plane(target, source, init, icp_options());
    ASSERT_TRUE(r.valid);
    const Eigen::Vector3d t = r.T.topRightCorner<3, 1>();
    EXPECT_NEAR(t.x(), 0.3, 0.02) << "slid along the corridor";
    EXPECT_NEAR(t.y(), 0.0, 0.005);
    EXPECT_NEAR(t.z(), 0.0, 0.005);
  }
}

// Points whose neighbourhood is a line (one LiDAR ring on the far ground, a wire) have no
// defined normal: they are dropped, while the points of a plane keep theirs.
TEST(PreprocessNormals, LineLikeNeighbourhoodsAreDropped) {
  Cloud c;
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(-1.f, 1.f);
  for (int k = 0; k < 4000; ++k) c.emplace_back(2.f * u(rng), 2.f * u(rng), -1.5f);  // floor patch
  std::normal_distribution<float> noise(0.f, 0.002f);
  for (int k = 0; k < 400; ++k) {  // a ring segment on the ground, 20 m away
    const float a = 0.3f + 0.1f * u(rng);
    c.emplace_back(20.f * std::cos(a), 20.f * std::sin(a), -1.5f + noise(rng));
  }
  PreprocessOptions o;
  o.voxel = kVoxel;
  o.compute_features = false;
  const ScanFeatures f = preprocess_scan(c, 0, o);
  int on_line = 0, on_floor = 0, vertical = 0;
  for (const auto& p : *f.points) {
    if (p.x > 2.5f) {
      ++on_line;
    } else {
      ++on_floor;
      vertical += std::abs(p.normal_z) > 0.99f;
    }
  }
  EXPECT_EQ(on_line, 0);
  EXPECT_GT(on_floor, 1000);
  EXPECT_EQ(vertical, on_floor);
}
