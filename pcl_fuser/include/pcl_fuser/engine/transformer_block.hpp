#pragma once
// Pre-norm transformer block (MODEL_SPEC section 4, pi3 layout):
//   x = x + ls1 * proj(attn(norm1(x + pe)))      (q/k LayerNorm over head_dim, optional)
//   x = x + ls2 * fc2(GELU(fc1(norm2(x))))
// The pose head uses the same block without q/k norm, LayerScale and PE.
#include <vector>

#include "pcl_fuser/engine/attention.hpp"
#include "pcl_fuser/engine/layers.hpp"

namespace pcl_fuser::engine {

struct TransformerBlock {
  int heads = 1;
  LayerNorm norm1;
  Linear qkv;
  bool qk_norm = false;
  LayerNorm q_norm, k_norm;  ///< [head_dim], shared by the heads
  Linear proj;
  bool layer_scale = false;
  Eigen::VectorXf ls1, ls2;  ///< LayerScale gammas [d]
  LayerNorm norm2;
  Linear fc1, fc2;

  int dim() const { return qkv.in_features(); }
  /// x [T, d] updated in place. pe: [T, d] added inside the attention branch, or nullptr.
  void forward(MatrixRM& x, const MatrixRM* pe, const std::vector<Segment>& segments,
               int threads) const;
  double flops(std::int64_t tokens, const std::vector<Segment>& segments) const;
};

/// Row chunk size of the token-wise parts (a fixed unit of parallel work).
constexpr int kTokenChunk = 128;

}  // namespace pcl_fuser::engine
