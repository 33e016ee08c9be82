#pragma once
// The geometric half of fuser+icp: from an approximate layout (FUSER / FUSER-DF poses), pick the
// pairs whose placed scans overlap (k best partners + a spanning tree, O(N k) pairs) and refine
// only those with ICP, then synchronise robustly. No RANSAC, no quadratic graph.
#include <vector>

#include "pcl_fuser/core/result.hpp"
#include "pcl_fuser/core/types.hpp"

namespace pcl_fuser::classical {

struct LayoutRefineOptions {
  int neighbors = 3;                         ///< k best partners per scan
  double overlap_voxel = 0.2;                ///< occupancy cell for the layout overlap (m)
  double min_overlap = 0.05;                 ///< candidate pairs below this are skipped
  double voxel = 0.0;                        ///< ICP voxel (m); 0 = auto
  double max_correspondence_distance = 0.0;  ///< first ICP stage (m); 0 = default
  int iterations = 0;                        ///< per ICP stage; 0 = default
  int threads = 0;
  int reference = 0;
  ProgressCallback progress;
};

/// Refines `layout` (scan -> world, any gauge). Scans whose candidate edges all fail keep their
/// layout pose (reported in warnings). result.num_pair_registrations = number of ICP pairs.
AlignResult refine_layout(const std::vector<Cloud>& scans, const PoseList& layout,
                          const LayoutRefineOptions& options);

}  // namespace pcl_fuser::classical
