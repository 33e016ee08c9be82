#include "pcl_fuser/engine/layers.hpp"

#include <algorithm>
#include <cmath>
#include <unsupported/Eigen/SpecialFunctions>

#include "pcl_fuser/engine/gemm.hpp"

namespace pcl_fuser::engine {

void Linear::set_weight(const Eigen::Ref<const MatrixRM>& w) {
  // Transposed in 32 x 32 tiles: a plain element-by-element transpose misses the cache on every
  // write, which dominated model loading.
  constexpr Eigen::Index kTile = 32;
  weight_t.resize(w.cols(), w.rows());
  for (Eigen::Index i0 = 0; i0 < w.rows(); i0 += kTile)
    for (Eigen::Index j0 = 0; j0 < w.cols(); j0 += kTile) {
      const Eigen::Index i1 = std::min(w.rows(), i0 + kTile), j1 = std::min(w.cols(), j0 + kTile);
      for (Eigen::Index j = j0; j < j1; ++j)
        for (Eigen::Index i = i0; i < i1; ++i) weight_t(j, i) = w(i, j);
    }
}

void Linear::forward(const Eigen::Ref<const MatrixRM>& x, MatrixRM& y) const {
  y.resize(x.rows(), weight_t.cols());
  matmul(x, weight_t, y);
  y.rowwise() += bias.transpose();
}

void LayerNorm::forward(const float* x, float* y, int n) const {
  double mean = 0.0;
  for (int i = 0; i < n; ++i) mean += x[i];
  mean /= n;
  double var = 0.0;
  for (int i = 0; i < n; ++i) {
    const double d = x[i] - mean;
    var += d * d;
  }
  var /= n;
  const double inv = 1.0 / std::sqrt(var + eps);
  for (int i = 0; i < n; ++i)
    y[i] = static_cast<float>((x[i] - mean) * inv) * weight[i] + bias[i];
}

void LayerNorm::forward(const Eigen::Ref<const MatrixRM>& x, MatrixRM& y) const {
  y.resize(x.rows(), x.cols());
  for (Eigen::Index r = 0; r < x.rows(); ++r)
    forward(x.row(r).data(), y.row(r).data(), static_cast<int>(x.cols()));
}

float gelu_erf(float x) { return 0.5f * x * (1.0f + std::erf(x * 0.70710678118654752440f)); }

void gelu_inplace(Eigen::Ref<MatrixRM> x) {
  // Eigen's vectorised float erf (a few ulp), same formula as gelu_erf.
  for (Eigen::Index r = 0; r < x.rows(); ++r) {
    auto a = x.row(r).array();
    a = 0.5f * a * (1.0f + (a * 0.70710678118654752440f).erf());
  }
}

void relu_inplace(Eigen::Ref<MatrixRM> x) { x = x.cwiseMax(0.0f); }

}  // namespace pcl_fuser::engine
