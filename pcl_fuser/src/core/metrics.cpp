// Registration metrics; definitions in metrics.hpp.
#include "pcl_fuser/core/metrics.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <unordered_map>

#include "pcl_fuser/core/io_util.hpp"
#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/core/se3.hpp"

namespace pcl_fuser {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::uint64_t cell_key(const Eigen::Vector3d& p, double inv_cell) {
  const auto c = [&](double x) {
    const double f = std::floor(x * inv_cell);
    const double lim = (1 << 20) - 1;
    return static_cast<std::uint64_t>(static_cast<std::int64_t>(std::clamp(f, -lim, lim)) + (1 << 20)) & 0x1FFFFF;
  };
  return c(p.x()) | (c(p.y()) << 21) | (c(p.z()) << 42);
}

std::vector<Eigen::Vector3d> place(const Cloud& cloud, const Pose& T) {
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = T.topRightCorner<3, 1>();
  std::vector<Eigen::Vector3d> out;
  out.reserve(cloud.size());
  for (const auto& p : cloud) {
    if (!p.allFinite()) continue;
    out.push_back(R * p.cast<double>() + t);
  }
  return out;
}

std::vector<Eigen::Vector3d> voxel_centroids(const std::vector<Eigen::Vector3d>& pts, double voxel) {
  std::unordered_map<std::uint64_t, std::pair<Eigen::Vector3d, int>> cells;
  cells.reserve(pts.size() / 4 + 16);
  const double inv = 1.0 / voxel;
  for (const auto& p : pts) {
    auto& c = cells.try_emplace(cell_key(p, inv), Eigen::Vector3d::Zero(), 0).first->second;
    c.first += p;
    c.second += 1;
  }
  std::vector<std::pair<std::uint64_t, Eigen::Vector3d>> tmp;
  tmp.reserve(cells.size());
  for (const auto& [k, c] : cells) tmp.emplace_back(k, c.first / c.second);
  std::sort(tmp.begin(), tmp.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<Eigen::Vector3d> out;
  out.reserve(tmp.size());
  for (auto& kv : tmp) out.push_back(kv.second);
  return out;
}

// Points bucketed by cells of size `cell`; radius queries up to `cell`.
class CellGrid {
 public:
  CellGrid(const std::vector<Eigen::Vector3d>& pts, double cell) : pts_(pts), inv_(1.0 / cell) {
    buckets_.reserve(pts.size() / 4 + 16);
    for (std::size_t k = 0; k < pts.size(); ++k) buckets_[cell_key(pts[k], inv_)].push_back(static_cast<std::uint32_t>(k));
  }
  bool any_within(const Eigen::Vector3d& q, double r) const {
    const double r2 = r * r;
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const Eigen::Vector3d c = q + Eigen::Vector3d(dx, dy, dz) / inv_;
          auto it = buckets_.find(cell_key(c, inv_));
          if (it == buckets_.end()) continue;
          for (std::uint32_t k : it->second)
            if ((pts_[k] - q).squaredNorm() <= r2) return true;
        }
    return false;
  }

 private:
  const std::vector<Eigen::Vector3d>& pts_;
  double inv_;
  std::unordered_map<std::uint64_t, std::vector<std::uint32_t>> buckets_;
};

double overlap_fraction(const std::vector<Eigen::Vector3d>& queries, const CellGrid& other,
                        double radius, std::size_t max_queries) {
  if (queries.empty()) return 0.0;
  const std::size_t stride = max_queries > 0 ? std::max<std::size_t>(1, (queries.size() + max_queries - 1) / max_queries) : 1;
  std::size_t hit = 0, n = 0;
  for (std::size_t k = 0; k < queries.size(); k += stride, ++n)
    if (other.any_within(queries[k], radius)) ++hit;
  return static_cast<double>(hit) / static_cast<double>(n);
}

double median(std::vector<double> v) {
  if (v.empty()) return kNaN;
  const std::size_t m = v.size() / 2;
  std::nth_element(v.begin(), v.begin() + m, v.end());
  const double hi = v[m];
  if (v.size() % 2) return hi;
  const double lo = *std::max_element(v.begin(), v.begin() + m);
  return 0.5 * (lo + hi);
}

double pct(std::size_t k, std::size_t n) { return n ? 100.0 * static_cast<double>(k) / static_cast<double>(n) : 0.0; }

MetricsSummary summarise(const std::vector<const PairMetric*>& pairs, const MetricsOptions& o,
                         double scaled_threshold) {
  MetricsSummary s;
  s.num_pairs = pairs.size();
  std::vector<double> re, te;
  std::size_t rr = 0, rr_scaled = 0;
  std::array<std::size_t, 5> er{}, et{};
  for (const PairMetric* p : pairs) {
    if (p->failed) {
      ++s.num_failed;
      continue;
    }
    re.push_back(p->rotation_error_deg);
    te.push_back(p->translation_error_m);
    if (p->rotation_error_deg < o.rr_rotation_deg && p->translation_error_m < o.rr_translation_m) ++rr;
    if (p->rotation_error_deg < o.rr_rotation_deg && p->translation_error_m < scaled_threshold) ++rr_scaled;
    for (int k = 0; k < 5; ++k) {
      if (p->rotation_error_deg < kRotationEcdfDeg[k]) ++er[k];
      if (p->translation_error_m < kTranslationEcdfM[k]) ++et[k];
    }
  }
  s.rr = pct(rr, s.num_pairs);
  s.rr_scaled = std::isfinite(scaled_threshold) ? pct(rr_scaled, s.num_pairs) : kNaN;
  for (int k = 0; k < 5; ++k) {
    s.rotation_ecdf[k] = pct(er[k], s.num_pairs);
    s.translation_ecdf[k] = pct(et[k], s.num_pairs);
  }
  if (!re.empty()) {
    double a = 0, b = 0;
    for (std::size_t k = 0; k < re.size(); ++k) a += re[k], b += te[k];
    s.mean_re = a / re.size();
    s.mean_te = b / te.size();
    s.median_re = median(re);
    s.median_te = median(te);
  }
  return s;
}

nlohmann::json num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

nlohmann::json summary_json(const MetricsSummary& s) {
  nlohmann::json j;
  j["num_pairs"] = s.num_pairs;
  j["num_failed_pairs"] = s.num_failed;
  j["rr"] = s.rr;
  j["rr_scaled"] = num(s.rr_scaled);
  nlohmann::json er, et;
  for (int k = 0; k < 5; ++k) {
    er[io::format_double(kRotationEcdfDeg[k])] = s.rotation_ecdf[k];
    et[io::format_double(kTranslationEcdfM[k])] = s.translation_ecdf[k];
  }
  j["rotation_ecdf_deg"] = er;
  j["translation_ecdf_m"] = et;
  j["mean_re_deg"] = num(s.mean_re);
  j["median_re_deg"] = num(s.median_re);
  j["mean_te_m"] = num(s.mean_te);
  j["median_te_m"] = num(s.median_te);
  return j;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
double pair_overlap(const Cloud& a, const Pose& Ta, const Cloud& b, const Pose& Tb, double radius,
                    std::size_t max_queries) {
  if (!(radius > 0)) throw InvalidInput("pair_overlap: radius must be > 0");
  const auto pa = place(a, Ta), pb = place(b, Tb);
  const auto da = voxel_centroids(pa, radius), db = voxel_centroids(pb, radius);
  const bool a_smaller = da.size() <= db.size();
  const CellGrid grid(a_smaller ? pb : pa, radius);
  return overlap_fraction(a_smaller ? da : db, grid, radius, max_queries);
}

GroundTruthGeometry compute_gt_geometry(const std::vector<Cloud>& clouds, const PoseList& gt,
                                        const MetricsOptions& options) {
  if (clouds.size() != gt.size())
    throw InvalidInput("metrics: " + std::to_string(clouds.size()) + " clouds but " +
                       std::to_string(gt.size()) + " ground-truth poses");
  const std::size_t n = clouds.size();
  std::vector<std::vector<Eigen::Vector3d>> placed(n);
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (std::size_t i = 0; i < n; ++i) {
    if (!is_valid_pose(gt[i])) continue;
    placed[i] = place(clouds[i], gt[i]);
    for (const auto& p : placed[i]) lo = lo.cwiseMin(p), hi = hi.cwiseMax(p);
  }
  GroundTruthGeometry g;
  g.overlap.assign(n, std::vector<double>(n, kNaN));
  if (!(hi.array() >= lo.array()).all()) return g;  // no points at all
  g.scene_diagonal = (hi - lo).norm();
  g.overlap_radius = options.overlap_radius > 0 ? options.overlap_radius : std::min(0.03, 0.01 * g.scene_diagonal);
  if (!(g.overlap_radius > 0)) g.overlap_radius = 1e-6;
  const double r = g.overlap_radius;
  std::vector<std::vector<Eigen::Vector3d>> down(n);
  for (std::size_t i = 0; i < n; ++i) down[i] = voxel_centroids(placed[i], r);
  std::vector<std::pair<std::size_t, std::size_t>> todo;
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = i + 1; j < n; ++j)
      if (is_valid_pose(gt[i]) && is_valid_pose(gt[j])) todo.emplace_back(i, j);
  // Grids are built per pair target to keep memory low; pairs run in parallel.
#pragma omp parallel for schedule(dynamic)
  for (long k = 0; k < static_cast<long>(todo.size()); ++k) {
    const auto [i, j] = todo[static_cast<std::size_t>(k)];
    const bool i_smaller = down[i].size() <= down[j].size();
    const CellGrid grid(i_smaller ? placed[j] : placed[i], r);
    const double ov = overlap_fraction(i_smaller ? down[i] : down[j], grid, r, options.overlap_max_queries);
    g.overlap[i][j] = g.overlap[j][i] = ov;
  }
  return g;
}

MetricsReport evaluate_poses(const PoseList& pred, const PoseList& gt, const GroundTruthGeometry* geometry,
                             const MetricsOptions& options) {
  if (pred.size() != gt.size())
    throw InvalidInput("metrics: " + std::to_string(pred.size()) + " predicted poses but " +
                       std::to_string(gt.size()) + " ground-truth poses");
  const std::size_t n = gt.size();
  if (geometry && !geometry->overlap.empty() && geometry->overlap.size() != n)
    throw InvalidInput("metrics: overlap table is for " + std::to_string(geometry->overlap.size()) + " scans, not " + std::to_string(n));
  MetricsReport rep;
  rep.options = options;
  rep.num_scans = n;
  for (std::size_t i = 0; i < n; ++i)
    if (is_valid_pose(gt[i]) && !is_valid_pose(pred[i])) ++rep.num_missing_scans;
  if (geometry) {
    rep.scene_diagonal = geometry->scene_diagonal;
    rep.overlap_radius = geometry->overlap_radius;
    rep.scaled_translation_threshold = options.scale_aware_fraction * geometry->scene_diagonal;
    rep.has_overlap = geometry->overlap.size() == n && std::isfinite(geometry->overlap_radius);
  }
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t j = i + 1; j < n; ++j) {
      if (!is_valid_pose(gt[i]) || !is_valid_pose(gt[j])) {
        ++rep.num_pairs_without_gt;
        continue;
      }
      PairMetric m;
      m.i = static_cast<int>(i);
      m.j = static_cast<int>(j);
      if (rep.has_overlap) m.gt_overlap = geometry->overlap[i][j];
      if (is_valid_pose(pred[i]) && is_valid_pose(pred[j])) {
        const Pose a = se3::inverse(pred[i]) * pred[j];
        const Pose b = se3::inverse(gt[i]) * gt[j];
        m.rotation_error_deg = se3::rotation_error_deg(a.topLeftCorner<3, 3>(), b.topLeftCorner<3, 3>());
        m.translation_error_m = se3::translation_error(a.topRightCorner<3, 1>(), b.topRightCorner<3, 1>());
        m.failed = !(std::isfinite(m.rotation_error_deg) && std::isfinite(m.translation_error_m));
        if (m.failed) m.rotation_error_deg = m.translation_error_m = std::numeric_limits<double>::infinity();
      }
      rep.pairs.push_back(m);
    }
  std::vector<const PairMetric*> all, ov;
  for (const auto& p : rep.pairs) {
    all.push_back(&p);
    if (rep.has_overlap && p.gt_overlap > options.overlap_threshold) ov.push_back(&p);
  }
  rep.all = summarise(all, options, rep.scaled_translation_threshold);
  rep.overlapping = summarise(ov, options, rep.scaled_translation_threshold);
  return rep;
}

