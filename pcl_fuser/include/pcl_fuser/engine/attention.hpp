#pragma once
// Memory-bounded multi-head scaled dot-product attention: blockwise online softmax over key
// blocks, so no [tokens x tokens] matrix is ever formed.
#include <cstdint>
#include <vector>

#include "pcl_fuser/engine/layers.hpp"

namespace pcl_fuser::engine {

/// A run of consecutive token rows that attend to each other (one scan, or a whole sequence).
struct Segment {
  std::int64_t begin = 0;
  std::int64_t size = 0;
};

constexpr int kAttentionQueryBlock = 256;
constexpr int kAttentionKeyBlock = 256;

/// qkv: [T, 3d] with q = columns 0..d-1, k = d..2d-1, v = 2d..3d-1, head h at h*hd within each.
/// out [T, d] (resized): softmax(q k^T * hd^-0.5) v per head and segment, heads concatenated.
/// Rows outside every segment are set to zero.
void multi_head_attention(const MatrixRM& qkv, int heads, const std::vector<Segment>& segments,
                          MatrixRM& out, int threads);

/// FLOPs of the two attention products (q k^T and p v).
double attention_flops(int dim, const std::vector<Segment>& segments);

}  // namespace pcl_fuser::engine
