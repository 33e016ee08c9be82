#pragma once
// MODEL_SPEC section 6: per-superpoint world coordinates + confidence, and the weighted
// Procrustes pose of each scan derived from them.
#include <vector>

#include "pcl_fuser/core/types.hpp"
#include "pcl_fuser/engine/layers.hpp"

namespace pcl_fuser::engine {

struct WorldHead {
  Linear fc1, fc2, fc3;  ///< ReLU(fc1) -> ReLU(fc2) -> fc3: [X^ (3), confidence logit]
  /// concat [P, 2d] of the superpoint tokens -> [P, 4]. Single-threaded.
  MatrixRM forward(const Eigen::Ref<const MatrixRM>& concat) const;
  double flops(std::int64_t rows) const { return fc1.flops(rows) + fc2.flops(rows) + fc3.flops(rows); }
};

/// argmin_{R,t} sum_i w_i ||R p_i + t - X_i||^2 with w_i = sigmoid(world(i, 3)), X_i =
/// world(i, 0..2) (Kabsch in double, reflection fixed). invalid_pose() if the weights vanish.
Pose weighted_procrustes(const std::vector<Eigen::Vector3f>& positions, const MatrixRM& world);

}  // namespace pcl_fuser::engine