MetricsReport evaluate_poses(const PoseList& pred, const PoseList& gt, const std::vector<Cloud>& clouds,
                             const MetricsOptions& options) {
  const GroundTruthGeometry g = compute_gt_geometry(clouds, gt, options);
  return evaluate_poses(pred, gt, &g, options);
}

// --- reporting ------------------------------------------------------------------------------
nlohmann::json MetricsReport::to_json() const {
  nlohmann::json j;
  j["num_scans"] = num_scans;
  j["num_missing_scans"] = num_missing_scans;
  j["num_pairs_without_gt"] = num_pairs_without_gt;
  j["scene_diagonal_m"] = num(scene_diagonal);
  j["scaled_translation_threshold_m"] = num(scaled_translation_threshold);
  j["overlap_radius_m"] = num(overlap_radius);
  j["thresholds"] = {{"rr_rotation_deg", options.rr_rotation_deg},
                     {"rr_translation_m", options.rr_translation_m},
                     {"scale_aware_fraction", options.scale_aware_fraction},
                     {"overlap_threshold", options.overlap_threshold}};
  j["all"] = summary_json(all);
  if (has_overlap) j["overlapping"] = summary_json(overlapping);
  nlohmann::json jp = nlohmann::json::array();
  for (const auto& p : pairs)
    jp.push_back({{"i", p.i}, {"j", p.j}, {"failed", p.failed},
                  {"re_deg", num(p.rotation_error_deg)}, {"te_m", num(p.translation_error_m)},
                  {"gt_overlap", num(p.gt_overlap)}});
  j["pairs"] = jp;
  return j;
}

