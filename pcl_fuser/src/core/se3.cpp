// SE(3) / SO(3) maths (DESIGN section 1). All in double precision.
//
// Numerics: every coefficient that has a removable singularity at theta = 0 (sin t / t,
// (1 - cos t) / t^2, (t - sin t) / t^3, the V^-1 coefficient) switches to its Taylor series below a
// threshold chosen so that the truncation error is below 1e-16 and the closed form has no
// catastrophic cancellation above it. so3_log uses atan2 for the angle (accurate at 0 and pi) and,
// near pi, recovers the axis from the symmetric part (R + R^T) / 2 = cos t I + (1 - cos t) n n^T
// using its largest diagonal entry, with the sign taken from the antisymmetric part.
#include "pcl_fuser/core/se3.hpp"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>

#include "pcl_fuser/core/error.hpp"

namespace pcl_fuser::se3 {
namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Vector3d vee(const Eigen::Matrix3d& A) {
  return Eigen::Vector3d(A(2, 1) - A(1, 2), A(0, 2) - A(2, 0), A(1, 0) - A(0, 1));
}

// sin(t) / t
double coef_a(double t) {
  if (t < 1e-3) {
    const double t2 = t * t;
    return 1.0 - t2 / 6.0 * (1.0 - t2 / 20.0);
  }
  return std::sin(t) / t;
}

// (1 - cos t) / t^2, written as 2 sin^2(t/2) / t^2 (no cancellation).
double coef_b(double t) {
  if (t < 1e-3) {
    const double t2 = t * t;
    return 0.5 - t2 / 24.0 * (1.0 - t2 / 30.0);
  }
  const double s = std::sin(0.5 * t);
  return 2.0 * s * s / (t * t);
}

// (t - sin t) / t^3
double coef_c(double t) {
  if (t < 0.1) {
    const double t2 = t * t;
    return 1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0 - t2 * t2 * t2 / 362880.0;
  }
  return (t - std::sin(t)) / (t * t * t);
}

// Coefficient of w^2 in V^-1: (1 - (t/2) cot(t/2)) / t^2.
double coef_d(double t) {
  if (t < 0.1) {
    const double t2 = t * t;
    return 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0 + t2 * t2 * t2 / 1209600.0;
  }
  const double h = 0.5 * t;
  return (1.0 - h * std::cos(h) / std::sin(h)) / (t * t);
}

}  // namespace

Eigen::Matrix3d hat(const Eigen::Vector3d& w) {
  Eigen::Matrix3d W;
  W << 0.0, -w.z(), w.y(),
       w.z(), 0.0, -w.x(),
       -w.y(), w.x(), 0.0;
  return W;
}

Eigen::Matrix3d so3_exp(const Eigen::Vector3d& w) {
  const double t = w.norm();
  const Eigen::Matrix3d W = hat(w);
  return Eigen::Matrix3d::Identity() + coef_a(t) * W + coef_b(t) * (W * W);
}

Eigen::Vector3d so3_log(const Eigen::Matrix3d& R) {
  const Eigen::Vector3d u = vee(R);  // = 2 sin(t) n
  const double s = 0.5 * u.norm();
  const double c = 0.5 * (R.trace() - 1.0);
  const double t = std::atan2(s, c);  // in [0, pi]
  if (c > -0.95) {
    // Away from pi: w = t / (2 sin t) * vee(R - R^T). t / sin t by series near 0.
    double f;
    if (t < 1e-3) {
      const double t2 = t * t;
      f = 1.0 + t2 / 6.0 + 7.0 * t2 * t2 / 360.0;
    } else {
      f = t / s;
    }
    return 0.5 * f * u;
  }
  // Near pi: n n^T = (S - c I) / (1 - c), S the symmetric part of R. Use the column with the
  // largest diagonal entry (|n_k| >= 1/sqrt(3)) so the axis is well conditioned.
  const Eigen::Matrix3d S = 0.5 * (R + R.transpose());
  const Eigen::Matrix3d N = (S - c * Eigen::Matrix3d::Identity()) / (1.0 - c);
  int k = 0;
  N.diagonal().maxCoeff(&k);
  Eigen::Vector3d n = N.col(k) / std::sqrt(std::max(N(k, k), 1e-300));
  n.normalize();
  if (n.dot(u) < 0.0) n = -n;  // u = 2 sin(t) n with sin(t) >= 0
  return t * n;
}

Eigen::Matrix3d so3_left_jacobian(const Eigen::Vector3d& w) {
  const double t = w.norm();
  const Eigen::Matrix3d W = hat(w);
  return Eigen::Matrix3d::Identity() + coef_b(t) * W + coef_c(t) * (W * W);
}

Eigen::Matrix3d so3_left_jacobian_inverse(const Eigen::Vector3d& w) {
  const double t = w.norm();
  const Eigen::Matrix3d W = hat(w);
  return Eigen::Matrix3d::Identity() - 0.5 * W + coef_d(t) * (W * W);
}

Pose make_pose(const Eigen::Matrix3d& R, const Eigen::Vector3d& t) {
  Pose T = Pose::Identity();
  T.topLeftCorner<3, 3>() = R;
  T.topRightCorner<3, 1>() = t;
  return T;
}

