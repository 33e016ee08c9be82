#pragma once
// MODEL_SPEC section 3: superpoint tokens, register tokens and the positional encoding.
#include <vector>

#include "pcl_fuser/engine/layers.hpp"

namespace pcl_fuser::engine {

struct TokenEmbedding {
  Linear proj;         ///< token_proj [d, c_n]
  MatrixRM registers;  ///< register_token as [R, d]

  /// One scan's token list [R registers; P superpoint tokens] (without PE). Single-threaded.
  MatrixRM forward(const MatrixRM& features) const;
};

/// Superpoint position (c + S/2) * voxel, computed in double, stored as float32.
Eigen::Vector3f superpoint_position(const Eigen::Vector3i& c, int final_stride, double voxel);

/// PE rows [registers + P, d]: registers get 0; token rows the sin/cos layout of the spec
/// (computed in double, cast to float32).
MatrixRM positional_encoding(const std::vector<Eigen::Vector3f>& positions, int registers,
                             int dim, double pe_min_wavelength, double pe_max_wavelength);

}  // namespace pcl_fuser::engine
