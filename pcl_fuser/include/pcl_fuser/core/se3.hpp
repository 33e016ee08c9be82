#pragma once
// SE(3) / SO(3) maths in double precision. se(3) vectors are [w, v] (rotation first);
// Exp/Log are the coupled maps R = Rodrigues(w), t = V(w) v, accurate near theta = 0 and pi.
#include "pcl_fuser/core/types.hpp"

namespace pcl_fuser::se3 {

Eigen::Matrix3d hat(const Eigen::Vector3d& w);
Eigen::Matrix3d so3_exp(const Eigen::Vector3d& w);
Eigen::Vector3d so3_log(const Eigen::Matrix3d& R);
/// Left Jacobian V(w) of SO(3) (t = V(w) v) and its inverse.
Eigen::Matrix3d so3_left_jacobian(const Eigen::Vector3d& w);
Eigen::Matrix3d so3_left_jacobian_inverse(const Eigen::Vector3d& w);

Pose exp(const Vector6d& xi);
Vector6d log(const Pose& T);
Pose inverse(const Pose& T);
Pose make_pose(const Eigen::Matrix3d& R, const Eigen::Vector3d& t);
/// Adjoint of T for [w, v] twists: Exp(Ad_T xi) = T Exp(xi) T^-1; Ad_T = [[R, 0], [hat(t) R, R]].
Matrix6d adjoint(const Pose& T);

/// Geodesic interpolation A * Exp(s * Log(A^-1 B)); s = 0 gives A, s = 1 gives B.
Pose interpolate(const Pose& A, const Pose& B, double s);

/// Closest rotation (Frobenius) to M, reflection fixed: U diag(1,1,det(U V^T)) V^T.
Eigen::Matrix3d project_to_rotation(const Eigen::Matrix3d& M);
/// DESIGN section 1: reshape row-major to 3x3, L2-normalise each row, then project_to_rotation.
Eigen::Matrix3d rotation_from_9d(const double* m9);
bool is_rotation(const Eigen::Matrix3d& R, double tol = 1e-4);

/// Chordal mean of a set of poses: rotation = projection of sum R_i, translation = mean t_i.
/// Invalid poses are skipped; invalid_pose() if none is valid.
Pose chordal_mean(const PoseList& poses);
/// Chordal alignment G = argmin sum_i ||G A_i - B_i||: rotation = projection of sum R_B R_A^T,
/// translation = mean(t_B - R_G t_A). Used to bring one pose set into another's gauge.
/// Pairs with an invalid pose are skipped; invalid_pose() if none is left. Sizes must match.
Pose chordal_align(const PoseList& A, const PoseList& B);

/// Geodesic angle between two rotations, degrees (arccos((tr(A^T B) - 1) / 2), clamped).
double rotation_error_deg(const Eigen::Matrix3d& A, const Eigen::Matrix3d& B);
double translation_error(const Eigen::Vector3d& a, const Eigen::Vector3d& b);

/// Gauge fix: T_i <- T_r^-1 T_i (so T_r = I). Invalid poses stay invalid; if T_r itself is
/// invalid every output is invalid. Throws InvalidInput if reference >= poses.size().
PoseList gauge_fix(const PoseList& poses, std::size_t reference);

}  // namespace pcl_fuser::se3