std::string MetricsReport::to_table(const std::string& title) const {
  return format_metrics_table({{title, this}});
}

namespace {
std::string fmt(double v, int prec) {
  if (std::isnan(v)) return "-";
  if (std::isinf(v)) return "inf";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", prec, v);
  return buf;
}

std::string cm_or_mm(double m) {
  char buf[64];
  if (m >= 0.01) std::snprintf(buf, sizeof(buf), "%.3g cm", m * 100.0);
  else std::snprintf(buf, sizeof(buf), "%.3g mm", m * 1000.0);
  return buf;
}

void summary_rows(std::vector<std::pair<std::string, std::vector<std::string>>>& rows,
                  const std::vector<const MetricsSummary*>& s, const std::vector<const MetricsReport*>& r) {
  auto row = [&](const std::string& label, auto&& f) {
    std::vector<std::string> cells;
    for (std::size_t c = 0; c < s.size(); ++c) cells.push_back(f(*s[c], *r[c]));
    rows.emplace_back(label, cells);
  };
  const MetricsOptions& o = r.front()->options;
  row("pairs (failed)", [](const MetricsSummary& x, const MetricsReport&) {
    return std::to_string(x.num_pairs) + " (" + std::to_string(x.num_failed) + ")";
  });
  row("RR % (RE<" + fmt(o.rr_rotation_deg, 0) + "deg, TE<" + fmt(o.rr_translation_m, 2) + "m)",
      [](const MetricsSummary& x, const MetricsReport&) { return fmt(x.rr, 1); });
  row("RR % scaled (TE<" + fmt(100 * o.scale_aware_fraction, 0) + "% diag)",
      [](const MetricsSummary& x, const MetricsReport&) { return fmt(x.rr_scaled, 1); });
  row("RE mean / median (deg)", [](const MetricsSummary& x, const MetricsReport&) {
    return fmt(x.mean_re, 2) + " / " + fmt(x.median_re, 2);
  });
  row("TE mean / median (m)", [](const MetricsSummary& x, const MetricsReport&) {
    return fmt(x.mean_te, 3) + " / " + fmt(x.median_te, 3);
  });
  for (int k = 0; k < 5; ++k)
    row("RE < " + fmt(kRotationEcdfDeg[k], 0) + " deg (%)",
        [k](const MetricsSummary& x, const MetricsReport&) { return fmt(x.rotation_ecdf[k], 1); });
  for (int k = 0; k < 5; ++k)
    row("TE < " + fmt(kTranslationEcdfM[k], 2) + " m (%)",
        [k](const MetricsSummary& x, const MetricsReport&) { return fmt(x.translation_ecdf[k], 1); });
}
}  // namespace

