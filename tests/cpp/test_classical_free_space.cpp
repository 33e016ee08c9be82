// Free-space consistency: points put in front of what a sensor saw count as violations, points
// behind or on its surfaces do not; the pair check only runs on data that pass the sensor-frame
// test, and then rejects the violating pairs.
#include <gtest/gtest.h>

#include "pcl_fuser/classical/free_space.hpp"
#include "pcl_fuser/classical/pairwise.hpp"
#include "pcl_fuser/core/se3.hpp"

using namespace pcl_fuser;
using namespace pcl_fuser::classical;

namespace {

/// A 2 m x 2 m wall at depth z in front of a camera at the origin (z forward), 2 cm grid.
ViewCloud wall(float z) {
  ViewCloud c;
  for (float x = -1.f; x <= 1.f; x += 0.02f)
    for (float y = -1.f; y <= 1.f; y += 0.02f) {
      pcl::PointNormal p;
      p.x = x;
      p.y = y;
      p.z = z;
      c.push_back(p);
    }
  return c;
}

Pose shift_z(double dz) {
  Pose T = Pose::Identity();
  T(2, 3) = dz;
  return T;
}

PairResult pair(double score, double violation) {
  PairResult p;
  p.valid = true;
  p.score = score;
  p.free_space_violation = violation;
  return p;
}

}  // namespace

TEST(FreeSpace, PointsInFrontOfTheObservedSurfaceViolateOthersDoNot) {
  const ViewCloud w = wall(2.0f);
  const RangeImage view(w);
  int observed = 0;
  EXPECT_LT(view.violation(w, Pose::Identity(), 0.05, 0.03, &observed), 0.01);
  EXPECT_GT(observed, 5000);
  EXPECT_GT(view.violation(w, shift_z(-0.5), 0.05, 0.03), 0.95) << "wall moved 0.5 m toward the sensor";
  EXPECT_LT(view.violation(w, shift_z(+0.5), 0.05, 0.03), 0.01) << "wall moved behind the observed one";
  EXPECT_LT(view.violation(w, shift_z(-0.05), 0.05, 0.03), 0.01) << "within the margin";
  // Directions the sensor never observed are not counted.
  Pose aside = Pose::Identity();
  aside(0, 3) = 50.0;
  EXPECT_EQ(view.violation(w, aside, 0.05, 0.03, &observed), 0.0);
  EXPECT_EQ(observed, 0);
}

TEST(FreeSpace, PairViolationIsTheWorseOfBothDirections) {
  const ViewCloud near = wall(1.5f), far = wall(2.0f);
  const RangeImage vn(near), vf(far);
  // Scan j (far wall) placed by T in front of scan i (near wall): violates i's free space.
  EXPECT_GT(pair_free_space_violation(vn, near, vf, far, shift_z(-1.0), 0.02), 0.95);
  EXPECT_LT(pair_free_space_violation(vn, near, vf, far, shift_z(-0.5), 0.02), 0.01) << "the right alignment";
}

TEST(FreeSpace, RejectionRunsOnlyOnSensorFrameData) {
  // Sensor-frame data: the large-overlap pairs are consistent; the weak violating pair goes.
  std::vector<PairResult> pairs{pair(0.9, 0.01), pair(0.8, 0.02), pair(0.7, 0.01), pair(0.5, 0.03),
                                pair(0.3, 0.40), pair(0.2, 0.05)};
  EXPECT_EQ(reject_free_space_violations(pairs), 1);
  EXPECT_FALSE(pairs[4].valid);
  EXPECT_TRUE(pairs[5].valid);
  // A non-central scanner: large-overlap pairs already violate, so nothing is touched.
  std::vector<PairResult> object{pair(0.9, 0.10), pair(0.8, 0.20), pair(0.7, 0.02), pair(0.6, 0.30),
                                 pair(0.3, 0.40)};
  EXPECT_EQ(reject_free_space_violations(object), -1);
  for (const auto& p : object) EXPECT_TRUE(p.valid);
  // Too few large-overlap pairs to judge: nothing is touched.
  std::vector<PairResult> few{pair(0.9, 0.01), pair(0.3, 0.5)};
  EXPECT_EQ(reject_free_space_violations(few), -1);
  EXPECT_TRUE(few[1].valid);
}
