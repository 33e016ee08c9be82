// Voxel downsampling, normals, FPFH and the global scan descriptor.
#include "pcl_fuser/classical/preprocess.hpp"

#include <omp.h>
#include <pcl/common/common.h>
#include <pcl/features/fpfh_omp.h>
#include <pcl/filters/voxel_grid.h>

#include <Eigen/Eigenvalues>

#include <algorithm>
#include <cmath>
#include <exception>
#include <limits>
#include <numeric>
#include <stdexcept>
#include <unordered_set>

#include "pcl_fuser/classical/serial_kd_search.hpp"
#include "pcl_fuser/core/error.hpp"

namespace pcl_fuser::classical {

int resolve_threads(int threads) { return threads > 0 ? threads : std::max(1, omp_get_max_threads()); }

pcl::PointCloud<pcl::PointXYZ>::Ptr to_pcl(const Cloud& scan, std::size_t scan_index) {
  pcl::PointCloud<pcl::PointXYZ>::Ptr out(new pcl::PointCloud<pcl::PointXYZ>);
  out->reserve(scan.size());
  for (const auto& p : scan)
    if (p.allFinite()) out->push_back(pcl::PointXYZ(p.x(), p.y(), p.z()));
  if (out->empty())
    throw InvalidInput("scan " + std::to_string(scan_index) + " has no finite points");
  out->width = static_cast<std::uint32_t>(out->size());
  out->height = 1;
  out->is_dense = true;
  return out;
}

namespace {

/// Robust extent: diagonal of the 2nd-98th percentile box of (a subsample of) the finite points.
double robust_diagonal(const Cloud& scan) {
  std::vector<float> c[3];
  const std::size_t step = std::max<std::size_t>(1, scan.size() / 20000);
  for (std::size_t k = 0; k < scan.size(); k += step)
    if (scan[k].allFinite())
      for (int a = 0; a < 3; ++a) c[a].push_back(scan[k][a]);
  if (c[0].size() < 2) return 0.0;
  double d2 = 0.0;
  for (int a = 0; a < 3; ++a) {
    auto& v = c[a];
    const std::size_t lo = v.size() * 2 / 100, hi = std::min(v.size() - 1, v.size() * 98 / 100);
    std::nth_element(v.begin(), v.begin() + lo, v.end());
    const float vlo = v[lo];
    std::nth_element(v.begin(), v.begin() + hi, v.end());
    d2 += std::pow(double(v[hi]) - vlo, 2);
  }
  return std::sqrt(d2);
}

std::size_t occupied_voxels(const Cloud& scan, double voxel) {
  std::unordered_set<std::uint64_t> cells;
  cells.reserve(scan.size() / 4 + 16);
  for (const auto& p : scan) {
    if (!p.allFinite()) continue;
    const auto key = [&](int a) {
      return static_cast<std::uint64_t>(static_cast<std::int64_t>(std::floor(p[a] / voxel)) & 0x1FFFFF);
    };
    cells.insert(key(0) | (key(1) << 21) | (key(2) << 42));
  }
  return cells.size();
}

/// Unit normal (towards the sensor origin) and curvature of each point from the covariance of its
/// radius neighbourhood, as pcl::NormalEstimation, but NaN where the neighbourhood is not a
/// surface: when its middle eigenvalue is below min_surface x the largest, the points lie on a
/// line (one LiDAR ring on the far ground, a thin pole, a depth edge) and the smallest eigenvector
/// is any direction around it; such normals tilted point-to-plane ICP by tenths of a degree.
/// Covariances are accumulated in double about the query point (coordinates of 100 m lose the
/// centimetre spread in float).
pcl::PointCloud<pcl::Normal> surface_normals(const pcl::PointCloud<pcl::PointXYZ>::Ptr& cloud, double radius,
                                             double min_surface, int threads) {
  SerialKdSearch<pcl::PointXYZ> search(false);
  search.setInputCloud(cloud);
  pcl::PointCloud<pcl::Normal> normals;
  normals.resize(cloud->size());
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const long n = static_cast<long>(cloud->size());
#pragma omp parallel num_threads(threads)
  {
    pcl::Indices idx;  // per thread, reused across its points
    std::vector<float> d2;
#pragma omp for schedule(dynamic, 256)
    for (long k = 0; k < n; ++k) {
      pcl::Normal& out = normals[k];
      out.normal_x = out.normal_y = out.normal_z = out.curvature = nan;
      const pcl::PointXYZ& q = (*cloud)[k];
      if (search.radiusSearch(q, radius, idx, d2) < 3) continue;
      const Eigen::Vector3d o = q.getVector3fMap().cast<double>();
      Eigen::Vector3d sum = Eigen::Vector3d::Zero();
      Eigen::Matrix3d sxx = Eigen::Matrix3d::Zero();
      for (const auto i : idx) {
        const Eigen::Vector3d d = (*cloud)[i].getVector3fMap().cast<double>() - o;
        sum += d;
        sxx.noalias() += d * d.transpose();
      }
      const double m = double(idx.size());
      const Eigen::Vector3d mean = sum / m;
      const Eigen::Matrix3d cov = sxx / m - mean * mean.transpose();
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(cov);
      const Eigen::Vector3d lam = es.eigenvalues().cwiseMax(0.0);  // ascending
      if (!(lam[2] > 0) || lam[1] < min_surface * lam[2]) continue;
      Eigen::Vector3d nn = es.eigenvectors().col(0);
      if (nn.dot(-o) < 0) nn = -nn;  // towards the sensor at the scan-frame origin
      out.normal_x = float(nn.x());
      out.normal_y = float(nn.y());
      out.normal_z = float(nn.z());
      out.curvature = float(lam[0] / lam.sum());
    }
  }
  return normals;
}

}  // namespace

double auto_voxel(const std::vector<Cloud>& scans, std::size_t target_points) {
  if (scans.empty()) throw InvalidInput("auto_voxel: no scans");
  std::vector<std::pair<std::size_t, std::size_t>> sizes;  // (size, index)
  std::vector<double> diags;
  for (std::size_t k = 0; k < scans.size(); ++k) {
    sizes.emplace_back(scans[k].size(), k);
    const double d = robust_diagonal(scans[k]);
    if (d > 0) diags.push_back(d);
  }
  if (diags.empty()) throw InvalidInput("auto_voxel: scans have no spatial extent (fewer than 2 finite points)");
  std::nth_element(diags.begin(), diags.begin() + diags.size() / 2, diags.end());
  const double extent = diags[diags.size() / 2];
  std::sort(sizes.begin(), sizes.end());
  const Cloud& median_scan = scans[sizes[sizes.size() / 2].second];
  const double lo = extent / 400.0, hi = extent / 15.0;
  double v = extent / 80.0;
  for (int it = 0; it < 5; ++it) {
    const std::size_t count = std::max<std::size_t>(1, occupied_voxels(median_scan, v));
    const double f = std::sqrt(double(count) / double(std::max<std::size_t>(1, target_points)));
    v = std::clamp(v * f, lo, hi);
    if (std::abs(f - 1.0) < 0.05) break;
  }
  // Round to 2 significant digits so the value is stable and readable.
  const double mag = std::pow(10.0, std::floor(std::log10(v)) - 1);
  return std::max(mag, std::round(v / mag) * mag);
}

ScanFeatures preprocess_scan(const Cloud& scan, std::size_t scan_index, const PreprocessOptions& opt) {
  if (!(opt.voxel > 0.0) || !std::isfinite(opt.voxel))
    throw InvalidInput("preprocess: voxel size must be positive and finite");
  const int threads = resolve_threads(opt.threads);
  auto raw = to_pcl(scan, scan_index);
  ScanFeatures out;
  out.input_points = raw->size();
  out.voxel = opt.voxel;

  // pcl::VoxelGrid indexes voxels with 32-bit integers: refuse instead of silently skipping.
  Eigen::Vector4f mn, mx;
  pcl::getMinMax3D(*raw, mn, mx);
  const double cells = (std::floor((mx[0] - mn[0]) / opt.voxel) + 1) *
                       (std::floor((mx[1] - mn[1]) / opt.voxel) + 1) *
                       (std::floor((mx[2] - mn[2]) / opt.voxel) + 1);
  if (cells > double(std::numeric_limits<std::int32_t>::max()))
    throw InvalidInput("scan " + std::to_string(scan_index) + ": voxel " + std::to_string(opt.voxel) +
                       " m is too small for its extent (" + std::to_string((mx - mn).head<3>().norm()) +
                       " m); use a larger voxel");
  pcl::PointCloud<pcl::PointXYZ>::Ptr down(new pcl::PointCloud<pcl::PointXYZ>);
  pcl::VoxelGrid<pcl::PointXYZ> grid;
  grid.setInputCloud(raw);
  grid.setLeafSize(float(opt.voxel), float(opt.voxel), float(opt.voxel));
  grid.filter(*down);

  const auto normals = surface_normals(down, opt.normal_radius * opt.voxel, opt.min_surface, threads);

  // Keep points with a valid normal.
  pcl::PointCloud<pcl::PointXYZ>::Ptr kept(new pcl::PointCloud<pcl::PointXYZ>);
  out.points.reset(new CloudN);
  for (std::size_t k = 0; k < down->size(); ++k) {
    const auto& n = normals[k];
    if (!std::isfinite(n.normal_x) || !std::isfinite(n.normal_y) || !std::isfinite(n.normal_z)) continue;
    PointN p;
    p.x = (*down)[k].x;
    p.y = (*down)[k].y;
    p.z = (*down)[k].z;
    Eigen::Vector3f nn(n.normal_x, n.normal_y, n.normal_z);
    if (nn.norm() < 1e-6f) continue;
    nn.normalize();
    p.normal_x = nn.x();
    p.normal_y = nn.y();
    p.normal_z = nn.z();
    p.curvature = n.curvature;
    out.points->push_back(p);
    kept->push_back((*down)[k]);
  }
  if (out.points->size() < 10)
    throw InvalidInput("scan " + std::to_string(scan_index) + " has only " +
                       std::to_string(out.points->size()) + " points with normals at voxel " +
                       std::to_string(opt.voxel) + " m (need >= 10); use a smaller voxel");

  if (opt.compute_features) {
    FeatureCloud fpfh;
    pcl::FPFHEstimationOMP<PointN, PointN, Feature> fe(static_cast<unsigned>(threads));
    auto fsearch = std::make_shared<SerialKdSearch<PointN>>();
    fe.setInputCloud(out.points);
    fe.setInputNormals(out.points);
    fe.setSearchMethod(fsearch);
    fe.setRadiusSearch(opt.feature_radius * opt.voxel);
    fe.compute(fpfh);
    // Drop points whose histogram is not finite (isolated points).
    CloudN::Ptr pts(new CloudN);
    out.features.reset(new FeatureCloud);
    for (std::size_t k = 0; k < fpfh.size(); ++k) {
      bool ok = true;
      float sum = 0.f;
      for (float h : fpfh[k].histogram) {
        ok = ok && std::isfinite(h);
        sum += h;
      }
      if (!ok || sum <= 0.f) continue;
      pts->push_back((*out.points)[k]);
      out.features->push_back(fpfh[k]);
    }
    out.points = pts;
    if (out.points->size() < 10)
      throw InvalidInput("scan " + std::to_string(scan_index) + " has fewer than 10 points with features");
    out.descriptor = Eigen::VectorXf::Zero(33);
    for (const auto& f : *out.features)
      out.descriptor += Eigen::Map<const Eigen::Matrix<float, 33, 1>>(f.histogram);
    out.descriptor /= std::max(1e-12f, out.descriptor.sum());
  }
  out.points->width = static_cast<std::uint32_t>(out.points->size());
  out.points->height = 1;
  out.view = std::make_shared<const RangeImage>(*out.points);
  build_search_trees(out);
  return out;
}

void build_search_trees(ScanFeatures& f) {
  f.tree = std::make_shared<KdTree<PointN>>(*f.points, 3, [](const PointN& p, float* o) {
    o[0] = p.x;
    o[1] = p.y;
    o[2] = p.z;
  });
  if (f.features)
    f.feature_tree = std::make_shared<KdTree<Feature>>(*f.features, 33, [](const Feature& h, float* o) {
      std::copy(h.histogram, h.histogram + 33, o);
    });
}

std::vector<ScanFeatures> preprocess_scans(const std::vector<Cloud>& scans, const PreprocessOptions& opt) {
  std::vector<int> all(scans.size());
  std::iota(all.begin(), all.end(), 0);
  std::vector<ScanFeatures> out(scans.size());
  preprocess_missing(scans, all, opt, out);
  return out;
}

void preprocess_missing(const std::vector<Cloud>& scans, const std::vector<int>& which, const PreprocessOptions& opt,
                        std::vector<ScanFeatures>& out) {
  std::vector<int> todo;
  for (int k : which)
    if (!out[k].points) todo.push_back(k);
  std::sort(todo.begin(), todo.end());
  todo.erase(std::unique(todo.begin(), todo.end()), todo.end());
  // Scans in parallel when there are enough of them: the voxel grid and the k-d tree builds are
  // serial, so threads inside one scan leave cores idle. Each scan's result does not depend on
  // the thread count.
  const int threads = resolve_threads(opt.threads);
  const std::ptrdiff_t n = static_cast<std::ptrdiff_t>(todo.size());
  if (n < threads) {
    for (int k : todo) out[k] = preprocess_scan(scans[k], static_cast<std::size_t>(k), opt);
    return;
  }
  PreprocessOptions one = opt;
  one.threads = 1;
  std::vector<ScanFeatures> done(todo.size());
  std::vector<std::exception_ptr> errors(todo.size());
#pragma omp parallel for schedule(dynamic) num_threads(threads)
  for (std::ptrdiff_t q = 0; q < n; ++q) {
    try {
      done[q] = preprocess_scan(scans[todo[q]], static_cast<std::size_t>(todo[q]), one);
    } catch (...) {
      errors[q] = std::current_exception();
    }
  }
  for (const auto& e : errors)
    if (e) std::rethrow_exception(e);  // the first failing scan, as in the serial loop
  for (std::ptrdiff_t q = 0; q < n; ++q) out[todo[q]] = std::move(done[q]);
}

const std::vector<ScanFeatures>& fpfh_features(const std::vector<Cloud>& scans, const std::vector<int>& needed,
                                               const PreprocessOptions& opt, PreprocessedScans& cache) {
  if (!opt.compute_features) throw std::logic_error("fpfh_features: PreprocessOptions::compute_features is off");
  const PreprocessOptions& was = cache.fpfh_options;
  if (was.voxel != opt.voxel || was.normal_radius != opt.normal_radius || was.min_surface != opt.min_surface ||
      was.feature_radius != opt.feature_radius || cache.fpfh.size() != scans.size()) {
    cache.fpfh.assign(scans.size(), ScanFeatures());
    cache.fpfh_options = opt;
  }
  preprocess_missing(scans, needed, opt, cache.fpfh);
  return cache.fpfh;
}

}  // namespace pcl_fuser::classical
