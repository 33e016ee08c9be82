// SE(3) / SO(3) maths: Exp/Log near 0 and pi, Jacobians, projections, means, gauge.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <unsupported/Eigen/MatrixFunctions>

#include "foundation_test_util.hpp"
#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/core/se3.hpp"

using namespace pcl_fuser;

namespace {

constexpr double kPi = 3.14159265358979323846;

Eigen::Vector3d random_axis(std::mt19937& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Vector3d a(n(rng), n(rng), n(rng));
  return a.normalized();
}

Pose random_pose(std::mt19937& rng, double max_t = 2.0) { return test_util::random_pose(rng, kPi - 1e-3, max_t); }

// Reference: the matrix exponential of the 4x4 twist (Eigen's Pade approximant).
Pose reference_exp(const Vector6d& xi) {
  Eigen::Matrix4d X = Eigen::Matrix4d::Zero();
  X.topLeftCorner<3, 3>() = se3::hat(xi.head<3>());
  X.topRightCorner<3, 1>() = xi.tail<3>();
  return X.exp();
}

const double kAngles[] = {0.0, 1e-12, 1e-9, 1e-6, 1e-4, 9.99e-4, 1e-3, 1.001e-3, 1e-2, 0.0999, 0.1, 0.1001,
                          0.5, 1.0, 2.0, 2.8, 3.0, kPi - 1e-2, kPi - 1e-4, kPi - 1e-6, kPi - 1e-9};

}  // namespace

TEST(Se3, HatIsCrossProduct) {
  const Eigen::Vector3d w(0.3, -1.2, 2.0), x(-0.7, 0.4, 1.1);
  EXPECT_LT((se3::hat(w) * x - w.cross(x)).norm(), 1e-15);
  EXPECT_LT((se3::hat(w) + se3::hat(w).transpose()).norm(), 1e-15);
}

TEST(Se3, So3ExpMatchesAngleAxis) {
  std::mt19937 rng(1);
  for (double t : kAngles) {
    const Eigen::Vector3d a = random_axis(rng);
    const Eigen::Matrix3d R = se3::so3_exp(t * a);
    const Eigen::Matrix3d ref = Eigen::AngleAxisd(t, a).toRotationMatrix();
    EXPECT_LT((R - ref).cwiseAbs().maxCoeff(), 1e-15) << "theta " << t;
    EXPECT_TRUE(se3::is_rotation(R, 1e-12)) << "theta " << t;
  }
}

TEST(Se3, So3LogInvertsExp) {
  std::mt19937 rng(2);
  for (double t : kAngles) {
    for (int rep = 0; rep < 20; ++rep) {
      const Eigen::Vector3d w = t * random_axis(rng);
      const Eigen::Vector3d back = se3::so3_log(se3::so3_exp(w));
      // Relative accuracy near 0 (tiny angles must not be rounded to 0), absolute elsewhere.
      const double tol = t < 1e-3 ? 1e-14 * t : 1e-12;
      EXPECT_LE((back - w).norm(), tol) << "theta " << t;
    }
  }
}

TEST(So3, LogAtExactlyPiGivesAValidAngle) {
  std::mt19937 rng(3);
  for (int rep = 0; rep < 50; ++rep) {
    const Eigen::Vector3d a = random_axis(rng);
    const Eigen::Matrix3d R = Eigen::AngleAxisd(kPi, a).toRotationMatrix();
    const Eigen::Vector3d w = se3::so3_log(R);
    EXPECT_NEAR(w.norm(), kPi, 1e-12);
    EXPECT_NEAR(std::abs(w.normalized().dot(a)), 1.0, 1e-12);  // +a or -a, both are pi about a
    EXPECT_LT((se3::so3_exp(w) - R).cwiseAbs().maxCoeff(), 1e-12);
  }
  // Axis-aligned half turns (the symmetric part has zeros off the diagonal).
  for (int k = 0; k < 3; ++k) {
    Eigen::Vector3d a = Eigen::Vector3d::Zero();
    a[k] = 1.0;
    const Eigen::Matrix3d R = Eigen::AngleAxisd(kPi, a).toRotationMatrix();
    EXPECT_LT((se3::so3_exp(se3::so3_log(R)) - R).cwiseAbs().maxCoeff(), 1e-12);
  }
}

