#include "pcl_fuser/engine/attention.hpp"

#include <cmath>
#include <limits>

#include "pcl_fuser/engine/gemm.hpp"
#include "pcl_fuser/engine/parallel.hpp"
#include "pcl_fuser/engine/softmax.hpp"

namespace pcl_fuser::engine {
namespace {

using StridedMap = Eigen::Map<const MatrixRM, 0, Eigen::OuterStride<>>;
using StridedMapMut = Eigen::Map<MatrixRM, 0, Eigen::OuterStride<>>;

struct Task {
  std::int64_t seg_begin, seg_size, q_begin, q_size;
  int head;
};

/// One head, one query block, all keys of the segment. keys_t holds K^T ([dim, tokens]) so that
/// the score GEMM reads whole rows instead of transposing the key block for every query block.
void attend(const MatrixRM& qkv, const MatrixRM& keys_t, int dim, int hd, const Task& t, MatrixRM& out) {
  const Eigen::Index stride = 3 * dim;
  const float scale = 1.0f / std::sqrt(static_cast<float>(hd));
  const float* base = qkv.data();
  const StridedMap Q(base + t.q_begin * stride + t.head * hd, t.q_size, hd, Eigen::OuterStride<>(stride));
  MatrixRM acc = MatrixRM::Zero(t.q_size, hd);
  MatrixRM S;
  Eigen::VectorXf row_max = Eigen::VectorXf::Constant(t.q_size, -std::numeric_limits<float>::infinity());
  Eigen::VectorXf row_sum = Eigen::VectorXf::Zero(t.q_size);
  Eigen::VectorXf correction(t.q_size);
  for (std::int64_t k0 = 0; k0 < t.seg_size; k0 += kAttentionKeyBlock) {
    const std::int64_t nk = std::min<std::int64_t>(kAttentionKeyBlock, t.seg_size - k0);
    const float* kb = base + (t.seg_begin + k0) * stride;
    const StridedMap Kt(keys_t.data() + static_cast<std::int64_t>(t.head) * hd * keys_t.cols() + t.seg_begin + k0,
                        hd, nk, Eigen::OuterStride<>(keys_t.cols()));
    const StridedMap V(kb + 2 * dim + t.head * hd, nk, hd, Eigen::OuterStride<>(stride));
    S.resize(t.q_size, nk);
    matmul(Q, Kt, S);
    online_softmax_block(S.data(), static_cast<int>(t.q_size), static_cast<int>(nk), static_cast<int>(nk), scale,
                         row_max.data(), row_sum.data(), correction.data());
    acc.array().colwise() *= correction.array();
    matmul(S, V, acc, true);
  }
  StridedMapMut O(out.data() + t.q_begin * dim + t.head * hd, t.q_size, hd, Eigen::OuterStride<>(dim));
  for (Eigen::Index r = 0; r < acc.rows(); ++r) O.row(r) = acc.row(r) / row_sum[r];
}

}  // namespace

void multi_head_attention(const MatrixRM& qkv, int heads, const std::vector<Segment>& segments,
                          MatrixRM& out, int threads) {
  const int dim = static_cast<int>(qkv.cols() / 3);
  const int hd = dim / heads;
  out = MatrixRM::Zero(qkv.rows(), dim);
  MatrixRM keys_t(dim, qkv.rows());
  parallel_chunks(dim, 16, threads, [&](std::int64_t c0, std::int64_t c1) {
    for (std::int64_t c = c0; c < c1; ++c) keys_t.row(c) = qkv.col(dim + c).transpose();
  });
  std::vector<Task> tasks;
  for (const Segment& s : segments)
    for (int h = 0; h < heads; ++h)
      for (std::int64_t q0 = 0; q0 < s.size; q0 += kAttentionQueryBlock)
        tasks.push_back({s.begin, s.size, s.begin + q0,
                         std::min<std::int64_t>(kAttentionQueryBlock, s.size - q0), h});
  parallel_tasks(static_cast<std::int64_t>(tasks.size()), threads,
                 [&](std::int64_t i) { attend(qkv, keys_t, dim, hd, tasks[i], out); });
}

double attention_flops(int dim, const std::vector<Segment>& segments) {
  double f = 0.0;
  for (const Segment& s : segments) f += 4.0 * double(s.size) * double(s.size) * dim;
  return f;
}

}  // namespace pcl_fuser::engine
