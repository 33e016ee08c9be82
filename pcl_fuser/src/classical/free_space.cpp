#include "pcl_fuser/classical/free_space.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "pcl_fuser/classical/pairwise.hpp"
#include "pcl_fuser/core/se3.hpp"

namespace pcl_fuser::classical {

RangeImage::RangeImage(const ViewCloud& points, double resolution_deg) {
  res_rad_ = resolution_deg * M_PI / 180.0;
  cols_ = static_cast<int>(std::ceil(2.0 * M_PI / res_rad_));
  rows_ = static_cast<int>(std::ceil(M_PI / res_rad_)) + 1;
  // Pole on the axis with the smallest mean |direction component|.
  Eigen::Vector3d spread = Eigen::Vector3d::Zero();
  for (const auto& p : points) {
    const Eigen::Vector3f v = p.getVector3fMap();
    const float r = v.norm();
    if (r > 0 && std::isfinite(r)) spread += (v.cwiseAbs() / r).cast<double>();
  }
  spread.minCoeff(&pole_);
  nearest_.assign(static_cast<std::size_t>(cols_) * rows_, std::numeric_limits<float>::infinity());
  for (const auto& p : points) {
    float r = 0.f;
    const int b = bin(p.getVector3fMap(), &r);
    if (b >= 0) nearest_[b] = std::min(nearest_[b], r);
  }
}

int RangeImage::bin(const Eigen::Vector3f& p, float* range) const {
  const float r = p.norm();
  if (!(r > 1e-6f) || !std::isfinite(r)) return -1;
  const int a = (pole_ + 1) % 3, b = (pole_ + 2) % 3;
  const double az = std::atan2(double(p[b]), double(p[a]));
  const double el = std::asin(std::clamp(double(p[pole_]) / r, -1.0, 1.0));
  const int c = std::min(cols_ - 1, static_cast<int>((az + M_PI) / res_rad_));
  const int w = std::min(rows_ - 1, static_cast<int>((el + 0.5 * M_PI) / res_rad_));
  *range = r;
  return w * cols_ + c;
}

double RangeImage::violation(const ViewCloud& points, const Pose& T, double abs_margin, double rel_margin,
                             int* observed) const {
  const Eigen::Matrix3f R = T.topLeftCorner<3, 3>().cast<float>();
  const Eigen::Vector3f t = T.topRightCorner<3, 1>().cast<float>();
  int seen = 0, bad = 0;
  for (const auto& p : points) {
    const Eigen::Vector3f q = R * p.getVector3fMap() + t;
    float r = 0.f;
    const int b = bin(q, &r);
    if (b < 0 || r < abs_margin || !std::isfinite(nearest_[b])) continue;
    ++seen;
    bad += r < nearest_[b] - (abs_margin + rel_margin * nearest_[b]);
  }
  if (observed) *observed = seen;
  return seen > 0 ? double(bad) / seen : 0.0;
}

std::pair<double, double> pair_free_space_violations(const RangeImage& view_i, const ViewCloud& points_i,
                                                     const RangeImage& view_j, const ViewCloud& points_j,
                                                     const Pose& T_ij, double voxel, int min_observed) {
  if (view_i.empty() || view_j.empty()) return {0.0, 0.0};
  const double abs_margin = 3.0 * voxel, rel_margin = 0.03;
  int seen_ij = 0, seen_ji = 0;
  const double v_ij = view_i.violation(points_j, T_ij, abs_margin, rel_margin, &seen_ij);
  const Pose T_ji = se3::inverse(T_ij);
  const double v_ji = view_j.violation(points_i, T_ji, abs_margin, rel_margin, &seen_ji);
  return {seen_ij >= min_observed ? v_ij : 0.0, seen_ji >= min_observed ? v_ji : 0.0};
}

double pair_free_space_violation(const RangeImage& view_i, const ViewCloud& points_i, const RangeImage& view_j,
                                 const ViewCloud& points_j, const Pose& T_ij, double voxel, int min_observed) {
  const auto [v_ij, v_ji] = pair_free_space_violations(view_i, points_i, view_j, points_j, T_ij, voxel, min_observed);
  return std::max(v_ij, v_ji);
}

bool violates_free_space(const PairResult& p, const FreeSpaceCheck& check) {
  return p.free_space_violation > check.max_violation;
}

int reject_free_space_violations(std::vector<PairResult>& pairs, const FreeSpaceCheck& check) {
  std::vector<double> v;
  for (const auto& p : pairs)
    if (p.valid && p.score >= check.gate_score) v.push_back(p.free_space_violation);
  if (static_cast<int>(v.size()) < check.min_pairs) return -1;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  if (v[v.size() / 2] > check.sensor_frame_median) return -1;
  int rejected = 0;
  for (auto& p : pairs)
    if (p.valid && violates_free_space(p, check)) {
      p.valid = false;
      ++rejected;
    }
  return rejected;
}

}  // namespace pcl_fuser::classical
