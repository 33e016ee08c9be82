#include "pcl_fuser/engine/sparse_conv.hpp"

#include <algorithm>

#include "pcl_fuser/engine/gemm.hpp"
#include "pcl_fuser/engine/parallel.hpp"
#include "pcl_fuser/engine/voxelizer.hpp"

namespace pcl_fuser::engine {

std::vector<Eigen::Vector3i> strided_coords(const std::vector<Eigen::Vector3i>& in,
                                            int out_stride) {
  std::vector<Eigen::Vector3i> out;
  out.reserve(in.size());
  for (const auto& c : in)
    out.emplace_back(floor_div(c.x(), out_stride) * out_stride,
                     floor_div(c.y(), out_stride) * out_stride,
                     floor_div(c.z(), out_stride) * out_stride);
  std::sort(out.begin(), out.end(), coord_less);
  out.erase(std::unique(out.begin(), out.end()), out.end());
  return out;
}

std::int64_t KernelMap::num_pairs() const {
  std::int64_t n = 0;
  for (const auto& v : in) n += static_cast<std::int64_t>(v.size());
  return n;
}

KernelMap build_kernel_map(const CoordHash& in_hash, std::int64_t num_inputs,
                           const std::vector<Eigen::Vector3i>& out_coords, int in_stride,
                           bool same_coords) {
  KernelMap map;
  map.num_inputs = num_inputs;
  map.num_outputs = static_cast<std::int64_t>(out_coords.size());
  map.centre_is_identity = same_coords;
  std::array<Eigen::Vector3i, kKernelVolume> step;
  for (int k = 0; k < kKernelVolume; ++k) {
    step[k] = kernel_offset(k) * in_stride;
    map.in[k].reserve(out_coords.size());
    map.out[k].reserve(out_coords.size());
    map.chunk_begin[k].reserve(map.chunks() + 1);
  }
  for (std::size_t o = 0; o < out_coords.size(); ++o) {
    if (o % KernelMap::kChunk == 0)
      for (int k = 0; k < kKernelVolume; ++k)
        map.chunk_begin[k].push_back(static_cast<int>(map.in[k].size()));
    for (int k = 0; k < kKernelVolume; ++k) {
      const int i = in_hash.find(out_coords[o] + step[k]);
      if (i >= 0) {
        map.in[k].push_back(i);
        map.out[k].push_back(static_cast<int>(o));
      }
    }
  }
  for (int k = 0; k < kKernelVolume; ++k)
    map.chunk_begin[k].push_back(static_cast<int>(map.in[k].size()));
  return map;
}

void SparseConv::forward(const MatrixRM& in, const KernelMap& map, MatrixRM& out,
                         int threads) const {
  const int ci = cin(), co = cout();
  out.resize(map.num_outputs, co);
  parallel_chunks(map.num_outputs, KernelMap::kChunk, threads, [&](std::int64_t o0, std::int64_t o1) {
    const std::int64_t chunk = o0 / KernelMap::kChunk;
    const Eigen::Index rows = o1 - o0;
    MatrixRM acc = MatrixRM::Zero(rows, co);
    MatrixRM gathered, product;
    for (int k = 0; k < kKernelVolume; ++k) {
      const int b = map.chunk_begin[k][chunk], e = map.chunk_begin[k][chunk + 1];
      if (b == e) continue;
      const auto Wk = weight.middleRows(static_cast<Eigen::Index>(k) * ci, ci);
      if (k == 13 && map.centre_is_identity) {  // every output reads its own input row
        matmul(in.middleRows(o0, rows), Wk, acc, true);
        continue;
      }
      const int m = e - b;
      gathered.resize(m, ci);
      for (int j = 0; j < m; ++j) gathered.row(j) = in.row(map.in[k][b + j]);
      product.resize(m, co);
      matmul(gathered, Wk, product);
      for (int j = 0; j < m; ++j) acc.row(map.out[k][b + j] - o0) += product.row(j);
    }
    acc.rowwise() += bias.transpose();
    out.middleRows(o0, rows) = acc;
  });
}

}  // namespace pcl_fuser::engine
