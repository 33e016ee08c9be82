#pragma once
// Joint multiview point-to-plane ICP: one Gauss-Newton problem over all poses and all given
// overlapping pairs (residual n_i . (T_j p - T_i q) in the world frame, left perturbations),
// correspondences re-found every iteration, the reference pose held fixed.
#include <utility>
#include <vector>

#include "pcl_fuser/classical/preprocess.hpp"

namespace pcl_fuser::classical {

struct MultiviewIcpOptions {
  int iterations = 12;
  double max_distance_start = 0.0;  ///< metres; required > 0
  double max_distance_end = 0.0;    ///< metres; <= 0: same as start
  int reference = 0;
  int threads = 0;
  double convergence = 1e-6;
  int stride = 2;  ///< source points used per pair: every stride-th
};

/// Refines `poses` in place over `pairs` (i target, j source). Scans with invalid poses and pairs
/// touching them are left alone. Returns the number of iterations run.
int multiview_icp(const std::vector<ScanFeatures>& scans, PoseList& poses,
                  const std::vector<std::pair<int, int>>& pairs, const MultiviewIcpOptions& opt);

}  // namespace pcl_fuser::classical