TEST(So3, LogNearPiKeepsTheSign) {
  // Just below pi the direction of w is unique: Log must not flip it.
  std::mt19937 rng(4);
  for (double d : {1e-3, 1e-6, 1e-8}) {
    for (int rep = 0; rep < 20; ++rep) {
      const Eigen::Vector3d w = (kPi - d) * random_axis(rng);
      const Eigen::Vector3d back = se3::so3_log(se3::so3_exp(w));
      EXPECT_LT((back - w).norm(), 1e-9) << "pi - " << d;
    }
  }
}

TEST(So3, LeftJacobianAndInverse) {
  std::mt19937 rng(5);
  for (double t : kAngles) {
    const Eigen::Vector3d w = t * random_axis(rng);
    const Eigen::Matrix3d J = se3::so3_left_jacobian(w);
    const Eigen::Matrix3d Ji = se3::so3_left_jacobian_inverse(w);
    EXPECT_LT((J * Ji - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-12) << "theta " << t;
  }
  // Definition: Exp(w + d) ~= Exp(J_l(w) d) Exp(w) to first order.
  const Eigen::Vector3d w(0.4, -0.9, 0.6);
  const Eigen::Matrix3d J = se3::so3_left_jacobian(w);
  const double h = 1e-6;
  for (int k = 0; k < 3; ++k) {
    Eigen::Vector3d d = Eigen::Vector3d::Zero();
    d[k] = h;
    const Eigen::Vector3d lhs = se3::so3_log(se3::so3_exp(w + d) * se3::so3_exp(w).transpose()) / h;
    EXPECT_LT((lhs - J.col(k)).norm(), 1e-5);
  }
}

TEST(Se3, ExpMatchesMatrixExponential) {
  std::mt19937 rng(6);
  std::uniform_real_distribution<double> u(-1.5, 1.5);
  for (double t : kAngles) {
    Vector6d xi;
    xi.head<3>() = t * random_axis(rng);
    xi.tail<3>() = Eigen::Vector3d(u(rng), u(rng), u(rng));
    EXPECT_LT((se3::exp(xi) - reference_exp(xi)).cwiseAbs().maxCoeff(), 1e-12) << "theta " << t;
  }
}

TEST(Se3, LogExpRoundTrips) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  for (double t : kAngles) {
    for (int rep = 0; rep < 10; ++rep) {
      Vector6d xi;
      xi.head<3>() = t * random_axis(rng);
      xi.tail<3>() = Eigen::Vector3d(u(rng), u(rng), u(rng));
      const Vector6d back = se3::log(se3::exp(xi));
      EXPECT_LT((back - xi).norm(), 1e-11) << "theta " << t;
    }
  }
}

TEST(Se3, ExpLogRoundTripsRandomPoses) {
  std::mt19937 rng(8);
  for (int rep = 0; rep < 500; ++rep) {
    const Pose T = random_pose(rng, 5.0);
    EXPECT_LT((se3::exp(se3::log(T)) - T).cwiseAbs().maxCoeff(), 1e-12);
  }
  EXPECT_LT(se3::log(Pose::Identity()).norm(), 1e-300);
}

TEST(Se3, InverseAndMakePose) {
  std::mt19937 rng(9);
  const Pose T = random_pose(rng);
  EXPECT_LT((se3::inverse(T) * T - Pose::Identity()).cwiseAbs().maxCoeff(), 1e-14);
  const Pose M = se3::make_pose(Eigen::Matrix3d::Identity(), Eigen::Vector3d(1, 2, 3));
  EXPECT_EQ(M(0, 3), 1.0);
  EXPECT_EQ(M(3, 3), 1.0);
  EXPECT_EQ(M(3, 0), 0.0);
}

TEST(Se3, AdjointConjugatesTwists) {
  std::mt19937 rng(10);
  const Pose T = random_pose(rng);
  Vector6d xi;
  xi << 0.1, -0.2, 0.3, 0.5, 0.1, -0.4;
  const Pose lhs = se3::exp(se3::adjoint(T) * xi);
  const Pose rhs = T * se3::exp(xi) * se3::inverse(T);
  EXPECT_LT((lhs - rhs).cwiseAbs().maxCoeff(), 1e-12);
}

