#include "pcl_fuser/engine/world_head.hpp"

#include <Eigen/SVD>
#include <cmath>

#include "pcl_fuser/core/se3.hpp"

namespace pcl_fuser::engine {

MatrixRM WorldHead::forward(const Eigen::Ref<const MatrixRM>& concat) const {
  MatrixRM a, b;
  fc1.forward(concat, a);
  relu_inplace(a);
  fc2.forward(a, b);
  relu_inplace(b);
  fc3.forward(b, a);
  return a;
}

Pose weighted_procrustes(const std::vector<Eigen::Vector3f>& positions, const MatrixRM& world) {
  const std::size_t n = positions.size();
  std::vector<double> w(n);
  double wsum = 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    w[i] = 1.0 / (1.0 + std::exp(-static_cast<double>(world(i, 3))));
    wsum += w[i];
  }
  if (!(wsum > 0.0) || !std::isfinite(wsum)) return invalid_pose();
  Eigen::Vector3d ps = Eigen::Vector3d::Zero(), xs = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < n; ++i) {
    ps += w[i] * positions[i].cast<double>();
    xs += w[i] * world.row(i).head<3>().transpose().cast<double>();
  }
  ps /= wsum;
  xs /= wsum;
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();  // sum w (p - ps)(x - xs)^T
  for (std::size_t i = 0; i < n; ++i)
    H += w[i] * (positions[i].cast<double>() - ps) *
         (world.row(i).head<3>().transpose().cast<double>() - xs).transpose();
  // R = argmax tr(R^T H^T) = closest rotation to H^T.
  const Eigen::Matrix3d R = se3::project_to_rotation(H.transpose());
  return se3::make_pose(R, xs - R * ps);
}

}  // namespace pcl_fuser::engine
