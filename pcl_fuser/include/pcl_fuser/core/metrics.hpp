#pragma once
// Registration metrics (DESIGN section 1, the paper's appendix A), PCL-free.
//
// Over all pairs i < j of scans, from relative poses T_{i<-j} = T_i^-1 T_j (so any common left
// transform of the predictions, the gauge, cancels):
//   RE = arccos((tr(R^_ij^T R_ij) - 1) / 2) in degrees (computed with atan2: same value, full
//        precision for tiny errors), TE = ||t^_ij - t_ij|| in metres.
//   RR        = % of pairs with RE < 15 deg and TE < 0.3 m.
//   RR scaled = % of pairs with RE < 15 deg and TE < 5% of the scene's bounding-box diagonal (the
//        union of the ground-truth-placed clouds): the 0.3 m of RR is meaningless for a 0.2 m
//        object. Needs the clouds; NaN without them.
//   ECDF      = % of pairs with RE below 3/5/10/30/45 deg, and with TE below 0.05/0.1/0.25/0.5/0.75 m.
//   mean / median RE and TE over the pairs that have a prediction.
// A pair is *failed* when either predicted pose is missing or non-finite: it counts as a miss for
// RR and every ECDF threshold (error +inf) and is left out of the means and medians, which are
// reported with the number of failed pairs. Pairs whose ground truth is missing are not scored.
//
// GT-overlapping pairs: the same summary over pairs with ground-truth overlap > 30%.
// Overlap of (i, j) = fraction of the smaller scan's points, voxel-downsampled (voxel = radius,
// one centroid per voxel; "smaller" = fewer downsampled points), that have a point of the other
// scan (full resolution) within the radius, both placed by the ground truth. The radius is
// scale-aware: min(3 cm, 1% of the scene diagonal), i.e. 3 cm for rooms (3DMatch's overlap
// radius) and ~2.5 mm for the 0.25 m Stanford bunny. At most 20000 query points per pair
// (deterministic stride subsampling).
#include <array>
#include <cstddef>
#include <limits>
#include <nlohmann/json_fwd.hpp>
#include <string>
#include <utility>
#include <vector>

#include "pcl_fuser/core/types.hpp"

namespace pcl_fuser {

struct MetricsOptions {
  double rr_rotation_deg = 15.0;
  double rr_translation_m = 0.3;
  double scale_aware_fraction = 0.05;  ///< scaled RR: TE < fraction * scene diagonal
  double overlap_threshold = 0.3;      ///< "GT-overlapping" = overlap > this
  double overlap_radius = 0.0;         ///< metres; 0 = min(0.03, 0.01 * scene diagonal)
  std::size_t overlap_max_queries = 20000;
};

inline constexpr std::array<double, 5> kRotationEcdfDeg{3.0, 5.0, 10.0, 30.0, 45.0};
inline constexpr std::array<double, 5> kTranslationEcdfM{0.05, 0.1, 0.25, 0.5, 0.75};

struct PairMetric {
  int i = 0;
  int j = 0;
  double rotation_error_deg = std::numeric_limits<double>::infinity();
  double translation_error_m = std::numeric_limits<double>::infinity();
  bool failed = true;  ///< prediction missing / non-finite for i or j
  double gt_overlap = std::numeric_limits<double>::quiet_NaN();  ///< NaN if no clouds were given
};

struct MetricsSummary {
  std::size_t num_pairs = 0;
  std::size_t num_failed = 0;
  double rr = 0.0;  ///< % (0 if there are no pairs)
  double rr_scaled = std::numeric_limits<double>::quiet_NaN();
  std::array<double, 5> rotation_ecdf{};     ///< % at kRotationEcdfDeg
  std::array<double, 5> translation_ecdf{};  ///< % at kTranslationEcdfM
  double mean_re = std::numeric_limits<double>::quiet_NaN();  ///< over non-failed pairs
  double median_re = std::numeric_limits<double>::quiet_NaN();
  double mean_te = std::numeric_limits<double>::quiet_NaN();
  double median_te = std::numeric_limits<double>::quiet_NaN();
};

/// What the ground truth and the clouds give once, reusable across predictions.
struct GroundTruthGeometry {
  double scene_diagonal = std::numeric_limits<double>::quiet_NaN();
  double overlap_radius = std::numeric_limits<double>::quiet_NaN();
  std::vector<std::vector<double>> overlap;  ///< [i][j], symmetric; empty without clouds
};

struct MetricsReport {
  std::size_t num_scans = 0;
  std::size_t num_missing_scans = 0;      ///< predicted poses missing / non-finite
  std::size_t num_pairs_without_gt = 0;   ///< not scored
  double scene_diagonal = std::numeric_limits<double>::quiet_NaN();
  double scaled_translation_threshold = std::numeric_limits<double>::quiet_NaN();
  double overlap_radius = std::numeric_limits<double>::quiet_NaN();
  bool has_overlap = false;  ///< overlapping is meaningful (clouds were given)
  MetricsOptions options;
  MetricsSummary all;
  MetricsSummary overlapping;
  std::vector<PairMetric> pairs;

  nlohmann::json to_json() const;
  /// One-column table (see format_metrics_table).
  std::string to_table(const std::string& title = "prediction") const;
};

/// GT overlap geometry for clouds placed by gt (sizes must match; InvalidInput otherwise).
GroundTruthGeometry compute_gt_geometry(const std::vector<Cloud>& clouds, const PoseList& gt,
                                        const MetricsOptions& options = {});

/// Overlap of two clouds placed by Ta and Tb (definition above) for a given radius.
double pair_overlap(const Cloud& a, const Pose& Ta, const Cloud& b, const Pose& Tb, double radius,
                    std::size_t max_queries = 20000);

/// Scores pred against gt (same size; InvalidInput otherwise). geometry may be null (no overlap
/// statistics, no scaled RR).
MetricsReport evaluate_poses(const PoseList& pred, const PoseList& gt,
                             const GroundTruthGeometry* geometry = nullptr,
                             const MetricsOptions& options = {});
/// Same, computing the geometry from the clouds.
MetricsReport evaluate_poses(const PoseList& pred, const PoseList& gt,
                             const std::vector<Cloud>& clouds, const MetricsOptions& options = {});

/// Side-by-side table of several reports (e.g. a method and the identity baseline).
std::string format_metrics_table(
    const std::vector<std::pair<std::string, const MetricsReport*>>& columns);

}  // namespace pcl_fuser
