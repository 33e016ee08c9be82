// Joint multiview point-to-plane ICP (Gauss-Newton over all poses).
#include "pcl_fuser/classical/multiview_icp.hpp"

#include <Eigen/Cholesky>
#include <cmath>

#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/core/se3.hpp"

namespace pcl_fuser::classical {

int multiview_icp(const std::vector<ScanFeatures>& scans, PoseList& poses,
                  const std::vector<std::pair<int, int>>& pairs, const MultiviewIcpOptions& opt) {
  const int n = static_cast<int>(scans.size());
  if (static_cast<int>(poses.size()) != n) throw InvalidInput("multiview_icp: one pose per scan needed");
  if (!(opt.max_distance_start > 0)) throw InvalidInput("multiview_icp: max_distance_start must be > 0");
  if (opt.reference < 0 || opt.reference >= n) throw InvalidInput("multiview_icp: reference out of range");
  std::vector<std::pair<int, int>> active;
  for (const auto& [i, j] : pairs) {
    if (i < 0 || j < 0 || i >= n || j >= n || i == j)
      throw InvalidInput("multiview_icp: bad pair (" + std::to_string(i) + ", " + std::to_string(j) + ")");
    if (is_valid_pose(poses[i]) && is_valid_pose(poses[j])) active.emplace_back(i, j);
  }
  std::vector<int> idx(n, -1);
  int m = 0;
  for (int v = 0; v < n; ++v)
    if (v != opt.reference && is_valid_pose(poses[v])) idx[v] = m++;
  if (active.empty() || m == 0 || !is_valid_pose(poses[opt.reference])) return 0;
  const double d_end = opt.max_distance_end > 0 ? opt.max_distance_end : opt.max_distance_start;
  const int nt = resolve_threads(opt.threads);
  std::vector<Matrix6d> Hp(active.size());
  std::vector<Vector6d> gp(active.size());
  int it = 0;
  for (; it < opt.iterations; ++it) {
    const double s = opt.iterations > 1 ? double(it) / (opt.iterations - 1) : 1.0;
    const double max_d = opt.max_distance_start * std::pow(d_end / opt.max_distance_start, s);
    const float max_d2 = float(max_d * max_d);
    const double c = max_d / 3.0;
#pragma omp parallel for schedule(dynamic) num_threads(nt)
    for (std::ptrdiff_t e = 0; e < std::ptrdiff_t(active.size()); ++e) {
      const auto [i, j] = active[e];
      Matrix6d H = Matrix6d::Zero();
      Vector6d g = Vector6d::Zero();
      const Pose Tij = se3::inverse(poses[i]) * poses[j];
      const Eigen::Matrix3d Ri = poses[i].topLeftCorner<3, 3>(), Rr = Tij.topLeftCorner<3, 3>();
      const Eigen::Vector3d ti = poses[i].topRightCorner<3, 1>(), tr = Tij.topRightCorner<3, 1>();
      const auto& tgt = *scans[i].points;
      PointN q;
      const auto& src = *scans[j].points;
      for (std::size_t k = 0; k < src.size(); k += std::size_t(std::max(1, opt.stride))) {
        const auto& p = src[k];
        const Eigen::Vector3d x = Rr * p.getVector3fMap().cast<double>() + tr;  // in frame i
        q.x = float(x.x());
        q.y = float(x.y());
        q.z = float(x.z());
        float d2;
        const int nn = scans[i].tree->nearest_within(q.data, max_d2, d2);
        if (nn < 0) continue;
        const auto& mpt = tgt[nn];
        const Eigen::Vector3d nl = mpt.getNormalVector3fMap().cast<double>();
        const double r = nl.dot(x - mpt.getVector3fMap().cast<double>());
        const Eigen::Vector3d y = Ri * x + ti, nw = Ri * nl;  // world frame
        Vector6d J;
        J.head<3>() = y.cross(nw);
        J.tail<3>() = nw;
        const double w = 1.0 / (1.0 + (r / c) * (r / c));
        H.noalias() += w * J * J.transpose();
        g.noalias() += w * r * J;
      }
      Hp[e] = H;
      gp[e] = g;
    }
    // Fixed-order reduction: deterministic for any thread count.
    Eigen::MatrixXd H = Eigen::MatrixXd::Zero(6 * m, 6 * m);
    Eigen::VectorXd g = Eigen::VectorXd::Zero(6 * m);
    for (std::size_t e = 0; e < active.size(); ++e) {
      const int a = idx[active[e].first], b = idx[active[e].second];  // dr/dxi_i = -J, dr/dxi_j = J
      if (b >= 0) {
        H.block<6, 6>(6 * b, 6 * b) += Hp[e];
        g.segment<6>(6 * b) += gp[e];
      }
      if (a >= 0) {
        H.block<6, 6>(6 * a, 6 * a) += Hp[e];
        g.segment<6>(6 * a) -= gp[e];
      }
      if (a >= 0 && b >= 0) {
        H.block<6, 6>(6 * a, 6 * b) -= Hp[e];
        H.block<6, 6>(6 * b, 6 * a) -= Hp[e];
      }
    }
    H.diagonal().array() += 1e-6 * (H.diagonal().array().abs().maxCoeff() + 1.0) * 1e-3;
    const Eigen::VectorXd delta = H.ldlt().solve(-g);
    if (!delta.allFinite()) break;
    for (int v = 0; v < n; ++v)
      if (idx[v] >= 0) poses[v] = se3::exp(delta.segment<6>(6 * idx[v])) * poses[v];
    if (delta.lpNorm<Eigen::Infinity>() < opt.convergence && s >= 1.0) break;
  }
  return it;
}

}  // namespace pcl_fuser::classical
