#include "pcl_fuser/classical/layout_refinement.hpp"

#include "pcl_fuser/classical/classical_pipeline.hpp"
#include "pcl_fuser/core/pair_selection.hpp"

namespace pcl_fuser::classical {

AlignResult refine_layout(const std::vector<Cloud>& scans, const PoseList& layout,
                          const LayoutRefineOptions& options) {
  PairSelectionOptions po;
  po.voxel = options.overlap_voxel;
  po.neighbors = options.neighbors;
  po.min_overlap = options.min_overlap;
  po.threads = options.threads;
  std::vector<std::pair<int, int>> pairs;
  for (const auto& p : select_pairs(layout_overlap(scans, layout, po), po)) pairs.emplace_back(p.i, p.j);

  RefineOptions ro;
  ro.voxel = options.voxel;
  ro.threads = options.threads;
  ro.reference = options.reference;
  if (options.max_correspondence_distance > 0) ro.max_correspondence_distance = options.max_correspondence_distance;
  if (options.iterations > 0) ro.iterations = options.iterations;
  ro.progress = options.progress;
  AlignResult r = refine_with_pairs(scans, layout, pairs, ro);
  r.num_pair_registrations = pairs.size();
  return r;
}

}  // namespace pcl_fuser::classical
