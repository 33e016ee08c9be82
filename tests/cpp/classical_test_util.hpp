#pragma once
// Synthetic data for the classical-pipeline tests: a furnished room (planes + boxes + a cylinder)
// cut into overlapping scans, each expressed in its own sensor frame with a random pose.
#include <cmath>
#include <random>
#include <vector>

#include "pcl_fuser/core/se3.hpp"
#include "pcl_fuser/core/types.hpp"

namespace classical_test {

using pcl_fuser::Cloud;
using pcl_fuser::Pose;
using pcl_fuser::PoseList;

inline void add_box(Cloud& c, std::mt19937& rng, Eigen::Vector3f lo, Eigen::Vector3f hi, float spacing,
                    bool skip_bottom = true) {
  std::uniform_real_distribution<float> u(0.f, 1.f);
  const Eigen::Vector3f d = hi - lo;
  for (int axis = 0; axis < 3; ++axis)
    for (int side = 0; side < 2; ++side) {
      if (skip_bottom && axis == 2 && side == 0) continue;
      const int a = (axis + 1) % 3, b = (axis + 2) % 3;
      const int count = int(d[a] * d[b] / (spacing * spacing));
      for (int k = 0; k < count; ++k) {
        Eigen::Vector3f p;
        p[axis] = side ? hi[axis] : lo[axis];
        p[a] = lo[a] + u(rng) * d[a];
        p[b] = lo[b] + u(rng) * d[b];
        c.push_back(p);
      }
    }
}

/// Room 6 x 5 x 2.8 m (inside faces only) with furniture; ~spacing metres between samples.
inline Cloud make_room(unsigned seed = 1, float spacing = 0.03f) {
  std::mt19937 rng(seed);
  Cloud c;
  // Walls/floor/ceiling: the inside of a box, sampled like a box (all faces).
  add_box(c, rng, {0.f, 0.f, 0.f}, {6.f, 5.f, 2.8f}, spacing, false);
  add_box(c, rng, {0.5f, 0.4f, 0.f}, {1.7f, 1.0f, 0.75f}, spacing);   // table
  add_box(c, rng, {4.2f, 0.2f, 0.f}, {5.8f, 0.8f, 2.0f}, spacing);    // wardrobe
  add_box(c, rng, {2.5f, 3.8f, 0.f}, {3.4f, 4.7f, 0.45f}, spacing);   // bed-ish block
  add_box(c, rng, {0.3f, 3.0f, 0.f}, {0.8f, 3.5f, 1.2f}, spacing);    // cabinet
  add_box(c, rng, {2.0f, 1.8f, 0.f}, {2.4f, 2.2f, 0.9f}, spacing);    // stool
  add_box(c, rng, {4.6f, 3.2f, 0.f}, {5.4f, 4.4f, 0.6f}, spacing);    // sofa base
  add_box(c, rng, {4.6f, 4.2f, 0.6f}, {5.4f, 4.4f, 1.1f}, spacing);   // sofa back
  add_box(c, rng, {0.9f, 0.5f, 0.75f}, {1.2f, 0.8f, 1.0f}, spacing);  // box on the table
  add_box(c, rng, {3.0f, 0.0f, 1.2f}, {3.8f, 0.15f, 1.8f}, spacing);  // shelf on a wall
  // A partition wall (both faces) and random clutter: breaks the symmetries of the rectangle.
  add_box(c, rng, {1.8f, 2.9f, 0.f}, {1.9f, 5.0f, 2.8f}, spacing);
  std::uniform_real_distribution<float> ux(0.2f, 5.8f), uy(0.2f, 4.8f), us(0.15f, 0.6f), uz(0.0f, 1.6f);
  for (int k = 0; k < 16; ++k) {
    const Eigen::Vector3f lo(ux(rng), uy(rng), k % 3 == 0 ? uz(rng) : 0.f);
    const Eigen::Vector3f hi = lo + Eigen::Vector3f(us(rng), us(rng), 2.f * us(rng));
    add_box(c, rng, lo, hi.cwiseMin(Eigen::Vector3f(6.f, 5.f, 2.8f)), spacing, lo.z() == 0.f);
  }
  // Cylinder (column) at (3.5, 2.5), radius 0.25.
  std::uniform_real_distribution<float> u(0.f, 1.f);
  const int cyl = int(2 * 3.14159f * 0.25f * 2.8f / (spacing * spacing));
  for (int k = 0; k < cyl; ++k) {
    const float a = 6.2831853f * u(rng), z = 2.8f * u(rng);
    c.emplace_back(3.5f + 0.25f * std::cos(a), 2.5f + 0.25f * std::sin(a), z);
  }
  // Sphere (lamp) at (1.5, 2.5, 2.2), radius 0.2.
  const int sph = int(4 * 3.14159f * 0.04f / (spacing * spacing));
  std::normal_distribution<float> g(0.f, 1.f);
  for (int k = 0; k < sph; ++k) {
    Eigen::Vector3f d(g(rng), g(rng), g(rng));
    c.push_back(Eigen::Vector3f(1.5f, 2.5f, 2.2f) + 0.2f * d.normalized());
  }
  return c;
}

inline Eigen::Matrix3d random_rotation(std::mt19937& rng, double max_angle_deg) {
  std::normal_distribution<double> g(0.0, 1.0);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const Eigen::Vector3d axis = Eigen::Vector3d(g(rng), g(rng), g(rng)).normalized();
  return Eigen::AngleAxisd(max_angle_deg * 3.14159265358979 / 180.0 * u(rng), axis).toRotationMatrix();
}

struct SyntheticScans {
  std::vector<Cloud> scans;  ///< sensor frames
  PoseList gt;               ///< scan -> world (room frame)
};

/// Scans = points within `radius` of viewpoints on a loop through the room, each in a sensor frame
/// at the viewpoint with a random rotation (up to max_angle_deg), plus Gaussian noise.
inline SyntheticScans make_scans(const Cloud& world, int n, unsigned seed, double max_angle_deg = 180.0,
                                 float radius = 2.3f, float noise = 0.003f) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> g(0.f, noise);
  SyntheticScans s;
  for (int k = 0; k < n; ++k) {
    const double a = 2 * 3.14159265358979 * k / n;
    const Eigen::Vector3d vp(3.0 + 1.3 * std::cos(a), 2.5 + 1.0 * std::sin(a), 1.4);
    const Eigen::Matrix3d R = random_rotation(rng, max_angle_deg);
    const Pose T = pcl_fuser::se3::make_pose(R, vp);
    const Pose Tinv = pcl_fuser::se3::inverse(T);
    Cloud scan;
    for (const auto& p : world) {
      if ((p.cast<double>() - vp).norm() > radius) continue;
      const Eigen::Vector3d q = Tinv.topLeftCorner<3, 3>() * p.cast<double>() + Tinv.topRightCorner<3, 1>();
      scan.push_back(q.cast<float>() + Eigen::Vector3f(g(rng), g(rng), g(rng)));
    }
    s.scans.push_back(std::move(scan));
    s.gt.push_back(T);
  }
  return s;
}

/// Max relative rotation (deg) / translation (m) error over all pairs i < j (inf if a pose is missing).
inline std::pair<double, double> max_pair_errors(const PoseList& pred, const PoseList& gt) {
  double re = 0, te = 0;
  for (std::size_t i = 0; i < gt.size(); ++i)
    for (std::size_t j = i + 1; j < gt.size(); ++j) {
      if (!pcl_fuser::is_valid_pose(pred[i]) || !pcl_fuser::is_valid_pose(pred[j]))
        return {INFINITY, INFINITY};
      const Pose P = pcl_fuser::se3::inverse(pred[i]) * pred[j];
      const Pose G = pcl_fuser::se3::inverse(gt[i]) * gt[j];
      re = std::max(re, pcl_fuser::se3::rotation_error_deg(P.topLeftCorner<3, 3>(), G.topLeftCorner<3, 3>()));
      te = std::max(te, (P.topRightCorner<3, 1>() - G.topRightCorner<3, 1>()).norm());
    }
  return {re, te};
}

}  // namespace classical_test
