#pragma once
// Which pairs to register and running them: `full` (all N(N-1)/2 pairs), `pruned` (full, then
// edges below a score dropped) and `sparse` (k most similar scans by a global descriptor plus a
// spanning tree, augmented until the verified graph is connected). Pairs that put one scan in
// the other's observed free space are dropped when the scans are in sensor frames. Pairs run in parallel with
// OpenMP (dynamic schedule), each with its own seed, so results do not depend on thread count.
#include <string>
#include <utility>
#include <vector>

#include "pcl_fuser/classical/free_space.hpp"
#include "pcl_fuser/classical/pairwise.hpp"
#include "pcl_fuser/core/result.hpp"

namespace pcl_fuser::classical {

/// From this many scans the sparse graph adds the consecutive pairs by default (GraphOptions).
constexpr int kSequenceEdgesFromScans = 16;

struct GraphOptions {
  std::string graph = "full";  ///< full | pruned | sparse
  /// sparse: k most similar scans per scan (plus a spanning tree). 0 = auto: 1 below 8 scans,
  /// where two neighbours per scan already make half the complete graph, else 2.
  int sparse_neighbors = 0;
  /// sparse, automatic k: the first pass keeps the tree and only the most similar neighbour pairs,
  /// at most sparse_first_pass_pairs(n) (a third of all pairs; it binds below ~12 scans). Off, small
  /// graphs keep every neighbour pair: more cycles to out-vote a wrong edge in symmetric rooms.
  bool sparse_pair_cap = true;
  /// sparse: also register every consecutive pair (i, i+1). Scans given in capture order (RGB-D
  /// and lidar sequences, turntables) overlap with their successor, which a global descriptor
  /// misses in multi-room scenes; for unordered input the extra pairs fail and are dropped.
  /// -1 = automatic (on from kSequenceEdgesFromScans scans, where the sparse graph's budget of a
  /// third of all pairs leaves room for them), 0 = off, 1 = on.
  int sequence_edges = -1;
  double min_score = 0.08;     ///< edges below never reach the synchronisation (any graph)
  double prune_score = 0.2;    ///< pruned: edges below this are dropped
  double good_score = 0.2;     ///< sparse: an edge this good counts as verified for connectivity
  FreeSpaceCheck free_space;   ///< wrong-but-overlapping pairs; max_violation >= 1 turns it off
  int threads = 0;
  std::uint64_t seed = 0;
  ProgressCallback progress;
};

struct PoseGraph {
  std::vector<PairResult> pairs;          ///< every registered pair, in registration order
  std::vector<bool> usable;               ///< per pair: enters the synchronisation
  std::size_t num_pair_registrations = 0;
  std::vector<std::string> warnings;
};

/// All pairs i < j.
std::vector<std::pair<int, int>> all_pairs(int n);

/// Chi-squared distance between two L1-normalised histograms.
double descriptor_distance(const Eigen::VectorXf& a, const Eigen::VectorXf& b);

/// The sparse graph's first pass registers at most this many pairs: a third of all pairs, but
/// never fewer than a spanning tree (n - 1). Bridging rounds may add more when edges fail.
std::size_t sparse_first_pass_pairs(int n);

/// The minimum spanning tree of the descriptor-distance graph (so the candidate graph is
/// connected), united with the k nearest scans of every scan; with max_pairs > 0 only the most
/// similar of those neighbour pairs are added, up to max_pairs in all. Sorted (i, j), i < j.
std::vector<std::pair<int, int>> descriptor_neighbour_pairs(const std::vector<ScanFeatures>& scans, int k,
                                                            std::size_t max_pairs = 0);

/// Registers the pairs (i target, j source) in parallel. `done`/`total` feed the progress callback.
std::vector<PairResult> register_pairs(const std::vector<ScanFeatures>& scans,
                                       const std::vector<std::pair<int, int>>& pairs,
                                       const PairwiseOptions& opt, int threads, std::uint64_t seed,
                                       const ProgressCallback& progress, std::size_t done = 0,
                                       std::size_t total = 0);

PoseGraph build_pose_graph(const std::vector<ScanFeatures>& scans, const PairwiseOptions& pairwise,
                           const GraphOptions& opt);

/// For every scan in `scans_to_support`, registers its most similar partner (descriptor distance)
/// among the pairs `g` has not tried yet and appends the result to `g` (usable as in
/// build_pose_graph). Returns how many pairs were added (0: every such scan has tried them all).
std::size_t add_support_pairs(PoseGraph& g, const std::vector<ScanFeatures>& scans,
                              const std::vector<int>& scans_to_support, const PairwiseOptions& pairwise,
                              const GraphOptions& opt);

}  // namespace pcl_fuser::classical
