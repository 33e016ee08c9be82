#pragma once
// Pose synchronisation (multiview averaging) over a graph of relative poses. Pure Eigen: no PCL.
//
//   spectral_rotations : EIG-SE3-style spectral rotation averaging (closed form, weighted).
//   irls_rotations     : robust rotation averaging, IRLS on the Lie-algebra residual
//                        (Chatterjee & Govindu style) with L2 / Huber / L1 / Cauchy weights.
//   solve_translations : weighted (optionally robust) least-squares translations, given rotations.
//   synchronize        : all of the above + outlier-edge rejection + connected components +
//                        gauge fix to the reference scan.
//
// Convention (DESIGN section 1): edge (i, j) carries T_ij = T_i^-1 T_j (maps scan j into scan i),
// so R_j = R_i R_ij and t_j = t_i + R_i t_ij.
#include <string>
#include <vector>

#include "pcl_fuser/core/types.hpp"

namespace pcl_fuser::classical {

/// One measured relative pose T_ij = T_i^-1 T_j with a non-negative confidence weight.
struct RelativePose {
  int i = 0;
  int j = 0;
  Pose T_ij = Pose::Identity();
  double weight = 1.0;
  /// How well each direction of t_ij (in scan i's frame) is observed, scaled so the largest
  /// eigenvalue is 1. Identity = isotropic. A pair that only sees a floor and one wall observes
  /// little along the wall; the translation solve and the outlier test use this metric, so such
  /// an edge neither pulls scans along that direction nor gets rejected for its error there.
  Eigen::Matrix3d translation_information = Eigen::Matrix3d::Identity();
};

/// translation_information from the translation block of a point-to-plane information matrix
/// (se(3) order [w, v]: the bottom-right 3x3), normalised to a largest eigenvalue of 1 and floored
/// at min_eig so no direction is left entirely free.
Eigen::Matrix3d normalized_translation_information(const Eigen::Matrix3d& H_tt, double min_eig = 1e-3);

enum class RobustLoss { L2, Huber, L1, Cauchy };
/// "l2", "huber", "l1", "cauchy" -> RobustLoss; throws InvalidInput otherwise.
RobustLoss parse_robust_loss(const std::string& name);
/// IRLS weight of a residual r >= 0 with scale c > 0.
double robust_weight(RobustLoss loss, double r, double c);

struct SyncOptions {
  int reference = 0;
  RobustLoss loss = RobustLoss::Cauchy;  ///< L2 = plain weighted least squares
  double rotation_scale_deg = 3.0;       ///< robust kernel scale of the rotation residual
  double translation_scale = 0.05;       ///< robust kernel scale of the translation residual (m)
  bool reject_outliers = true;           ///< drop edges whose final residual exceeds the limits
  double reject_rotation_deg = 10.0;
  double reject_translation = 0.25;      ///< metres
  int max_iterations = 30;               ///< IRLS iterations (rotations and translations each)
};

struct SyncResult {
  PoseList poses;                 ///< T_reference = I; invalid_pose() for unregistered scans
  std::vector<bool> registered;
  std::vector<bool> edge_accepted;         ///< per input edge
  std::vector<double> rotation_residual_deg;  ///< per input edge, at the final poses (NaN if unplaced)
  std::vector<double> translation_residual;   ///< per input edge, metres (NaN if unplaced)
  std::vector<std::string> warnings;
};

/// Connected components of the graph over the edges with mask[e] (all edges if mask is empty).
/// Returns a label per node; labels are the smallest node index of each component.
std::vector<int> connected_components(int n, const std::vector<RelativePose>& edges,
                                      const std::vector<bool>& mask = {});

/// Spectral rotation averaging: top-3 eigenvectors of the degree-normalised 3n x 3n block matrix
/// (blocks w_ij R_ij), each 3x3 block projected to SO(3); gauge-fixed so R_reference = I.
/// Nodes not connected to the reference get NaN rotations.
std::vector<Eigen::Matrix3d> spectral_rotations(int n, const std::vector<RelativePose>& edges,
                                                int reference, const std::vector<bool>& mask = {});

/// Robust rotation averaging from an initial estimate (R_reference is kept fixed).
/// out_weights (optional) receives the final robust weight factor of each edge.
std::vector<Eigen::Matrix3d> irls_rotations(int n, const std::vector<RelativePose>& edges,
                                            const std::vector<Eigen::Matrix3d>& init,
                                            const SyncOptions& opt,
                                            const std::vector<bool>& mask = {},
                                            std::vector<double>* out_weights = nullptr);

/// Translations given rotations: min sum w_ij rho(||t_j - t_i - R_i t_ij||), t_reference = 0.
std::vector<Eigen::Vector3d> solve_translations(int n, const std::vector<RelativePose>& edges,
                                                const std::vector<Eigen::Matrix3d>& rotations,
                                                const SyncOptions& opt,
                                                const std::vector<bool>& mask = {});

/// Full synchronisation: components -> spectral init -> IRLS rotations -> translations ->
/// reject inconsistent edges -> components of the accepted graph -> re-solve.
SyncResult synchronize(int n, const std::vector<RelativePose>& edges, const SyncOptions& opt);

/// Residuals of an edge at given poses: rotation angle (deg) of R_j^T R_i R_ij and ||t_j - t_i - R_i t_ij||.
std::pair<double, double> edge_residual(const RelativePose& e, const Pose& Ti, const Pose& Tj);

}  // namespace pcl_fuser::classical