Pose exp(const Vector6d& xi) {
  const Eigen::Vector3d w = xi.head<3>();
  const Eigen::Vector3d v = xi.tail<3>();
  return make_pose(so3_exp(w), so3_left_jacobian(w) * v);
}

Vector6d log(const Pose& T) {
  const Eigen::Vector3d w = so3_log(T.topLeftCorner<3, 3>());
  Vector6d xi;
  xi.head<3>() = w;
  xi.tail<3>() = so3_left_jacobian_inverse(w) * T.topRightCorner<3, 1>();
  return xi;
}

Pose inverse(const Pose& T) {
  const Eigen::Matrix3d Rt = T.topLeftCorner<3, 3>().transpose();
  return make_pose(Rt, -Rt * T.topRightCorner<3, 1>());
}

Matrix6d adjoint(const Pose& T) {
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  Matrix6d A = Matrix6d::Zero();
  A.topLeftCorner<3, 3>() = R;
  A.bottomRightCorner<3, 3>() = R;
  A.bottomLeftCorner<3, 3>() = hat(T.topRightCorner<3, 1>()) * R;
  return A;
}

Pose interpolate(const Pose& A, const Pose& B, double s) {
  return A * exp(s * log(inverse(A) * B));
}

Eigen::Matrix3d project_to_rotation(const Eigen::Matrix3d& M) {
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Matrix3d& U = svd.matrixU();
  const Eigen::Matrix3d& V = svd.matrixV();
  Eigen::Vector3d d(1.0, 1.0, (U * V.transpose()).determinant() < 0.0 ? -1.0 : 1.0);
  return U * d.asDiagonal() * V.transpose();
}

Eigen::Matrix3d rotation_from_9d(const double* m9) {
  Eigen::Matrix3d M;
  for (int r = 0; r < 3; ++r) {
    Eigen::Vector3d row(m9[3 * r], m9[3 * r + 1], m9[3 * r + 2]);
    // Same as torch.nn.functional.normalize (eps 1e-12), so training and engine agree.
    row /= std::max(row.norm(), 1e-12);
    M.row(r) = row.transpose();
  }
  return project_to_rotation(M);
}

bool is_rotation(const Eigen::Matrix3d& R, double tol) {
  if (!R.allFinite()) return false;
  const double orth = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
  return orth <= tol && std::abs(R.determinant() - 1.0) <= tol;
}

Pose chordal_mean(const PoseList& poses) {
  Eigen::Matrix3d Rs = Eigen::Matrix3d::Zero();
  Eigen::Vector3d ts = Eigen::Vector3d::Zero();
  std::size_t n = 0;
  for (const Pose& T : poses) {
    if (!is_valid_pose(T)) continue;
    Rs += T.topLeftCorner<3, 3>();
    ts += T.topRightCorner<3, 1>();
    ++n;
  }
  if (n == 0) return invalid_pose();
  return make_pose(project_to_rotation(Rs), ts / static_cast<double>(n));
}

Pose chordal_align(const PoseList& A, const PoseList& B) {
  if (A.size() != B.size())
    throw InvalidInput("chordal_align: pose lists differ in size (" + std::to_string(A.size()) +
                       " vs " + std::to_string(B.size()) + ")");
  Eigen::Matrix3d M = Eigen::Matrix3d::Zero();
  std::size_t n = 0;
  for (std::size_t i = 0; i < A.size(); ++i) {
    if (!is_valid_pose(A[i]) || !is_valid_pose(B[i])) continue;
    M += B[i].topLeftCorner<3, 3>() * A[i].topLeftCorner<3, 3>().transpose();
    ++n;
  }
  if (n == 0) return invalid_pose();
  const Eigen::Matrix3d RG = project_to_rotation(M);
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  for (std::size_t i = 0; i < A.size(); ++i) {
    if (!is_valid_pose(A[i]) || !is_valid_pose(B[i])) continue;
    t += B[i].topRightCorner<3, 1>() - RG * A[i].topRightCorner<3, 1>();
  }
  return make_pose(RG, t / static_cast<double>(n));
}

double rotation_error_deg(const Eigen::Matrix3d& A, const Eigen::Matrix3d& B) {
  // Same angle as arccos((tr(A^T B) - 1) / 2) clamped to [-1, 1], computed with atan2 so that
  // small errors keep full precision (arccos(1 - e) loses half the digits).
  const Eigen::Matrix3d D = A.transpose() * B;
  const double c = std::clamp(0.5 * (D.trace() - 1.0), -1.0, 1.0);
  const double s = 0.5 * vee(D).norm();
  return std::atan2(s, c) * 180.0 / kPi;
}

double translation_error(const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  return (a - b).norm();
}

PoseList gauge_fix(const PoseList& poses, std::size_t reference) {
  if (reference >= poses.size())
    throw InvalidInput("gauge_fix: reference scan " + std::to_string(reference) +
                       " out of range (" + std::to_string(poses.size()) + " poses)");
  PoseList out(poses.size(), invalid_pose());
  if (!is_valid_pose(poses[reference])) return out;  // no frame to express them in
  const Pose Tr_inv = inverse(poses[reference]);
  for (std::size_t i = 0; i < poses.size(); ++i)
    if (is_valid_pose(poses[i])) out[i] = Tr_inv * poses[i];
  out[reference] = Pose::Identity();
  return out;
}

}  // namespace pcl_fuser::se3
