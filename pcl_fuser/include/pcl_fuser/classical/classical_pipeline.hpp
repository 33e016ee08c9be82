#pragma once
// The classical multiview registration pipeline (DESIGN section 8) and the refinement hook the
// hybrid fuser+icp method reuses.
//
//   register_classical: preprocess (voxel, normals, FPFH) -> pose graph (full | pruned | sparse:
//     FPFH matching + RANSAC + point-to-plane ICP per pair) -> robust synchronisation (spectral
//     init, IRLS rotation averaging, least-squares translations, outlier-edge rejection) ->
//     joint multiview ICP -> AlignResult gauge-fixed to the reference.
//   refine_with_pairs: coarse-to-fine ICP on given pairs from initial poses -> reject diverged
//     edges -> robust synchronisation -> joint multiview ICP; scans whose edges all fail keep
//     their initial pose (reported).
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "pcl_fuser/classical/free_space.hpp"
#include "pcl_fuser/classical/preprocess.hpp"
#include "pcl_fuser/core/result.hpp"
#include "pcl_fuser/core/types.hpp"

namespace pcl_fuser::classical {

struct ClassicalOptions {
  std::string graph = "full";     ///< full | pruned | sparse
  double voxel = 0.0;             ///< metres; 0 = auto_voxel (scale-aware)
  int threads = 0;                ///< <= 0: all cores
  int reference = 0;
  std::uint64_t seed = 0;
  int sparse_neighbors = 0;       ///< sparse: k most similar scans per scan; 0 = auto (see GraphOptions)
  bool sparse_pair_cap = true;    ///< sparse, automatic k: first pass at most a third of all pairs (see GraphOptions)
  int sequence_edges = -1;        ///< sparse: consecutive pairs too; -1 = auto, 0 = off, 1 = on (see GraphOptions)
  double min_score = 0.08;        ///< pair overlap score needed to enter the synchronisation
  double prune_score = 0.2;       ///< pruned graph: stricter threshold
  std::string robust_loss = "cauchy";  ///< synchronisation IRLS kernel: l2 | huber | l1 | cauchy
  int ransac_iterations = 100000;
  int multiview_icp_iterations = 12;   ///< 0 = skip the joint refinement
  int joint_neighbors = 0;        ///< joint refinement: each scan's k best accepted edges + a spanning tree; 0 = all
  /// FPFH preprocessing shared with other calls on the same scans (PreprocessedScans::fpfh);
  /// null: computed for this call only.
  std::shared_ptr<PreprocessedScans> preprocessed;
  ProgressCallback progress;
};

/// Registers the scans (each in its sensor frame). Throws InvalidInput on unusable input
/// (fewer than 2 scans, a scan without finite points, bad reference/graph/voxel).
AlignResult register_classical(const std::vector<Cloud>& scans, const ClassicalOptions& opt);

struct RefineOptions {
  double voxel = 0.0;                        ///< metres; 0 = auto_voxel
  int threads = 0;
  int reference = 0;
  double max_correspondence_distance = 0.0;  ///< first ICP stage (m); 0 = 10 voxels
  int iterations = 15;                       ///< per ICP stage
  double min_score = 0.1;                    ///< overlap score below: edge rejected
  double max_rotation_change_deg = 30.0;     ///< ICP moved the pair more than this: diverged
  double max_translation_change = 0.0;       ///< metres; 0 = 2 x max_correspondence_distance
  int multiview_icp_iterations = 8;
  /// A pair whose ICP-from-the-prior result scores below this is also registered with FPFH +
  /// RANSAC + ICP (no prior), and the better-scoring of the two is kept: a badly wrong prior
  /// costs RANSAC on its pairs only. 0 = off (ICP from the prior only).
  double global_fallback_score = 0.0;
  /// A fallback RANSAC edge that turns its pair more than this from the prior is not taken (0 =
  /// any turn). For a prior trusted in rotation: a room scores well turned by 90 or 180 deg, and
  /// on the bundled one such an edge (121 deg off, overlap score 0.37 against its ICP edge's
  /// 0.06) outvoted the one correct edge of its scan.
  double global_fallback_max_turn_deg = 0.0;
  /// Scans whose relative poses in the prior are already ICP-verified (empty: none). A fallback
  /// RANSAC edge between two of them is not taken if it turns the pair more than
  /// max_rotation_change_deg from the prior: after a fallback moved other scans, such an edge (a
  /// symmetric room turned 180 deg, scoring higher than the verified ICP edge) flipped four right
  /// scans of held-out 900000227.
  std::vector<bool> verified_scans;
  std::uint64_t seed = 0;                    ///< RANSAC seed of the fallback
  FreeSpaceCheck free_space;                 ///< see free_space.hpp; max_violation >= 1 turns it off
  std::string robust_loss = "cauchy";
  /// Calls that refine the same scans at the same voxel can share their preprocessing: the first
  /// call given an empty cache fills it, later calls reuse it (fuser+icp refines twice).
  std::shared_ptr<PreprocessedScans> preprocessed;
  ProgressCallback progress;
};

/// ICP refinement of `initial` (scan -> world, any gauge) on the candidate pairs (i, j).
/// Output poses are gauge-fixed to the reference, whose initial pose must be valid.
AlignResult refine_with_pairs(const std::vector<Cloud>& scans, const PoseList& initial,
                              const std::vector<std::pair<int, int>>& pairs, const RefineOptions& opt);

}  // namespace pcl_fuser::classical
