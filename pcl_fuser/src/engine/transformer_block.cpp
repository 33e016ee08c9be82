#include "pcl_fuser/engine/transformer_block.hpp"

#include "pcl_fuser/engine/gemm.hpp"
#include "pcl_fuser/engine/parallel.hpp"

namespace pcl_fuser::engine {

void TransformerBlock::forward(MatrixRM& x, const MatrixRM* pe,
                               const std::vector<Segment>& segments, int threads) const {
  const Eigen::Index T = x.rows();
  const int d = dim();
  const int hd = d / heads;
  MatrixRM qkv_out(T, 3 * d);
  parallel_chunks(T, kTokenChunk, threads, [&](std::int64_t r0, std::int64_t r1) {
    const Eigen::Index n = r1 - r0;
    MatrixRM y = x.middleRows(r0, n);
    if (pe) y += pe->middleRows(r0, n);
    norm1.forward(y, y);
    auto rows = qkv_out.middleRows(r0, n);
    matmul(y, qkv.weight_t, rows);
    rows.rowwise() += qkv.bias.transpose();
    if (qk_norm)
      for (Eigen::Index r = 0; r < n; ++r) {
        float* q = rows.row(r).data();
        for (int h = 0; h < heads; ++h) {
          q_norm.forward(q + h * hd, q + h * hd, hd);
          k_norm.forward(q + d + h * hd, q + d + h * hd, hd);
        }
      }
  });

  MatrixRM attn;
  multi_head_attention(qkv_out, heads, segments, attn, threads);
  qkv_out = MatrixRM();

  parallel_chunks(T, kTokenChunk, threads, [&](std::int64_t r0, std::int64_t r1) {
    const Eigen::Index n = r1 - r0;
    auto xr = x.middleRows(r0, n);
    MatrixRM p;
    proj.forward(attn.middleRows(r0, n), p);
    if (layer_scale) p.array().rowwise() *= ls1.transpose().array();
    xr += p;
    MatrixRM z, hidden, o;
    norm2.forward(xr, z);
    fc1.forward(z, hidden);
    gelu_inplace(hidden);
    fc2.forward(hidden, o);
    if (layer_scale) o.array().rowwise() *= ls2.transpose().array();
    xr += o;
  });
}

double TransformerBlock::flops(std::int64_t tokens, const std::vector<Segment>& segments) const {
  return qkv.flops(tokens) + proj.flops(tokens) + fc1.flops(tokens) + fc2.flops(tokens) +
         attention_flops(dim(), segments);
}

}  // namespace pcl_fuser::engine
