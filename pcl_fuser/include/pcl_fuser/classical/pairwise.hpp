#pragma once
// Pairwise registration: FPFH matching (mutual nearest neighbours, FLANN KD-tree), a seeded
// RANSAC on the correspondences with edge-length prerejection, point-to-plane ICP refinement,
// an overlap score and the point-to-plane information matrix.
//
// All poses here are T_ij = T_{i<-j}: they map points of the source scan j into the target scan i.
#include <cstdint>
#include <utility>
#include <vector>

#include "pcl_fuser/classical/preprocess.hpp"

namespace pcl_fuser::classical {

struct RansacOptions {
  int max_iterations = 100000;    ///< hypotheses (prerejected ones included)
  double confidence = 0.9995;     ///< adaptive stop
  double inlier_distance = 0.0;   ///< metres (required > 0)
  double edge_similarity = 0.9;   ///< prerejection: min/max of corresponding edge lengths
  double min_edge = 0.0;          ///< prerejection: sample edges shorter than this are degenerate (m)
};

struct RansacResult {
  Pose T = Pose::Identity();
  int inliers = 0;
  int correspondences = 0;
  int iterations = 0;
  bool valid = false;
};

struct IcpOptions {
  /// Coarse-to-fine: one stage per entry (max correspondence distance in metres, source stride).
  std::vector<std::pair<double, int>> stages;
  int iterations_per_stage = 15;
  double convergence = 1e-6;  ///< stop a stage when the update (rad / m) is below
  /// Correspondences whose normals (source normal rotated into the target) differ by more than
  /// acos(normal_cos) are dropped: at coarse distances they pair walls with floors.
  double normal_cos = 0.5;
  /// Directions of the 6-DoF update whose Hessian eigenvalue is below degeneracy_ratio x the
  /// largest are left at the initial value (a corridor or a floor does not observe sliding).
  /// Compared with rotations about the correspondences' centroid, as arc length at 3x their RMS
  /// spread, so the test does not depend on how far the scene is from the scan frame's origin.
  double degeneracy_ratio = 1e-2;
};

struct IcpResult {
  Pose T = Pose::Identity();
  int correspondences = 0;    ///< at the last stage
  double rmse = 0.0;          ///< point-to-plane RMSE of those correspondences
  bool valid = false;         ///< enough correspondences and finite
};

struct PairwiseOptions {
  double voxel = 0.0;                 ///< required > 0; distances below are in voxels
  bool mutual = true;                 ///< mutual NN filter (falls back to one-way if too few)
  int min_mutual = 60;
  int max_match_points = 4000;        ///< feature queries per direction (stride subset)
  RansacOptions ransac;               ///< inlier_distance/min_edge 0 -> 1.5 / 2 voxels
  double icp_coarse = 3.0;            ///< ICP stages: coarse distance (voxels) ...
  double icp_fine = 1.5;              ///< ... down to the fine distance (voxels)
  int icp_iterations = 15;
  double fitness_distance = 1.5;      ///< overlap score: neighbour within this (voxels) ...
  double fitness_normal_cos = 0.7;    ///< ... and |n_a . n_b| above this
  int min_inliers = 8;                ///< RANSAC inliers needed for a valid pair
};

/// Result of one pair (i = target, j = source).
struct PairResult {
  int i = 0, j = 0;
  Pose T_ij = Pose::Identity();
  bool valid = false;
  double fitness = 0.0;    ///< fraction of scan j points with a consistent neighbour in scan i
  double fitness_i = 0.0;  ///< the same for scan i points in scan j
  double score = 0.0;      ///< max(fitness, fitness_i): edge quality in [0, 1]
  double rmse = 0.0;
  double free_space_violation = 0.0;  ///< see pair_free_space_violation
  int ransac_inliers = 0;
  int correspondences = 0;  ///< feature correspondences fed to RANSAC
  Matrix6d information = Matrix6d::Zero();
  double seconds_match = 0.0, seconds_ransac = 0.0, seconds_icp = 0.0;  ///< diagnostics
};

/// Feature correspondences (source index, target index).
/// At most max_queries (<= 0: all) feature queries per direction (deterministic stride).
std::vector<std::pair<int, int>> match_features(const ScanFeatures& target, const ScanFeatures& source,
                                                bool mutual, int min_mutual, int max_queries = 0);

/// Seeded RANSAC for T with target_k ~ T source_k; 3-point samples, edge-length prerejection.
RansacResult ransac_rigid(const std::vector<Eigen::Vector3d>& source,
                          const std::vector<Eigen::Vector3d>& target, const RansacOptions& opt,
                          std::uint64_t seed);

/// Least-squares rigid transform (Kabsch) with target ~ T source.
Pose kabsch(const std::vector<Eigen::Vector3d>& source, const std::vector<Eigen::Vector3d>& target);

/// Point-to-plane ICP of source (moved by T) onto target, Cauchy-weighted, coarse-to-fine.
IcpResult icp_point_to_plane(const ScanFeatures& target, const ScanFeatures& source, const Pose& init,
                             const IcpOptions& opt);

/// Fraction of source points that, moved by T, have a target neighbour within max_distance whose
/// normal agrees (|cos| >= normal_cos).
double overlap_fitness(const ScanFeatures& target, const ScanFeatures& source, const Pose& T,
                       double max_distance, double normal_cos);

/// Point-to-plane Gauss-Newton Hessian sum J^T J, J = [x x n, n] ([w, v] order, left
/// perturbation of T_ij in the target frame), over the correspondences within max_distance.
/// Also returns the correspondence count and RMSE.
Matrix6d information_matrix(const ScanFeatures& target, const ScanFeatures& source, const Pose& T,
                            double max_distance, int* count = nullptr, double* rmse = nullptr);

/// Full pairwise registration of source j onto target i. Deterministic for a given seed.
PairResult register_pair(const ScanFeatures& target, const ScanFeatures& source, int i, int j,
                         const PairwiseOptions& opt, std::uint64_t seed);

/// Per-pair seed derived from the user seed and the pair (independent of scheduling).
std::uint64_t pair_seed(std::uint64_t seed, int i, int j);

}  // namespace pcl_fuser::classical
