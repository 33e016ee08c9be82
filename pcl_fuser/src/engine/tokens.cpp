#include "pcl_fuser/engine/tokens.hpp"

#include <cmath>

#include "pcl_fuser/engine/gemm.hpp"

namespace pcl_fuser::engine {

MatrixRM TokenEmbedding::forward(const MatrixRM& features) const {
  const Eigen::Index R = registers.rows(), P = features.rows();
  MatrixRM tokens(R + P, proj.out_features());
  tokens.topRows(R) = registers;
  if (P > 0) {
    auto sp = tokens.bottomRows(P);
    matmul(features, proj.weight_t, sp);
    sp.rowwise() += proj.bias.transpose();
  }
  return tokens;
}

Eigen::Vector3f superpoint_position(const Eigen::Vector3i& c, int final_stride, double voxel) {
  const double half = 0.5 * final_stride;
  return Eigen::Vector3f(static_cast<float>((c.x() + half) * voxel),
                         static_cast<float>((c.y() + half) * voxel),
                         static_cast<float>((c.z() + half) * voxel));
}

MatrixRM positional_encoding(const std::vector<Eigen::Vector3f>& positions, int registers,
                             int dim, double pe_min, double pe_max) {
  const int F = dim / 6;
  std::vector<double> lambda(F);
  for (int k = 0; k < F; ++k)
    lambda[k] = F == 1 ? pe_min : pe_min * std::pow(pe_max / pe_min, double(k) / (F - 1));
  const double two_pi = 6.283185307179586476925286766559;
  MatrixRM pe = MatrixRM::Zero(registers + static_cast<Eigen::Index>(positions.size()), dim);
  for (std::size_t t = 0; t < positions.size(); ++t) {
    float* row = pe.row(registers + static_cast<Eigen::Index>(t)).data();
    for (int a = 0; a < 3; ++a) {
      const double p = positions[t][a];
      for (int k = 0; k < F; ++k) {
        const double angle = two_pi * p / lambda[k];
        row[a * 2 * F + k] = static_cast<float>(std::sin(angle));
        row[a * 2 * F + F + k] = static_cast<float>(std::cos(angle));
      }
    }
  }
  return pe;
}

}  // namespace pcl_fuser::engine
