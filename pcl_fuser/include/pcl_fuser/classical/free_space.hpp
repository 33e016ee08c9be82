#pragma once
// Free-space consistency of a pairwise alignment. A scan is in its sensor frame, so every ray
// from the origin to one of its points crossed empty space. Under a wrong alignment that still
// overlaps well (walls slid onto other walls, a room matched onto its mirror), many points of the
// other scan land in that empty space, in front of the surface this sensor saw along their
// direction. A right alignment puts almost none there.
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <utility>
#include <vector>

#include "pcl_fuser/core/types.hpp"

namespace pcl_fuser::classical {

using ViewCloud = pcl::PointCloud<pcl::PointNormal>;

/// The nearest observed range per viewing direction of one scan (azimuth x elevation bins; the
/// pole on the axis the scan looks along least, so a camera's field of view sits on the equator).
class RangeImage {
 public:
  RangeImage() = default;
  /// points: the scan in its sensor frame. resolution_deg: bin size.
  explicit RangeImage(const ViewCloud& points, double resolution_deg = 1.0);
  bool empty() const { return nearest_.empty(); }

  /// Of the points (moved by T into this scan's frame) whose direction this sensor observed,
  /// the fraction lying more than margin(r) = abs_margin + rel_margin * r in front of the nearest
  /// observed surface at range r. `observed` receives the count of those points. Points closer
  /// to the origin than abs_margin are ignored.
  double violation(const ViewCloud& points, const Pose& T, double abs_margin, double rel_margin,
                   int* observed = nullptr) const;

 private:
  int bin(const Eigen::Vector3f& p, float* range) const;
  double res_rad_ = 0.0;
  int cols_ = 0, rows_ = 0;
  int pole_ = 2;                ///< axis of the pole (0 x, 1 y, 2 z)
  std::vector<float> nearest_;  ///< +inf where nothing was observed
};

struct PairResult;

struct FreeSpaceCheck {
  double max_violation = 0.1;  ///< a valid pair above this is rejected
  /// The check only runs on data that pass the sensor-frame test: the valid pairs scoring at
  /// least gate_score (large overlaps, nearly all right) have a median violation <=
  /// sensor_frame_median. Scans whose origin is not a centre of projection (the Stanford bunny's
  /// sweeping scanner: median 0.09; RGB-D frames and fragments: 0.01-0.03) fail it.
  double gate_score = 0.4;
  double sensor_frame_median = 0.05;
  int min_pairs = 4;
};

/// Whether this pair fails the check (given that the data passed the sensor-frame test).
bool violates_free_space(const PairResult& p, const FreeSpaceCheck& check);

/// Applies the free-space check to the valid pairs (marks rejected ones invalid). Returns the
/// number rejected, or -1 if the data failed the sensor-frame test (nothing changed).
int reject_free_space_violations(std::vector<PairResult>& pairs, const FreeSpaceCheck& check = {});

/// The two directions' violations for target i, source j and T_ij: j's points in i's view, i's
/// points in j's view (each 0 when fewer than min_observed points fall on observed directions).
std::pair<double, double> pair_free_space_violations(const RangeImage& view_i, const ViewCloud& points_i,
                                                     const RangeImage& view_j, const ViewCloud& points_j,
                                                     const Pose& T_ij, double voxel, int min_observed = 50);

/// max of the two directions' violations (pair_free_space_violations).
double pair_free_space_violation(const RangeImage& view_i, const ViewCloud& points_i, const RangeImage& view_j,
                                 const ViewCloud& points_j, const Pose& T_ij, double voxel, int min_observed = 50);

}  // namespace pcl_fuser::classical
