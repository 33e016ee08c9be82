#pragma once
// The sparse encoder (MODEL_SPEC section 2): stem, then per level a stride-2 conv and a residual
// block. Turns the input voxels of one scan into superpoints (coordinates, features).
#include <vector>

#include "pcl_fuser/engine/sparse_conv.hpp"
#include "pcl_fuser/engine/voxelizer.hpp"

namespace pcl_fuser::engine {

struct ResidualBlock {
  SparseConv conv1, conv2;
};

struct EncoderLevel {
  SparseConv down;
  ResidualBlock res;
};

struct EncoderOutput {
  std::vector<Eigen::Vector3i> coords;  ///< superpoint coordinates (multiples of S), sorted
  MatrixRM features;                    ///< [P, c_n]
  MatrixRM voxel_features;              ///< [V, 4] input features (kept if intermediates)
  MatrixRM stem;                        ///< [V, c0] (kept if intermediates)
  std::vector<MatrixRM> levels;         ///< [P_l, c_{l+1}] after each residual block (if kept)
  double flops = 0.0;
};

struct Encoder {
  SparseConv stem;
  std::vector<EncoderLevel> levels;

  /// Voxels must be canonical (sorted, unique). threads: parallel chunks inside each conv.
  EncoderOutput forward(const VoxelSet& voxels, int threads, bool keep_intermediates) const;
};

/// Input feature matrix [V, 4] = [1, x, y, z].
MatrixRM voxel_features(const VoxelSet& voxels);

}  // namespace pcl_fuser::engine
