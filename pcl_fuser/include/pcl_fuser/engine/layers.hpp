#pragma once
// Dense building blocks on row-major [tokens, channels] float32 matrices: Linear, LayerNorm,
// GELU (erf form), ReLU.
#include <Eigen/Core>

namespace pcl_fuser::engine {

using MatrixRM = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using RowBlock = Eigen::Block<MatrixRM, Eigen::Dynamic, Eigen::Dynamic, true>;

/// y = x W^T + b, W in PyTorch layout [out, in].
struct Linear {
  MatrixRM weight;
  Eigen::VectorXf bias;
  int in_features() const { return static_cast<int>(weight.cols()); }
  int out_features() const { return static_cast<int>(weight.rows()); }
  /// y (resized to [x.rows, out]) = x W^T + b. Single-threaded.
  void forward(const Eigen::Ref<const MatrixRM>& x, MatrixRM& y) const;
  /// FLOPs for `rows` input rows.
  double flops(std::int64_t rows) const { return 2.0 * rows * weight.rows() * weight.cols(); }
};

/// Per-row LayerNorm with biased variance (statistics accumulated in double).
struct LayerNorm {
  Eigen::VectorXf weight;
  Eigen::VectorXf bias;
  double eps = 1e-6;
  /// y = LN(x) row by row; y may alias x.
  void forward(const float* x, float* y, int n) const;
  void forward(const Eigen::Ref<const MatrixRM>& x, MatrixRM& y) const;
};

float gelu_erf(float x);
void gelu_inplace(Eigen::Ref<MatrixRM> x);
void relu_inplace(Eigen::Ref<MatrixRM> x);

}  // namespace pcl_fuser::engine
