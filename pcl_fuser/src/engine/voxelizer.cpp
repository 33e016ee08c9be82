#include "pcl_fuser/engine/voxelizer.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <string>

#include "pcl_fuser/core/error.hpp"

namespace pcl_fuser::engine {

VoxelizeResult voxelize(const Cloud& cloud, double voxel) {
  if (!(voxel > 0.0) || !std::isfinite(voxel)) throw InvalidInput("voxel size must be positive");
  VoxelizeResult out;
  struct Entry {
    Eigen::Vector3i c;
    std::uint32_t point;
  };
  std::vector<Entry> entries;
  entries.reserve(cloud.size());
  // +-2^30 leaves headroom for the kernel offsets (d * stride) of the encoder in int32.
  constexpr double lo = -1073741824.0, hi = 1073741823.0;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    const Eigen::Vector3f& p = cloud[i];
    if (!p.allFinite()) {
      ++out.dropped_non_finite;
      continue;
    }
    const double fx = std::floor(double(p.x()) / voxel), fy = std::floor(double(p.y()) / voxel),
                 fz = std::floor(double(p.z()) / voxel);
    if (fx < lo || fx > hi || fy < lo || fy > hi || fz < lo || fz > hi) {
      ++out.dropped_out_of_range;
      continue;
    }
    entries.push_back({Eigen::Vector3i(int(fx), int(fy), int(fz)), std::uint32_t(i)});
  }
  std::sort(entries.begin(), entries.end(), [](const Entry& a, const Entry& b) {
    if (a.c != b.c) return coord_less(a.c, b.c);
    return a.point < b.point;  // fixed summation order inside a voxel
  });
  for (std::size_t b = 0; b < entries.size();) {
    std::size_t e = b;
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    while (e < entries.size() && entries[e].c == entries[b].c) {
      sum += cloud[entries[e].point].cast<double>();
      ++e;
    }
    out.voxels.coords.push_back(entries[b].c);
    out.voxels.means.push_back((sum / double(e - b)).cast<float>());
    b = e;
  }
  return out;
}

VoxelSet canonicalize_voxels(VoxelSet v, const std::string& what) {
  if (v.coords.size() != v.means.size())
    throw InvalidInput(what + ": " + std::to_string(v.coords.size()) + " voxel coordinates but " +
                       std::to_string(v.means.size()) + " means");
  for (const auto& m : v.means)
    if (!m.allFinite()) throw InvalidInput(what + ": non-finite voxel mean");
  const bool sorted = std::is_sorted(v.coords.begin(), v.coords.end(), coord_less);
  if (!sorted) {
    std::vector<std::size_t> idx(v.size());
    std::iota(idx.begin(), idx.end(), 0);
    std::sort(idx.begin(), idx.end(),
              [&](std::size_t a, std::size_t b) { return coord_less(v.coords[a], v.coords[b]); });
    VoxelSet s;
    s.coords.reserve(v.size());
    s.means.reserve(v.size());
    for (std::size_t i : idx) {
      s.coords.push_back(v.coords[i]);
      s.means.push_back(v.means[i]);
    }
    v = std::move(s);
  }
  for (std::size_t i = 1; i < v.size(); ++i)
    if (v.coords[i] == v.coords[i - 1])
      throw InvalidInput(what + ": duplicate voxel coordinate (" + std::to_string(v.coords[i].x()) +
                         ", " + std::to_string(v.coords[i].y()) + ", " +
                         std::to_string(v.coords[i].z()) + ")");
  return v;
}

}  // namespace pcl_fuser::engine