std::string format_metrics_table(const std::vector<std::pair<std::string, const MetricsReport*>>& columns) {
  if (columns.empty()) return "";
  std::vector<const MetricsReport*> reps;
  std::vector<const MetricsSummary*> all, ov;
  for (const auto& c : columns) {
    reps.push_back(c.second);
    all.push_back(&c.second->all);
    ov.push_back(&c.second->overlapping);
  }
  const MetricsReport& r0 = *reps.front();
  std::vector<std::pair<std::string, std::vector<std::string>>> rows;
  std::vector<std::string> heads;
  for (const auto& c : columns) heads.push_back(c.first);
  rows.emplace_back("", heads);
  rows.emplace_back("scans (missing poses)", [&] {
    std::vector<std::string> v;
    for (auto* r : reps) v.push_back(std::to_string(r->num_scans) + " (" + std::to_string(r->num_missing_scans) + ")");
    return v;
  }());
  summary_rows(rows, all, reps);
  std::vector<std::string> notes;
  if (std::isfinite(r0.scene_diagonal))
    notes.push_back("scene diagonal " + fmt(r0.scene_diagonal, 3) + " m; scaled RR uses TE < " +
                    fmt(r0.scaled_translation_threshold, 4) + " m");
  std::size_t split = rows.size();
  if (r0.has_overlap) {
    rows.emplace_back("-- GT overlap > " + fmt(100 * r0.options.overlap_threshold, 0) + "% (radius " +
                          cm_or_mm(r0.overlap_radius) + ")",
                      std::vector<std::string>(columns.size(), ""));
    summary_rows(rows, ov, reps);
  }
  std::size_t w0 = 0;
  std::vector<std::size_t> w(columns.size(), 0);
  for (const auto& [label, cells] : rows) {
    if (label.rfind("--", 0) != 0) w0 = std::max(w0, label.size());
    for (std::size_t c = 0; c < cells.size(); ++c) w[c] = std::max(w[c], cells[c].size());
  }
  std::string out;
  for (std::size_t k = 0; k < rows.size(); ++k) {
    const auto& [label, cells] = rows[k];
    if (k == split) out += "\n";
    if (label.rfind("--", 0) == 0) {
      out += label + "\n";
      continue;
    }
    out += label + std::string(w0 - label.size(), ' ');
    for (std::size_t c = 0; c < cells.size(); ++c)
      out += "  " + std::string(w[c] - cells[c].size(), ' ') + cells[c];
    out += "\n";
  }
  for (const auto& n : notes) out += n + "\n";
  return out;
}

}  // namespace pcl_fuser