TEST(Se3, Interpolate) {
  std::mt19937 rng(11);
  const Pose A = random_pose(rng), B = random_pose(rng);
  EXPECT_LT((se3::interpolate(A, B, 0.0) - A).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((se3::interpolate(A, B, 1.0) - B).cwiseAbs().maxCoeff(), 1e-12);
  const Pose M = se3::interpolate(A, B, 0.5);
  // Half-way on the geodesic: A^-1 M = Exp(Log(A^-1 B) / 2), and M to B is the same step.
  const Vector6d full = se3::log(se3::inverse(A) * B);
  EXPECT_LT((se3::log(se3::inverse(A) * M) - 0.5 * full).norm(), 1e-11);
  EXPECT_LT((se3::log(se3::inverse(M) * B) - 0.5 * full).norm(), 1e-11);
}

TEST(Se3, ProjectToRotation) {
  std::mt19937 rng(12);
  const Eigen::Matrix3d R = se3::so3_exp(Eigen::Vector3d(0.3, 0.2, -1.0));
  EXPECT_LT((se3::project_to_rotation(R) - R).cwiseAbs().maxCoeff(), 1e-14);
  std::normal_distribution<double> n(0.0, 1e-4);
  Eigen::Matrix3d noisy = R;
  for (int k = 0; k < 9; ++k) noisy(k / 3, k % 3) += n(rng);
  const Eigen::Matrix3d P = se3::project_to_rotation(noisy);
  EXPECT_TRUE(se3::is_rotation(P, 1e-12));
  EXPECT_LT((P - R).cwiseAbs().maxCoeff(), 1e-3);
  // A reflection is fixed, not returned.
  Eigen::Matrix3d F = R;
  F.col(2) *= -1.0;
  const Eigen::Matrix3d PF = se3::project_to_rotation(F);
  EXPECT_TRUE(se3::is_rotation(PF, 1e-12));
  EXPECT_NEAR(PF.determinant(), 1.0, 1e-12);
}

TEST(Se3, RotationFrom9dFollowsTheSpec) {
  const Eigen::Matrix3d R = se3::so3_exp(Eigen::Vector3d(-0.4, 1.1, 0.25));
  double m9[9];
  // Row-major: m9[3r + c] = R(r, c); scale each row by a different factor: rows normalised back.
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m9[3 * r + c] = R(r, c) * (r + 2.0);
  EXPECT_LT((se3::rotation_from_9d(m9) - R).cwiseAbs().maxCoeff(), 1e-13);
  // A general 9-vector: rows normalised, then U diag(1, 1, det(U V^T)) V^T.
  const double g[9] = {0.9, -0.3, 0.2, 0.5, 1.7, -0.4, -0.2, 0.6, -2.0};
  Eigen::Matrix3d M;
  for (int r = 0; r < 3; ++r) M.row(r) = Eigen::Vector3d(g[3 * r], g[3 * r + 1], g[3 * r + 2]).normalized().transpose();
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Matrix3d D = Eigen::Matrix3d::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant();
  const Eigen::Matrix3d expected = svd.matrixU() * D * svd.matrixV().transpose();
  const Eigen::Matrix3d got = se3::rotation_from_9d(g);
  EXPECT_LT((got - expected).cwiseAbs().maxCoeff(), 1e-13);
  EXPECT_TRUE(se3::is_rotation(got, 1e-12));
  // Degenerate input (a zero row) gives a finite rotation, not NaN.
  const double z[9] = {0, 0, 0, 0, 1, 0, 0, 0, 1};
  EXPECT_TRUE(se3::is_rotation(se3::rotation_from_9d(z), 1e-12));
}

TEST(Se3, IsRotation) {
  EXPECT_TRUE(se3::is_rotation(Eigen::Matrix3d::Identity()));
  EXPECT_FALSE(se3::is_rotation(-Eigen::Matrix3d::Identity()));
  EXPECT_FALSE(se3::is_rotation(1.01 * Eigen::Matrix3d::Identity()));
  Eigen::Matrix3d N = Eigen::Matrix3d::Identity();
  N(0, 0) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_FALSE(se3::is_rotation(N));
  Eigen::Matrix3d A = Eigen::Matrix3d::Identity();
  A(0, 1) = 5e-5;
  EXPECT_TRUE(se3::is_rotation(A, 1e-4));
  EXPECT_FALSE(se3::is_rotation(A, 1e-5));
}

TEST(Se3, ChordalMean) {
  const Pose T = se3::make_pose(se3::so3_exp(Eigen::Vector3d(0.1, 0.2, 0.3)), Eigen::Vector3d(1, 2, 3));
  EXPECT_LT((se3::chordal_mean({T, T, T}) - T).cwiseAbs().maxCoeff(), 1e-14);
  // +-a about z average to identity; translations average.
  const Pose A = se3::make_pose(se3::so3_exp(Eigen::Vector3d(0, 0, 0.4)), Eigen::Vector3d(1, 0, 0));
  const Pose B = se3::make_pose(se3::so3_exp(Eigen::Vector3d(0, 0, -0.4)), Eigen::Vector3d(-1, 2, 0));
  const Pose M = se3::chordal_mean({A, B, invalid_pose()});
  EXPECT_LT((M.topLeftCorner<3, 3>() - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-14);
  EXPECT_LT((M.topRightCorner<3, 1>() - Eigen::Vector3d(0, 1, 0)).norm(), 1e-14);
  EXPECT_FALSE(is_valid_pose(se3::chordal_mean({})));
  EXPECT_FALSE(is_valid_pose(se3::chordal_mean({invalid_pose()})));
}

TEST(Se3, ChordalAlignRecoversTheGauge) {
  std::mt19937 rng(13);
  const Pose G = random_pose(rng);
  PoseList A, B;
  for (int k = 0; k < 6; ++k) {
    A.push_back(random_pose(rng));
    B.push_back(G * A.back());
  }
  EXPECT_LT((se3::chordal_align(A, B) - G).cwiseAbs().maxCoeff(), 1e-12);
  A.push_back(invalid_pose());
  B.push_back(Pose::Identity());
  EXPECT_LT((se3::chordal_align(A, B) - G).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_THROW(se3::chordal_align(A, PoseList{}), InvalidInput);
}

TEST(Se3, RotationAndTranslationError) {
  const Eigen::Vector3d a = Eigen::Vector3d(1, 2, -1).normalized();
  for (double deg : {0.0, 1e-6, 1e-3, 10.0, 90.0, 179.0, 180.0}) {
    const Eigen::Matrix3d A = se3::so3_exp(Eigen::Vector3d(0.3, -0.2, 0.5));
    const Eigen::Matrix3d B = A * Eigen::AngleAxisd(deg * kPi / 180.0, a).toRotationMatrix();
    EXPECT_NEAR(se3::rotation_error_deg(A, B), deg, 1e-9 + 1e-9 * deg) << deg;
    EXPECT_NEAR(se3::rotation_error_deg(B, A), deg, 1e-9 + 1e-9 * deg) << deg;
  }
  // Small errors keep full precision (arccos alone would give ~1e-6 deg noise here).
  const Eigen::Matrix3d A = se3::so3_exp(Eigen::Vector3d(0.3, -0.2, 0.5));
  const Eigen::Matrix3d B = A * se3::so3_exp(Eigen::Vector3d(1e-10, 0, 0));
  EXPECT_NEAR(se3::rotation_error_deg(A, B), 1e-10 * 180.0 / kPi, 1e-14);  // arccos: 0
  EXPECT_DOUBLE_EQ(se3::translation_error(Eigen::Vector3d(1, 2, 3), Eigen::Vector3d(1, 2, 3.5)), 0.5);
}

TEST(Se3, GaugeFix) {
  std::mt19937 rng(14);
  PoseList P;
  for (int k = 0; k < 4; ++k) P.push_back(random_pose(rng));
  P.push_back(invalid_pose());
  const PoseList F = se3::gauge_fix(P, 2);
  EXPECT_LT((F[2] - Pose::Identity()).cwiseAbs().maxCoeff(), 1e-300);
  EXPECT_FALSE(is_valid_pose(F[4]));
  for (int i = 0; i < 4; ++i)
    for (int j = 0; j < 4; ++j) {
      const Pose a = se3::inverse(P[i]) * P[j], b = se3::inverse(F[i]) * F[j];
      EXPECT_LT((a - b).cwiseAbs().maxCoeff(), 1e-12);
    }
  EXPECT_THROW(se3::gauge_fix(P, 5), InvalidInput);
  const PoseList all_bad = se3::gauge_fix(P, 4);
  for (const Pose& T : all_bad) EXPECT_FALSE(is_valid_pose(T));
}
