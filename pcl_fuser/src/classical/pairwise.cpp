// Pairwise registration: FPFH mutual matching, prerejective RANSAC, point-to-plane ICP.
#include "pcl_fuser/classical/pairwise.hpp"

#include <Eigen/Cholesky>
#include <Eigen/Eigenvalues>
#include <Eigen/SVD>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <random>

#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/core/se3.hpp"

namespace pcl_fuser::classical {

std::uint64_t pair_seed(std::uint64_t seed, int i, int j) {
  // splitmix64 over (seed, i, j)
  auto mix = [](std::uint64_t z) {
    z += 0x9E3779B97F4A7C15ull;
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
  };
  return mix(mix(mix(seed) ^ static_cast<std::uint64_t>(i)) ^ (static_cast<std::uint64_t>(j) << 32));
}

std::vector<std::pair<int, int>> match_features(const ScanFeatures& target, const ScanFeatures& source,
                                                bool mutual, int min_mutual, int max_queries) {
  if (!target.features || !source.features || !target.feature_tree || !source.feature_tree)
    throw InvalidInput("match_features: scans were preprocessed without features");
  const auto& fs = *source.features;
  const auto& ft = *target.features;
  // Query subsets (deterministic strides) keep the cost bounded; the mutual check of a match
  // s -> t is done against the full source set, so it is exact for the queried points.
  auto stride_of = [&](std::size_t n) {
    return max_queries > 0 ? std::max<std::size_t>(1, (n + max_queries - 1) / max_queries) : std::size_t(1);
  };
  const std::size_t ss = stride_of(fs.size()), st = stride_of(ft.size());
  std::vector<int> idx(1);
  std::vector<float> d2(1);
  auto nn = [&](const KdTree<Feature>& tree, const Feature& f) {
    return tree.nearestKSearch(f.histogram, 1, idx, d2) == 1 ? idx[0] : -1;
  };
  std::vector<std::pair<int, int>> fwd, bwd;  // (source, target)
  for (std::size_t s = 0; s < fs.size(); s += ss)
    if (const int t = nn(*target.feature_tree, fs[s]); t >= 0) fwd.emplace_back(int(s), t);
  for (std::size_t t = 0; t < ft.size(); t += st)
    if (const int s = nn(*source.feature_tree, ft[t]); s >= 0) bwd.emplace_back(s, int(t));
  std::vector<std::pair<int, int>> out;
  if (mutual) {
    for (const auto& [s, t] : fwd)
      if (nn(*source.feature_tree, ft[t]) == s) out.emplace_back(s, t);
    if (int(out.size()) >= min_mutual) return out;
  }
  // One-way matches in both directions (deduplicated, deterministic order).
  out = fwd;
  std::sort(fwd.begin(), fwd.end());
  for (const auto& m : bwd)
    if (!std::binary_search(fwd.begin(), fwd.end(), m)) out.push_back(m);
  return out;
}

Pose kabsch(const std::vector<Eigen::Vector3d>& source, const std::vector<Eigen::Vector3d>& target) {
  const std::size_t n = source.size();
  if (n < 3 || target.size() != n) return invalid_pose();
  Eigen::Vector3d ms = Eigen::Vector3d::Zero(), mt = Eigen::Vector3d::Zero();
  for (std::size_t k = 0; k < n; ++k) {
    ms += source[k];
    mt += target[k];
  }
  ms /= double(n);
  mt /= double(n);
  Eigen::Matrix3d C = Eigen::Matrix3d::Zero();
  for (std::size_t k = 0; k < n; ++k) C += (target[k] - mt) * (source[k] - ms).transpose();
  const Eigen::Matrix3d R = se3::project_to_rotation(C);
  return se3::make_pose(R, mt - R * ms);
}

RansacResult ransac_rigid(const std::vector<Eigen::Vector3d>& source,
                          const std::vector<Eigen::Vector3d>& target, const RansacOptions& opt,
                          std::uint64_t seed) {
  RansacResult best;
  const int n = static_cast<int>(source.size());
  best.correspondences = n;
  if (n < 3 || target.size() != source.size()) return best;
  if (!(opt.inlier_distance > 0)) throw InvalidInput("ransac_rigid: inlier_distance must be > 0");
  const double tau2 = opt.inlier_distance * opt.inlier_distance;
  const double sim = opt.edge_similarity;
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> pick(0, n - 1);
  auto count_inliers = [&](const Pose& T) {
    const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
    const Eigen::Vector3d t = T.topRightCorner<3, 1>();
    int c = 0;
    for (int k = 0; k < n; ++k) c += (R * source[k] + t - target[k]).squaredNorm() < tau2;
    return c;
  };
  const double log_fail = std::log(std::max(1e-12, 1.0 - opt.confidence));
  long needed = opt.max_iterations;
  int it = 0;
  std::vector<Eigen::Vector3d> ss(3), tt(3);
  for (; it < opt.max_iterations && it < needed; ++it) {
    int a[3];
    a[0] = pick(rng);
    do a[1] = pick(rng); while (a[1] == a[0]);
    do a[2] = pick(rng); while (a[2] == a[0] || a[2] == a[1]);
    bool ok = true;
    for (int p = 0; p < 3 && ok; ++p) {
      const int u = a[p], v = a[(p + 1) % 3];
      const double ls = (source[u] - source[v]).norm(), lt = (target[u] - target[v]).norm();
      if (ls < opt.min_edge || lt < opt.min_edge || std::min(ls, lt) < sim * std::max(ls, lt)) ok = false;
    }
    if (!ok) continue;
    for (int p = 0; p < 3; ++p) {
      ss[p] = source[a[p]];
      tt[p] = target[a[p]];
    }
    const Pose T = kabsch(ss, tt);
    if (!T.allFinite()) continue;
    // The 3 samples themselves must fit (rejects reflections / inconsistent triangles).
    bool fits = true;
    for (int p = 0; p < 3; ++p)
      fits = fits && (T.topLeftCorner<3, 3>() * ss[p] + T.topRightCorner<3, 1>() - tt[p]).squaredNorm() < tau2;
    if (!fits) continue;
    const int c = count_inliers(T);
    if (c > best.inliers) {
      best.inliers = c;
      best.T = T;
      const double w = double(c) / n;
      const double denom = std::log(std::max(1e-300, 1.0 - w * w * w));
      if (denom < 0) needed = std::min<long>(opt.max_iterations, long(std::ceil(log_fail / denom)));
    }
  }
  best.iterations = it;
  if (best.inliers < 3) return best;
  // Local optimisation: refit on the inliers a few times.
  for (int round = 0; round < 3; ++round) {
    std::vector<Eigen::Vector3d> si, ti;
    const Eigen::Matrix3d R = best.T.topLeftCorner<3, 3>();
    const Eigen::Vector3d t = best.T.topRightCorner<3, 1>();
    for (int k = 0; k < n; ++k)
      if ((R * source[k] + t - target[k]).squaredNorm() < tau2) {
        si.push_back(source[k]);
        ti.push_back(target[k]);
      }
    const Pose T = kabsch(si, ti);
    if (!T.allFinite()) break;
    const int c = count_inliers(T);
    if (c < best.inliers) break;
    best.T = T;
    best.inliers = c;
  }
  best.valid = true;
  return best;
}

namespace {

struct Accum {
  Matrix6d H = Matrix6d::Zero();
  Vector6d g = Vector6d::Zero();
  double sq = 0.0;
  int count = 0;
  Eigen::Vector3d sum_x = Eigen::Vector3d::Zero();  ///< of the moved source points (centroid)
  double sum_xx = 0.0;                              ///< of their squared norms (spread)
};

/// One linearisation of point-to-plane ICP at T; weights: Cauchy with scale c (0 = unweighted).
/// normal_cos > 0 drops pairs whose normals disagree by more than acos(normal_cos).
Accum linearise(const ScanFeatures& target, const ScanFeatures& source, const Pose& T, double max_d,
                int stride, double c, double normal_cos = 0.0) {
  Accum acc;
  const auto& tgt = *target.points;
  const auto& src = *source.points;
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = T.topRightCorner<3, 1>();
  const float max_d2 = float(max_d * max_d);
  float d2;
  PointN q;
  for (std::size_t k = 0; k < src.size(); k += std::max(1, stride)) {
    const Eigen::Vector3d x = R * src[k].getVector3fMap().cast<double>() + t;
    q.x = float(x.x());
    q.y = float(x.y());
    q.z = float(x.z());
    const int idx = target.tree->nearest_within(q.data, max_d2, d2);
    if (idx < 0) continue;
    const auto& m = tgt[idx];
    const Eigen::Vector3d n = m.getNormalVector3fMap().cast<double>();
    if (normal_cos > 0 &&
        std::abs(n.dot(R * src[k].getNormalVector3fMap().cast<double>())) < normal_cos)
      continue;
    const double r = n.dot(x - m.getVector3fMap().cast<double>());
    Vector6d J;
    J.head<3>() = x.cross(n);
    J.tail<3>() = n;
    const double w = c > 0 ? 1.0 / (1.0 + (r / c) * (r / c)) : 1.0;
    acc.H.noalias() += w * J * J.transpose();
    acc.g.noalias() += w * r * J;
    acc.sq += r * r;
    acc.sum_x += x;
    acc.sum_xx += x.squaredNorm();
    ++acc.count;
  }
  return acc;
}

/// Gauss-Newton step restricted to the well-observed directions of H (eigen-decomposition,
/// components with eigenvalue < ratio x max are zeroed) instead of letting noise slide the pose
/// along an unobserved direction. The eigenvalues are compared in coordinates that do not depend
/// on where the scan frame's origin is: the rotation is taken about the correspondences' centroid
/// c and measured as arc length at kDegeneracyArm x their RMS spread L. About the origin, rotation
/// eigenvalues grow with the squared distance of the scene, so a scene 80 m from it had every
/// translation frozen at its initial value. At 1 x L, translations that a small indoor overlap
/// observes weakly were freed and slid to wrong minima (tens of centimetres on the bundled
/// synthetic room from a FUSER layout); 3 x L keeps them frozen as about the sensor origin there.
constexpr double kDegeneracyArm = 3.0;

Vector6d degeneracy_aware_step(const Accum& acc, double ratio) {
  const double n = std::max(1, acc.count);
  const Eigen::Vector3d c = acc.sum_x / n;
  const double arm = kDegeneracyArm * std::sqrt(std::max(1e-12, acc.sum_xx / n - c.squaredNorm()));
  // xi = A y with y = (w', v'): w = w' / arm, v = c x w + v' (rotation about c).
  Matrix6d A = Matrix6d::Identity();
  A.topLeftCorner<3, 3>() /= arm;
  A.bottomLeftCorner<3, 3>() = se3::hat(c) / arm;
  const Matrix6d H = A.transpose() * acc.H * A;
  const Vector6d g = A.transpose() * acc.g;
  const Eigen::SelfAdjointEigenSolver<Matrix6d> es(H);
  const Vector6d lam = es.eigenvalues();
  const double lmax = lam.maxCoeff();
  if (!(lmax > 0)) return Vector6d::Zero();
  const Vector6d b = es.eigenvectors().transpose() * (-g);
  Vector6d y = Vector6d::Zero();
  for (int k = 0; k < 6; ++k)
    if (lam[k] > std::max(ratio, 1e-12) * lmax) y[k] = b[k] / lam[k];
  return A * (es.eigenvectors() * y);
}

}  // namespace

IcpResult icp_point_to_plane(const ScanFeatures& target, const ScanFeatures& source, const Pose& init,
                             const IcpOptions& opt) {
  IcpResult res;
  res.T = init;
  if (!init.allFinite()) return res;
  for (const auto& [max_d, stride] : opt.stages) {
    for (int it = 0; it < opt.iterations_per_stage; ++it) {
      const Accum acc = linearise(target, source, res.T, max_d, stride, max_d / 3.0, opt.normal_cos);
      if (acc.count < 6) break;
      const Vector6d delta = degeneracy_aware_step(acc, opt.degeneracy_ratio);
      if (!delta.allFinite()) break;
      res.T = se3::exp(delta) * res.T;
      if (delta.norm() < opt.convergence) break;
    }
  }
  const double final_d = opt.stages.empty() ? 0.0 : opt.stages.back().first;
  const Accum acc = linearise(target, source, res.T, final_d, 1, 0.0);
  res.correspondences = acc.count;
  res.rmse = acc.count ? std::sqrt(acc.sq / acc.count) : 0.0;
  res.valid = acc.count >= 6 && res.T.allFinite();
  return res;
}

double overlap_fitness(const ScanFeatures& target, const ScanFeatures& source, const Pose& T,
                       double max_distance, double normal_cos) {
  const auto& tgt = *target.points;
  const auto& src = *source.points;
  if (src.empty()) return 0.0;
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = T.topRightCorner<3, 1>();
  const float max_d2 = float(max_distance * max_distance);
  float d2;
  PointN q;
  std::size_t good = 0;
  for (const auto& p : src) {
    const Eigen::Vector3d x = R * p.getVector3fMap().cast<double>() + t;
    q.x = float(x.x());
    q.y = float(x.y());
    q.z = float(x.z());
    const int idx = target.tree->nearest_within(q.data, max_d2, d2);
    if (idx < 0) continue;
    const Eigen::Vector3d n = R * p.getNormalVector3fMap().cast<double>();
    if (std::abs(n.dot(tgt[idx].getNormalVector3fMap().cast<double>())) >= normal_cos) ++good;
  }
  return double(good) / double(src.size());
}

Matrix6d information_matrix(const ScanFeatures& target, const ScanFeatures& source, const Pose& T,
                            double max_distance, int* count, double* rmse) {
  const Accum acc = linearise(target, source, T, max_distance, 1, 0.0);
  if (count) *count = acc.count;
  if (rmse) *rmse = acc.count ? std::sqrt(acc.sq / acc.count) : 0.0;
  return acc.H;
}

PairResult register_pair(const ScanFeatures& target, const ScanFeatures& source, int i, int j,
                         const PairwiseOptions& opt, std::uint64_t seed) {
  if (!(opt.voxel > 0)) throw InvalidInput("register_pair: voxel must be > 0");
  PairResult out;
  out.i = i;
  out.j = j;
  using Clock = std::chrono::steady_clock;
  auto since = [](Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); };
  auto t0 = Clock::now();
  const auto corr = match_features(target, source, opt.mutual, opt.min_mutual, opt.max_match_points);
  out.seconds_match = since(t0);
  t0 = Clock::now();
  out.correspondences = static_cast<int>(corr.size());
  std::vector<Eigen::Vector3d> s, t;
  s.reserve(corr.size());
  t.reserve(corr.size());
  for (const auto& [a, b] : corr) {
    s.push_back((*source.points)[a].getVector3fMap().cast<double>());
    t.push_back((*target.points)[b].getVector3fMap().cast<double>());
  }
  RansacOptions ro = opt.ransac;
  if (!(ro.inlier_distance > 0)) ro.inlier_distance = 1.5 * opt.voxel;
  if (!(ro.min_edge > 0)) ro.min_edge = 2.0 * opt.voxel;
  const RansacResult rr = ransac_rigid(s, t, ro, seed);
  out.ransac_inliers = rr.inliers;
  out.seconds_ransac = since(t0);
  t0 = Clock::now();
  if (!rr.valid || rr.inliers < opt.min_inliers) return out;
  IcpOptions io;
  io.iterations_per_stage = opt.icp_iterations;
  io.stages = {{opt.icp_coarse * opt.voxel, 4}, {opt.icp_fine * opt.voxel, 2}};
  io.convergence = 1e-5;
  const IcpResult ir = icp_point_to_plane(target, source, rr.T, io);
  if (!ir.valid) return out;
  out.T_ij = ir.T;
  out.rmse = ir.rmse;
  const double fd = opt.fitness_distance * opt.voxel;
  out.fitness = overlap_fitness(target, source, ir.T, fd, opt.fitness_normal_cos);
  out.fitness_i = overlap_fitness(source, target, se3::inverse(ir.T), fd, opt.fitness_normal_cos);
  out.score = std::max(out.fitness, out.fitness_i);
  out.information = information_matrix(target, source, ir.T, fd);
  if (target.view && source.view)
    out.free_space_violation =
        pair_free_space_violation(*target.view, *target.points, *source.view, *source.points, ir.T, opt.voxel);
  out.valid = true;
  out.seconds_icp = since(t0);
  return out;
}

}  // namespace pcl_fuser::classical
