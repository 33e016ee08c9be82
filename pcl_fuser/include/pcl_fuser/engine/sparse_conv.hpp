#pragma once
// Sparse 3x3x3 convolution with MinkowskiEngine semantics (MODEL_SPEC section 2):
// kernel maps for stride 1 and stride 2, and gather-GEMM-scatter per kernel offset.
#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <vector>

#include "pcl_fuser/engine/coord_hash.hpp"
#include "pcl_fuser/engine/layers.hpp"

namespace pcl_fuser::engine {

constexpr int kKernelVolume = 27;

/// Offset k = (dx+1) + 3 (dy+1) + 9 (dz+1), x fastest; 13 is the centre.
inline Eigen::Vector3i kernel_offset(int k) { return {k % 3 - 1, (k / 3) % 3 - 1, k / 9 - 1}; }

/// floor(a / b) for b > 0, also for negative a.
inline int floor_div(int a, int b) { return a / b - ((a % b != 0) && (a < 0)); }

/// Output coordinates of a stride-2 conv: unique(floor(c / out_stride) * out_stride), sorted.
std::vector<Eigen::Vector3i> strided_coords(const std::vector<Eigen::Vector3i>& in, int out_stride);

/// For each kernel offset k, the (input row, output row) pairs with
/// coord(input) = coord(output) + d_k * in_stride, ordered by output row. Pairs are also indexed
/// by fixed chunks of kChunk output rows (the unit of parallel work).
struct KernelMap {
  static constexpr int kChunk = 256;
  std::int64_t num_inputs = 0;
  std::int64_t num_outputs = 0;
  std::array<std::vector<int>, kKernelVolume> in;
  std::array<std::vector<int>, kKernelVolume> out;
  /// chunk_begin[k][c] = first pair of offset k whose output is in chunk c (size chunks + 1).
  std::array<std::vector<int>, kKernelVolume> chunk_begin;
  bool centre_is_identity = false;  ///< stride 1: offset 13 maps every row onto itself
  std::int64_t chunks() const { return (num_outputs + kChunk - 1) / kChunk; }
  std::int64_t num_pairs() const;
};

/// Kernel map from `in_coords` (hashed in `in_hash`) to `out_coords` with neighbour offsets
/// d_k * in_stride. Stride 1: out_coords = in_coords.
KernelMap build_kernel_map(const CoordHash& in_hash, std::int64_t num_inputs,
                           const std::vector<Eigen::Vector3i>& out_coords, int in_stride,
                           bool same_coords);

/// out[o] = sum_k sum_pairs in[i] @ W[k] + bias (BatchNorm folded into W and bias).
struct SparseConv {
  MatrixRM weight;        ///< [27 * cin, cout]: rows k * cin .. (k+1) * cin - 1 are W[k]
  Eigen::VectorXf bias;   ///< [cout]
  int cin() const { return static_cast<int>(weight.rows() / kKernelVolume); }
  int cout() const { return static_cast<int>(weight.cols()); }
  void forward(const MatrixRM& in, const KernelMap& map, MatrixRM& out, int threads) const;
  double flops(const KernelMap& map) const { return 2.0 * cin() * cout() * map.num_pairs(); }
};

}  // namespace pcl_fuser::engine
