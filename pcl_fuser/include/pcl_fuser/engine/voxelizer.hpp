#pragma once
// MODEL_SPEC section 1: input voxels of one scan.
#include <Eigen/Core>
#include <cstddef>
#include <vector>

#include "pcl_fuser/core/types.hpp"

namespace pcl_fuser::engine {

/// Voxels of one scan, sorted lexicographically by (cx, cy, cz), coordinates unique.
struct VoxelSet {
  std::vector<Eigen::Vector3i> coords;  ///< floor(p / voxel), in base voxels
  std::vector<Eigen::Vector3f> means;   ///< mean xyz of the points of the voxel, metres
  std::size_t size() const { return coords.size(); }
};

struct VoxelizeResult {
  VoxelSet voxels;
  std::size_t dropped_non_finite = 0;    ///< points with a NaN / inf coordinate
  std::size_t dropped_out_of_range = 0;  ///< finite points with a voxel index beyond +-2^30
};

/// c = floor(double(p) / voxel) per axis (double), mean in double stored as float.
VoxelizeResult voxelize(const Cloud& cloud, double voxel);

/// Sorts (coordinates, means) lexicographically; InvalidInput on duplicate coordinates,
/// mismatched sizes or non-finite means. `what` names the input in the message.
VoxelSet canonicalize_voxels(VoxelSet voxels, const std::string& what);

/// Lexicographic (x, y, z) order of integer coordinates.
inline bool coord_less(const Eigen::Vector3i& a, const Eigen::Vector3i& b) {
  if (a.x() != b.x()) return a.x() < b.x();
  if (a.y() != b.y()) return a.y() < b.y();
  return a.z() < b.z();
}

}  // namespace pcl_fuser::engine
