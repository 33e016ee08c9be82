#pragma once
// Dense building blocks on row-major [tokens, channels] float32 matrices: Linear, LayerNorm,
// GELU (erf form), ReLU.
#include <Eigen/Core>

namespace pcl_fuser::engine {

using MatrixRM = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
using RowBlock = Eigen::Block<MatrixRM, Eigen::Dynamic, Eigen::Dynamic, true>;

/// y = x W^T + b. W (PyTorch layout [out, in]) is stored transposed, [in, out], so the GEMM reads
/// it row by row instead of transposing it on every call.
struct Linear {
  MatrixRM weight_t;  ///< W^T, [in, out]
  Eigen::VectorXf bias;
  int in_features() const { return static_cast<int>(weight_t.rows()); }
  int out_features() const { return static_cast<int>(weight_t.cols()); }
  /// Sets W from PyTorch's [out, in] layout.
  void set_weight(const Eigen::Ref<const MatrixRM>& w);
  /// y (resized to [x.rows, out]) = x W^T + b. Single-threaded.
  void forward(const Eigen::Ref<const MatrixRM>& x, MatrixRM& y) const;
  /// FLOPs for `rows` input rows.
  double flops(std::int64_t rows) const { return 2.0 * rows * weight_t.rows() * weight_t.cols(); }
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
