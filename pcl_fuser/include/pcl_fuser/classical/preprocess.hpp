#pragma once
// Per-scan preprocessing for the classical pipeline: finite-point filter, voxel downsampling
// (pcl::VoxelGrid), normals (as pcl::NormalEstimation, oriented toward the sensor origin: scans
// are in their sensor frames; line-like neighbourhoods dropped), FPFH (pcl::FPFHEstimationOMP) and a global descriptor (the mean
// FPFH histogram). Everything is computed once per scan and shared by all pairs.
#include <pcl/kdtree/kdtree_flann.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>

#include <memory>
#include <vector>

#include "pcl_fuser/classical/free_space.hpp"
#include "pcl_fuser/classical/kd_tree.hpp"
#include "pcl_fuser/core/types.hpp"

namespace pcl_fuser::classical {

using PointN = pcl::PointNormal;
using CloudN = pcl::PointCloud<PointN>;
using Feature = pcl::FPFHSignature33;
using FeatureCloud = pcl::PointCloud<Feature>;

struct PreprocessOptions {
  double voxel = 0.0;            ///< leaf size in metres; must be > 0 (see auto_voxel)
  double normal_radius = 2.5;    ///< normal estimation radius, in voxels
  /// Points whose neighbourhood is line-like (middle / largest covariance eigenvalue below this)
  /// have no normal and are dropped.
  double min_surface = 0.02;
  double feature_radius = 5.0;   ///< FPFH radius, in voxels
  bool compute_features = true;  ///< false: points + normals only (ICP refinement)
  int threads = 0;               ///< <= 0: all cores
};

/// One preprocessed scan. `points` and `features` are index-aligned.
struct ScanFeatures {
  CloudN::Ptr points;                                   ///< downsampled, unit normals, sensor frame
  FeatureCloud::Ptr features;                           ///< FPFH per point (empty if not computed)
  std::shared_ptr<KdTree<PointN>> tree;                 ///< xyz search over `points` (query: point.data)
  std::shared_ptr<KdTree<Feature>> feature_tree;        ///< FPFH search over `features` (query: histogram)
  Eigen::VectorXf descriptor;                           ///< mean FPFH (33), L1-normalised
  std::shared_ptr<const RangeImage> view;               ///< nearest range per direction (free-space check)
  std::size_t input_points = 0;                         ///< finite input points
  double voxel = 0.0;
};

/// Finite points of a scan as a pcl cloud; throws InvalidInput naming the scan if none are left.
pcl::PointCloud<pcl::PointXYZ>::Ptr to_pcl(const Cloud& scan, std::size_t scan_index);

/// Scale-aware default voxel: chosen so that the median scan keeps about `target_points`
/// occupied voxels (surfaces: count ~ 1 / voxel^2), clamped to [extent/400, extent/15] with
/// extent = robust (2nd-98th percentile) bounding-box diagonal. Works for objects (mm voxels),
/// rooms (cm) and outdoor scans (dm) alike.
double auto_voxel(const std::vector<Cloud>& scans, std::size_t target_points = 5000);

ScanFeatures preprocess_scan(const Cloud& scan, std::size_t scan_index, const PreprocessOptions& opt);

/// (Re)builds `f.tree` over f.points and, where f.features is set, `f.feature_tree` over it.
void build_search_trees(ScanFeatures& f);

/// All scans: one per thread where there are at least opt.threads of them, else one after the
/// other with the PCL estimators inside on opt.threads threads (the result is the same).
std::vector<ScanFeatures> preprocess_scans(const std::vector<Cloud>& scans, const PreprocessOptions& opt);

/// out[k] = preprocess_scan(scans[k]) for each k of `which` whose out[k] has no points yet;
/// out has one entry per scan. Threads as preprocess_scans; an error names the lowest failing k.
void preprocess_missing(const std::vector<Cloud>& scans, const std::vector<int>& which, const PreprocessOptions& opt,
                        std::vector<ScanFeatures>& out);

/// Scans preprocessed at one voxel size, shared by the calls that register the same scans:
/// `scans` for ICP (no FPFH, every scan; see RefineOptions::preprocessed) and `fpfh` (with FPFH,
/// made with fpfh_options), filled scan by scan on first use. fuser+icp's RANSAC fallbacks (placement
/// rounds, free-space repairs, the check against classical-sparse) ask for the same scans again.
struct PreprocessedScans {
  double voxel = 0.0;
  std::vector<ScanFeatures> scans;
  PreprocessOptions fpfh_options;
  std::vector<ScanFeatures> fpfh;
};

/// cache.fpfh, with every scan of `needed` preprocessed with FPFH by `opt` (computed where
/// missing; a cache made with other options or for another scan count is emptied first).
const std::vector<ScanFeatures>& fpfh_features(const std::vector<Cloud>& scans, const std::vector<int>& needed,
                                               const PreprocessOptions& opt, PreprocessedScans& cache);

int resolve_threads(int threads);

}  // namespace pcl_fuser::classical
