#pragma once
// The geometric half of fuser+icp: from an approximate layout (FUSER / FUSER-DF poses), pick the
// pairs whose placed scans overlap (k best partners + a spanning tree, O(N k) pairs) and refine
// only those with ICP, then synchronise robustly; then pick the pairs again from the refined
// poses and run that ICP round once more. No quadratic graph: RANSAC runs only for the scans no
// ICP edge ties to the reference (the layout misplaced them), against a few partners.
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "pcl_fuser/classical/classical_pipeline.hpp"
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
  /// Pairs whose ICP-from-the-layout score is below this also get FPFH + RANSAC (the better
  /// of the two is kept; see RefineOptions::global_fallback_score); 0 = ICP only.
  double fallback_score = 0.45;
  /// Scans left untied to the reference: FPFH + RANSAC against this many tied partners (ranked
  /// by layout overlap; from kSequenceEdgesFromScans scans also the tied ones up to two places
  /// away in scan order); 0 = off (keep the layout pose and warn). A component of several untied
  /// scans moves as one block (the block's own FPFH + RANSAC against all tied scans and these
  /// edges, each refined by ICP of the whole block; the most overlap without free-space
  /// contradictions wins).
  int fallback_candidates = 4;
  double fallback_min_score = 0.2;           ///< overlap score a fallback edge needs
  /// If ICP from the layout ties fewer than this fraction of the scans to the reference, the
  /// layout is judged unreliable (a weak prior, or scans unlike its training data) and the scans
  /// are registered by the classical sparse pipeline instead (reported in warnings); 0 = never.
  /// Unless its edges tie this fraction, and more than half, of the scans to each other: then only
  /// the reference is cut off, and the scans are registered from one of the tied ones (see
  /// refine_layout).
  double min_tied_fraction = 0.5;
  /// If the synchronisation accepts ICP edges on fewer than this fraction of the pairs the layout
  /// picked, the result is doubtful (the layout tied the scans, but mostly into wrong minima):
  /// classical-sparse registers the scans as well and the result whose accepted edges overlap
  /// more (sum of their scores) is returned, reported in warnings; 0 = never. Below 0.6 on 12 of
  /// 60 held-out runs (priors v1 and p12 on 30 synthetic sequences), 11 of them failures (RR
  /// 4-57%); on the bundled room with prior p12, 7 of 16 (RR 25% unchecked). A fallback
  /// placement that no second RANSAC edge confirms is checked the same way (unless this is 0).
  double min_confirmed_fraction = 0.6;
  /// Pick the pairs again from the refined poses and run ICP once more on them (from 3 voxels,
  /// no RANSAC): ICP from the layout can settle a few centimetres off where the layout was a few
  /// degrees off. Costs ~2x the ICP pairs; false = one round.
  bool reselect_round = true;
  /// Free-space check (free_space.hpp), on data that pass its sensor-frame test: ICP edges that
  /// fail it are dropped; RANSAC placements of misplaced scans that put them into space a tied
  /// scan saw through are refused; and pairs of scans that each lie in space the other saw through
  /// at the refined poses get their scans re-placed (fallback_candidates > 0), what is left makes
  /// the result doubtful (checked against classical-sparse, comparing accepted-edge overlap
  /// without the contradicted scans). max_violation >= 1 turns it off.
  FreeSpaceCheck free_space;
  std::uint64_t seed = 0;                    ///< RANSAC seed of the fallback
  /// What the layout is, in warnings ("the predicted layout", "the initial poses").
  std::string layout_name = "the predicted layout";
  ProgressCallback progress;
};

/// Refines `layout` (scan -> world, any gauge). Scans whose candidate edges all fail go through the
/// fallback; if that fails too they keep their layout pose (reported in warnings). A layout that
/// ICP cannot tie together at all (see min_tied_fraction) hands over to classical-sparse; one it
/// ties mostly by inconsistent edges is checked against classical-sparse (min_confirmed_fraction).
/// If the result registers fewer than half of the scans, or the layout's ICP edges tie
/// min_tied_fraction (and more than half) of them to each other but not to the reference, the
/// scans are registered again from the scan the layout overlaps most with the others (among the
/// largest group ICP tied), and that result is returned when it registers more, in the
/// reference's frame: by the reference's ICP edges, or by its layout pose where it has none
/// (reported in warnings).
/// result.num_pair_registrations = ICP pairs of both rounds + fallback RANSAC pairs (+ the sparse
/// graph's pairs).
AlignResult refine_layout(const std::vector<Cloud>& scans, const PoseList& layout,
                          const LayoutRefineOptions& options);

/// The second round on its own: picks the pairs again from `first`'s poses (any registration
/// result, e.g. classical-sparse) and runs ICP on them from 3 voxels, no RANSAC; returns `first`
/// unchanged (plus the pairs spent) if that ties fewer scans to the reference or a pose is
/// invalid. `preprocessed` may hold the ICP preprocessing of an earlier round (null: computed).
AlignResult reselect_and_refine(const std::vector<Cloud>& scans, const AlignResult& first,
                                const LayoutRefineOptions& options,
                                const std::shared_ptr<PreprocessedScans>& preprocessed = nullptr);

}  // namespace pcl_fuser::classical
