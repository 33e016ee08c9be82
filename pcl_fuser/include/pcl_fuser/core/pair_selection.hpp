#pragma once
// Picks which scan pairs to refine from an approximate layout (the FUSER poses): the pairs whose
// placed scans share the most occupied voxels. Keeps the k best partners per scan plus a maximum
// spanning tree of the overlap graph, so the graph is connected and has O(N k) edges.
#include <utility>
#include <vector>

#include "pcl_fuser/core/types.hpp"

namespace pcl_fuser {

struct PairSelectionOptions {
  double voxel = 0.2;           ///< occupancy cell size for the overlap estimate (metres)
  int neighbors = 3;            ///< k best partners per scan
  double min_overlap = 0.05;    ///< pairs below this (except spanning-tree edges) are dropped
  int threads = 0;
};

struct ScoredPair {
  int i = 0;
  int j = 0;          ///< i < j
  double overlap = 0; ///< |occupied(i) & occupied(j)| / min(|occupied(i)|, |occupied(j)|)
};

/// Overlap matrix of the scans placed by `poses` (N x N, symmetric, diagonal 1).
std::vector<std::vector<double>> layout_overlap(const std::vector<Cloud>& scans, const PoseList& poses,
                                                const PairSelectionOptions& options);

/// k best partners per scan (by overlap) united with a maximum spanning tree; sorted by (i, j).
std::vector<ScoredPair> select_pairs(const std::vector<std::vector<double>>& overlap,
                                     const PairSelectionOptions& options);

}  // namespace pcl_fuser
