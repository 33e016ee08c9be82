#include "pcl_fuser/engine/encoder.hpp"

#include <memory>

namespace pcl_fuser::engine {

MatrixRM voxel_features(const VoxelSet& voxels) {
  MatrixRM f(static_cast<Eigen::Index>(voxels.size()), 4);
  for (std::size_t i = 0; i < voxels.size(); ++i) {
    f(i, 0) = 1.0f;
    f.block<1, 3>(i, 1) = voxels.means[i].transpose();
  }
  return f;
}

EncoderOutput Encoder::forward(const VoxelSet& voxels, int threads, bool keep) const {
  EncoderOutput out;
  std::vector<Eigen::Vector3i> coords = voxels.coords;
  MatrixRM x = voxel_features(voxels), y, h;
  if (keep) out.voxel_features = x;

  auto hash = std::make_unique<CoordHash>(coords);
  KernelMap map = build_kernel_map(*hash, x.rows(), coords, 1, true);
  stem.forward(x, map, y, threads);
  relu_inplace(y);
  out.flops += stem.flops(map);
  if (keep) out.stem = y;
  x.swap(y);

  int stride = 1;
  for (const EncoderLevel& level : levels) {
    const int out_stride = 2 * stride;
    std::vector<Eigen::Vector3i> next = strided_coords(coords, out_stride);
    const KernelMap down_map = build_kernel_map(*hash, x.rows(), next, stride, false);
    level.down.forward(x, down_map, y, threads);
    relu_inplace(y);
    out.flops += level.down.flops(down_map);

    coords.swap(next);
    stride = out_stride;
    hash = std::make_unique<CoordHash>(coords);
    const KernelMap same = build_kernel_map(*hash, y.rows(), coords, stride, true);
    level.res.conv1.forward(y, same, h, threads);
    relu_inplace(h);
    level.res.conv2.forward(h, same, x, threads);
    x += y;
    relu_inplace(x);
    out.flops += level.res.conv1.flops(same) + level.res.conv2.flops(same);
    if (keep) out.levels.push_back(x);
  }
  out.coords = std::move(coords);
  out.features = std::move(x);
  return out;
}

}  // namespace pcl_fuser::engine
