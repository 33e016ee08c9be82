// The classical pipeline and the refine_with_pairs hook.
#include "pcl_fuser/classical/classical_pipeline.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <map>
#include <numeric>
#include <set>
#include <sstream>

#include "pcl_fuser/classical/multiview_icp.hpp"
#include "pcl_fuser/classical/pose_graph.hpp"
#include "pcl_fuser/classical/synchronization.hpp"
#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/core/parallel_progress.hpp"
#include "pcl_fuser/core/se3.hpp"

namespace pcl_fuser::classical {
namespace {

using Clock = std::chrono::steady_clock;

void validate_common(const std::vector<Cloud>& scans, int reference, double voxel) {
  if (scans.size() < 2)
    throw InvalidInput("need at least 2 scans to register, got " + std::to_string(scans.size()));
  if (reference < 0 || reference >= static_cast<int>(scans.size()))
    throw InvalidInput("reference scan " + std::to_string(reference) + " out of range [0, " +
                       std::to_string(scans.size()) + ")");
  if (!(voxel >= 0.0) || !std::isfinite(voxel)) throw InvalidInput("voxel must be >= 0 (0 = automatic)");
  for (std::size_t k = 0; k < scans.size(); ++k) {
    std::size_t finite = 0;
    for (const auto& p : scans[k]) finite += p.allFinite();
    if (finite < 10)
      throw InvalidInput("scan " + std::to_string(k) + " has " + std::to_string(finite) +
                         " finite points (need >= 10)");
  }
}

SyncOptions sync_options(int reference, const std::string& loss, double voxel) {
  SyncOptions so;
  so.reference = reference;
  so.loss = parse_robust_loss(loss);
  so.rotation_scale_deg = 2.0;
  so.translation_scale = 1.0 * voxel;
  so.reject_rotation_deg = 8.0;
  so.reject_translation = 5.0 * voxel;
  return so;
}

/// Synchronisation weights: score^2 x inverse residual variance relative to the median edge
/// (scale-free). A wrong alignment that matches the dominant planes but not the clutter has a
/// similar overlap score but a clearly larger point-to-plane RMSE.
void set_edge_weights(std::vector<RelativePose>& rel, const std::vector<std::size_t>& rel_pair,
                      const std::vector<PairResult>& pairs) {
  if (rel.empty()) return;
  std::vector<double> r;
  for (std::size_t k : rel_pair) r.push_back(pairs[k].rmse);
  std::nth_element(r.begin(), r.begin() + r.size() / 2, r.end());
  const double med = std::max(r[r.size() / 2], 1e-12);
  for (std::size_t e = 0; e < rel.size(); ++e) {
    const PairResult& p = pairs[rel_pair[e]];
    const double q = med / std::max(p.rmse, 0.2 * med);
    rel[e].weight = p.score * p.score * q * q;
  }
}

/// An edge whose point-to-plane RMSE is this many times the 25th percentile of the usable edges
/// is a wrong alignment and leaves the synchronisation. Correct edges stay below 1.4x it on the
/// shared real sets and below 1.7x on the synthetic benchmark sequences; the wrong edges that
/// fuser+icp kept on the bunny from a poor layout sat at 3.5-4.5x. The low quantile, not the
/// median, is the reference because wrong edges can be a third or more of a graph.
constexpr double kMaxResidualRatio = 3.0;

/// Rounds of support pairs for the sparse graph's weakly held scans (see register_classical).
constexpr int kSupportRounds = 3;

/// Marks usable edges with an outlying residual unusable. Needs 4 edges to judge.
void drop_residual_outliers(const std::vector<PairResult>& pairs, std::vector<bool>& usable) {
  std::vector<double> r;
  for (std::size_t k = 0; k < pairs.size(); ++k)
    if (usable[k]) r.push_back(pairs[k].rmse);
  if (r.size() < 4) return;
  std::nth_element(r.begin(), r.begin() + r.size() / 4, r.end());
  const double limit = kMaxResidualRatio * r[r.size() / 4];
  for (std::size_t k = 0; k < pairs.size(); ++k)
    if (usable[k] && pairs[k].rmse > limit) usable[k] = false;
}

/// Fills edges (usable pairs, information at the final poses), per-scan fitness and seconds.
void finish(AlignResult& out, const std::vector<ScanFeatures>& feats, const std::vector<PairResult>& pairs,
            const std::vector<bool>& usable, const std::vector<bool>& accepted, double voxel, int threads) {
  const int n = static_cast<int>(feats.size());
  const double fd = 1.5 * voxel;
  std::vector<std::size_t> keep;
  for (std::size_t k = 0; k < pairs.size(); ++k)
    if (usable[k]) keep.push_back(k);
  out.edges.resize(keep.size());
  const int nt = resolve_threads(threads);
#pragma omp parallel for schedule(dynamic) num_threads(nt)
  for (std::ptrdiff_t q = 0; q < std::ptrdiff_t(keep.size()); ++q) {
    const PairResult& p = pairs[keep[q]];
    PairEdge e;
    e.i = std::min(p.i, p.j);
    e.j = std::max(p.i, p.j);
    const bool swap = p.i > p.j;
    e.T_ij = swap ? se3::inverse(p.T_ij) : p.T_ij;
    e.score = p.score;
    e.fitness = swap ? p.fitness_i : p.fitness;
    e.rmse = p.rmse;
    e.information = p.information;
    e.accepted = accepted[keep[q]];
    if (is_valid_pose(out.poses[e.i]) && is_valid_pose(out.poses[e.j])) {
      const Pose T = se3::inverse(out.poses[e.i]) * out.poses[e.j];
      int count = 0;
      double rmse = 0.0;
      e.information = information_matrix(feats[e.i], feats[e.j], T, fd, &count, &rmse);
      if (e.accepted) {
        e.rmse = rmse;
        e.fitness = overlap_fitness(feats[e.i], feats[e.j], T, fd, 0.7);
      }
    } else {
      e.accepted = false;
    }
    out.edges[q] = e;
  }
  // Per scan: fraction of its points with a neighbour in a scan it shares an edge with.
  out.fitness.assign(n, 0.0);
  std::vector<std::vector<int>> partners(n);
  for (const auto& e : out.edges)
    if (is_valid_pose(out.poses[e.i]) && is_valid_pose(out.poses[e.j])) {
      partners[e.i].push_back(e.j);
      partners[e.j].push_back(e.i);
    }
#pragma omp parallel for schedule(dynamic) num_threads(nt)
  for (int v = 0; v < n; ++v) {
    if (!is_valid_pose(out.poses[v]) || partners[v].empty()) continue;
    const auto& pts = *feats[v].points;
    std::vector<bool> hit(pts.size(), false);
    const float max_d2 = float(fd * fd);
    for (int u : partners[v]) {
      const Pose T = se3::inverse(out.poses[u]) * out.poses[v];  // v -> u
      const Eigen::Matrix3f R = T.topLeftCorner<3, 3>().cast<float>();
      const Eigen::Vector3f t = T.topRightCorner<3, 1>().cast<float>();
      PointN q;
      for (std::size_t k = 0; k < pts.size(); ++k) {
        if (hit[k]) continue;
        q.getVector3fMap() = R * pts[k].getVector3fMap() + t;
        float d2;
        if (feats[u].tree->nearest_within(q.data, max_d2, d2) >= 0) hit[k] = true;
      }
    }
    out.fitness[v] = double(std::count(hit.begin(), hit.end(), true)) / double(std::max<std::size_t>(1, pts.size()));
  }
}

/// FPFH + RANSAC for the pairs whose ICP edge failed or scored below `below`; a RANSAC edge
/// replaces the ICP one when it scores higher, passes the free-space check where it applies and
/// turns the pair by no more than global_fallback_max_turn_deg from the prior (where set;
/// max_rotation_change_deg between two verified_scans).
/// Features are computed only for the scans involved, and kept in opt.preprocessed where shared.
void global_fallback(const std::vector<Cloud>& scans, const PoseList& initial, std::vector<PairResult>& results,
                     std::vector<bool>& usable, double below, double min_score, double voxel,
                     const FreeSpaceCheck* free_space, const RefineOptions& opt) {
  std::vector<std::size_t> redo;
  std::vector<int> needed;
  for (std::size_t k = 0; k < results.size(); ++k)
    if (!usable[k] || results[k].score < below) {
      redo.push_back(k);
      needed.push_back(results[k].i);
      needed.push_back(results[k].j);
    }
  if (redo.empty()) return;
  std::sort(needed.begin(), needed.end());
  needed.erase(std::unique(needed.begin(), needed.end()), needed.end());
  PreprocessOptions pre;
  pre.voxel = voxel;
  pre.threads = opt.threads;
  if (opt.progress) opt.progress("features", 0.0);
  PreprocessedScans own;
  const std::vector<ScanFeatures>& feats = fpfh_features(scans, needed, pre, opt.preprocessed ? *opt.preprocessed : own);
  PairwiseOptions pw;
  pw.voxel = voxel;
  const int nt = resolve_threads(opt.threads);
#pragma omp parallel for schedule(dynamic) num_threads(nt)
  for (std::ptrdiff_t q = 0; q < std::ptrdiff_t(redo.size()); ++q) {
    const std::size_t k = redo[q];
    const int i = results[k].i, j = results[k].j;
    PairResult g = register_pair(feats[i], feats[j], i, j, pw, pair_seed(opt.seed, i, j));
    if (free_space && g.valid && violates_free_space(g, *free_space)) continue;
    const bool verified = static_cast<std::size_t>(std::max(i, j)) < opt.verified_scans.size() &&
                          opt.verified_scans[i] && opt.verified_scans[j];
    double max_turn = opt.global_fallback_max_turn_deg;
    if (verified && (max_turn <= 0 || max_turn > opt.max_rotation_change_deg)) max_turn = opt.max_rotation_change_deg;
    if (g.valid && max_turn > 0 && is_valid_pose(initial[i]) && is_valid_pose(initial[j])) {
      const Eigen::Matrix3d prior = initial[i].topLeftCorner<3, 3>().transpose() * initial[j].topLeftCorner<3, 3>();
      if (se3::rotation_error_deg(prior, g.T_ij.topLeftCorner<3, 3>()) > max_turn) continue;
    }
    if (g.valid && g.score >= min_score && (!usable[k] || g.score > results[k].score)) {
      results[k] = g;
      usable[k] = true;
    }
  }
}

}  // namespace

namespace {

/// The pairs of the joint ICP: every scan's `neighbors` best-scoring accepted edges plus a maximum
/// spanning tree of the accepted graph (so its connectivity is kept); neighbors <= 0 = all accepted.
std::vector<std::pair<int, int>> joint_pairs(int n, const std::vector<PairResult>& pairs,
                                             const std::vector<bool>& accepted, int neighbors) {
  std::vector<std::size_t> order;
  for (std::size_t k = 0; k < pairs.size(); ++k)
    if (accepted[k]) order.push_back(k);
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return pairs[a].score > pairs[b].score; });
  std::vector<int> parent(n), degree(n, 0);
  for (int v = 0; v < n; ++v) parent[v] = v;
  auto root = [&](int x) {
    while (parent[x] != x) x = parent[x] = parent[parent[x]];
    return x;
  };
  std::vector<std::pair<int, int>> out;
  for (std::size_t k : order) {
    const int i = pairs[k].i, j = pairs[k].j;
    const int a = root(i), b = root(j);
    const bool wanted = neighbors <= 0 || degree[i] < neighbors || degree[j] < neighbors;
    if (!wanted && a == b) continue;
    parent[a] = b;
    ++degree[i];
    ++degree[j];
    out.emplace_back(i, j);
  }
  std::sort(out.begin(), out.end());
  return out;
}

void joint_refine(const std::vector<ScanFeatures>& feats, const std::vector<std::pair<int, int>>& pairs,
                  double voxel, double start_voxels, int iterations, int reference, int threads, const ProgressCallback& progress,
                  PoseList& poses) {
  if (iterations > 0 && !pairs.empty()) {
    if (progress) progress("icp", 0.0);
    MultiviewIcpOptions mo;
    mo.iterations = iterations;
    mo.max_distance_start = start_voxels * voxel;
    // 1.2 voxels (was 1.5): lower median TE on 5 of the 6 benchmark sets (clip10 classical-full
    // 1.02 -> 0.97 cm, every2 0.74 -> 0.72, every7 0.79 -> 0.77, bunny 0.37 -> 0.32 mm, synth_10
    // 0.36 -> 0.34 cm); redkitchen fragments 2.57 -> 2.71 cm. 1.0 was better still on clip10 but
    // 2.89 cm on redkitchen.
    mo.max_distance_end = 1.2 * voxel;
    mo.reference = reference;
    mo.threads = threads;
    multiview_icp(feats, poses, pairs, mo);
    if (progress) progress("icp", 1.0);
  }
  poses = se3::gauge_fix(poses, static_cast<std::size_t>(reference));
}

/// The reference scan reaches fewer than half of the scans: poses are relative to it, so the rest
/// stay unregistered even where they are linked among themselves. Says which reference (the first
/// scan of the largest other group) would register more, so the user can pick it.
void suggest_reference(int n, const std::vector<RelativePose>& rel, const SyncResult& sync, const ClassicalOptions& opt,
                       double voxel, std::vector<std::string>& warnings) {
  const int placed = static_cast<int>(std::count(sync.registered.begin(), sync.registered.end(), true));
  if (2 * placed >= n) return;
  const std::vector<int> label = connected_components(n, rel);
  std::map<int, int> size;
  for (int v = 0; v < n; ++v)
    if (label[v] != label[opt.reference]) ++size[label[v]];
  int root = -1;
  for (const auto& [first, count] : size)
    if (root < 0 || count > size[root]) root = first;
  if (root < 0) return;
  const SyncResult alt = synchronize(n, rel, sync_options(root, opt.robust_loss, voxel));
  const int would = static_cast<int>(std::count(alt.registered.begin(), alt.registered.end(), true));
  if (would <= placed) return;
  warnings.push_back("reference scan " + std::to_string(opt.reference) + " is linked to " + std::to_string(placed) +
                     " of " + std::to_string(n) + " scans (itself included); with reference scan " +
                     std::to_string(root) + ", " + std::to_string(would) +
                     " would be registered (AlignOptions::reference, fuser_align --reference, reference=)");
}

}  // namespace

AlignResult register_classical(const std::vector<Cloud>& scans, const ClassicalOptions& opt) {
  const auto t0 = Clock::now();
  validate_common(scans, opt.reference, opt.voxel);
  if (opt.graph != "full" && opt.graph != "pruned" && opt.graph != "sparse")
    throw InvalidInput("unknown pose graph '" + opt.graph + "' (expected full, pruned or sparse)");
  parse_robust_loss(opt.robust_loss);
  if (opt.joint_neighbors < 0)
    throw InvalidInput("joint_neighbors must be >= 0 (0 = every accepted edge), got " +
                       std::to_string(opt.joint_neighbors));
  const int n = static_cast<int>(scans.size());
  const double voxel = opt.voxel > 0 ? opt.voxel : auto_voxel(scans);
  if (opt.progress) opt.progress("preprocess", 0.0);
  PreprocessOptions pre;
  pre.voxel = voxel;
  pre.threads = opt.threads;
  std::vector<int> all(scans.size());
  std::iota(all.begin(), all.end(), 0);
  PreprocessedScans own;
  const std::vector<ScanFeatures>& feats = fpfh_features(scans, all, pre, opt.preprocessed ? *opt.preprocessed : own);
  if (opt.progress) opt.progress("preprocess", 1.0);

  PairwiseOptions po;
  po.voxel = voxel;
  po.ransac.max_iterations = std::max(100, opt.ransac_iterations);
  GraphOptions go;
  go.graph = opt.graph;
  go.sparse_neighbors = opt.sparse_neighbors;
  go.sparse_pair_cap = opt.sparse_pair_cap;
  go.sequence_edges = opt.sequence_edges;
  go.min_score = opt.min_score;
  go.prune_score = opt.prune_score;
  go.threads = opt.threads;
  go.seed = opt.seed;
  go.progress = opt.progress;
  PoseGraph graph = build_pose_graph(feats, po, go);

  std::vector<bool> usable;
  std::vector<RelativePose> rel;
  std::vector<std::size_t> rel_pair;
  SyncResult sync;
  auto synchronise_graph = [&]() {
    usable = graph.usable;
    drop_residual_outliers(graph.pairs, usable);
    rel.clear();
    rel_pair.clear();
    for (std::size_t k = 0; k < graph.pairs.size(); ++k) {
      if (!usable[k]) continue;
      const auto& p = graph.pairs[k];
      rel.push_back({p.i, p.j, p.T_ij, 0.0});
      rel_pair.push_back(k);
    }
    set_edge_weights(rel, rel_pair, graph.pairs);
    sync = synchronize(n, rel, sync_options(opt.reference, opt.robust_loss, voxel));
  };
  if (opt.progress) opt.progress("synchronize", 0.0);
  synchronise_graph();
  // The sparse graph stops once its edges join every scan, but a scan held by a single edge has
  // nothing to check it against: in a symmetric room one partner can verify a scan turned by
  // 180 deg (the bundled room: scan 3 placed by one flipped edge, its true partners untried).
  // Such scans, and the ones the synchronisation left unregistered, get their next most similar
  // partner, and the synchronisation runs again (two disagreeing edges: a third decides).
  if (opt.graph == "sparse" && n >= 3)
    for (int round = 0; round < kSupportRounds; ++round) {
      std::vector<int> degree(n, 0), lonely;
      for (std::size_t e = 0; e < rel.size(); ++e)
        if (sync.edge_accepted[e]) {
          ++degree[rel[e].i];
          ++degree[rel[e].j];
        }
      for (int v = 0; v < n; ++v)
        if (degree[v] < 2) lonely.push_back(v);
      if (lonely.empty() || add_support_pairs(graph, feats, lonely, po, go) == 0) break;
      synchronise_graph();
    }
  AlignResult out;
  out.warnings = graph.warnings;
  out.num_pair_registrations = graph.num_pair_registrations;
  out.poses = sync.poses;
  out.registered = sync.registered;
  for (const auto& w : sync.warnings) out.warnings.push_back(w);
  suggest_reference(n, rel, sync, opt, voxel, out.warnings);
  std::vector<bool> accepted(graph.pairs.size(), false);
  for (std::size_t e = 0; e < rel.size(); ++e)
    if (sync.edge_accepted[e]) accepted[rel_pair[e]] = true;
  const auto mv_pairs = joint_pairs(n, graph.pairs, accepted, opt.joint_neighbors);
  if (opt.progress) opt.progress("synchronize", 1.0);
  joint_refine(feats, mv_pairs, voxel, 3.0, opt.multiview_icp_iterations, opt.reference, opt.threads, opt.progress,
               out.poses);
  finish(out, feats, graph.pairs, usable, accepted, voxel, opt.threads);
  out.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  return out;
}

AlignResult refine_with_pairs(const std::vector<Cloud>& scans, const PoseList& initial,
                              const std::vector<std::pair<int, int>>& pairs_in, const RefineOptions& opt) {
  const auto t0 = Clock::now();
  validate_common(scans, opt.reference, opt.voxel);
  const int n = static_cast<int>(scans.size());
  if (static_cast<int>(initial.size()) != n)
    throw InvalidInput("refine_with_pairs: " + std::to_string(initial.size()) + " initial poses for " +
                       std::to_string(n) + " scans");
  if (!is_valid_pose(initial[opt.reference]))
    throw InvalidInput("refine_with_pairs: the reference scan " + std::to_string(opt.reference) +
                       " has no valid initial pose");
  parse_robust_loss(opt.robust_loss);
  AlignResult out;
  std::set<std::pair<int, int>> uniq;
  for (const auto& [a, b] : pairs_in) {
    if (a < 0 || b < 0 || a >= n || b >= n || a == b)
      throw InvalidInput("refine_with_pairs: pair (" + std::to_string(a) + ", " + std::to_string(b) +
                         ") is not two distinct scans in [0, " + std::to_string(n) + ")");
    if (!is_valid_pose(initial[a]) || !is_valid_pose(initial[b])) continue;
    uniq.insert({std::min(a, b), std::max(a, b)});
  }
  const std::vector<std::pair<int, int>> pairs(uniq.begin(), uniq.end());
  const double voxel = opt.voxel > 0 ? opt.voxel : auto_voxel(scans);
  PreprocessOptions pre;
  pre.voxel = voxel;
  pre.threads = opt.threads;
  pre.compute_features = false;  // FPFH only for the scans a fallback needs (below)
  std::vector<ScanFeatures> own;
  const std::vector<ScanFeatures>* shared = nullptr;
  if (opt.preprocessed && opt.preprocessed->voxel == voxel && opt.preprocessed->scans.size() == scans.size()) {
    shared = &opt.preprocessed->scans;
  } else {
    if (opt.progress) opt.progress("preprocess", 0.0);
    own = preprocess_scans(scans, pre);
    if (opt.preprocessed) {
      opt.preprocessed->voxel = voxel;
      opt.preprocessed->scans = std::move(own);
      shared = &opt.preprocessed->scans;
    }
  }
  const std::vector<ScanFeatures>& feats = shared ? *shared : own;

  // Coarse-to-fine stages: halve the distance (and the source stride) down to 1.5 voxels.
  const double d0 = opt.max_correspondence_distance > 0 ? opt.max_correspondence_distance : 10.0 * voxel;
  IcpOptions io;
  io.iterations_per_stage = std::max(1, opt.iterations);
  // 1e-4 (rad / m) per update ends a stage: 1e-5 gave the same median errors on every real set
  // with ~40% more ICP iterations (fuser+icp on 50 clip10 frames: pairs 1.14 -> 0.82 s).
  io.convergence = 1e-4;
  int stride = 4;
  for (double d = d0; d > 1.5 * voxel * 1.01; d *= 0.5) {
    io.stages.emplace_back(d, stride);
    stride = std::max(1, stride / 2);
  }
  io.stages.emplace_back(1.5 * voxel, 1);
  const double max_dt = opt.max_translation_change > 0 ? opt.max_translation_change : 2.0 * d0;
  const double fd = 1.5 * voxel;

  std::vector<PairResult> results(pairs.size());
  std::vector<bool> usable(pairs.size(), false);
  std::atomic<std::size_t> finished{0};
  ParallelProgress report(opt.progress);
  const int nt = resolve_threads(opt.threads);
#pragma omp parallel for schedule(dynamic) num_threads(nt)
  for (std::ptrdiff_t k = 0; k < std::ptrdiff_t(pairs.size()); ++k) {
    if (report.stopped()) continue;
    const auto [i, j] = pairs[k];
    const Pose init = se3::inverse(initial[i]) * initial[j];
    const IcpResult ir = icp_point_to_plane(feats[i], feats[j], init, io);
    PairResult& p = results[k];
    p.i = i;
    p.j = j;
    p.T_ij = ir.T;
    p.rmse = ir.rmse;
    if (ir.valid) {
      const Pose change = se3::inverse(init) * ir.T;
      const double drot = se3::rotation_error_deg(Eigen::Matrix3d::Identity(), change.topLeftCorner<3, 3>());
      const double dt = (ir.T.topRightCorner<3, 1>() - init.topRightCorner<3, 1>()).norm();
      p.fitness = overlap_fitness(feats[i], feats[j], ir.T, fd, 0.7);
      p.fitness_i = overlap_fitness(feats[j], feats[i], se3::inverse(ir.T), fd, 0.7);
      p.score = std::max(p.fitness, p.fitness_i);
      p.information = information_matrix(feats[i], feats[j], ir.T, fd);
      p.free_space_violation = pair_free_space_violation(*feats[i].view, *feats[i].points, *feats[j].view,
                                                         *feats[j].points, ir.T, voxel);
      p.valid = drot <= opt.max_rotation_change_deg && dt <= max_dt;
    }
    const std::size_t f = ++finished;
    report.report("pairs", double(f) / double(pairs.size()));
  }
  report.rethrow_if_failed();
  out.num_pair_registrations = pairs.size();
  const bool free_space_applied =
      opt.free_space.max_violation < 1.0 && reject_free_space_violations(results, opt.free_space) >= 0;
  for (std::size_t k = 0; k < results.size(); ++k) usable[k] = results[k].valid && results[k].score >= opt.min_score;
  if (opt.global_fallback_score > 0)
    global_fallback(scans, initial, results, usable, opt.global_fallback_score, opt.min_score, voxel,
                    free_space_applied ? &opt.free_space : nullptr, opt);
  drop_residual_outliers(results, usable);

  std::vector<RelativePose> rel;
  std::vector<std::size_t> rel_pair;
  for (std::size_t k = 0; k < results.size(); ++k)
    if (usable[k]) {
      // ICP from a prior only moves the pose along the directions the pair observes (the
      // degeneracy-aware step), so the edge is only trusted along those.
      const Eigen::Matrix3d info = normalized_translation_information(results[k].information.bottomRightCorner<3, 3>());
      rel.push_back({results[k].i, results[k].j, results[k].T_ij, 0.0, info});
      rel_pair.push_back(k);
    }
  set_edge_weights(rel, rel_pair, results);
  // Synchronise component by component; components not reached from the reference are placed
  // by their initial layout (chordal alignment), isolated scans keep their initial pose.
  const PoseList init_fixed = se3::gauge_fix(initial, static_cast<std::size_t>(opt.reference));
  out.poses.assign(n, invalid_pose());
  out.registered.assign(n, false);
  std::vector<bool> accepted(results.size(), false);
  std::vector<int> isolated, detached;
  for (int root = opt.reference; root >= 0;) {
    SyncOptions so = sync_options(root, opt.robust_loss, voxel);
    const SyncResult s = synchronize(n, rel, so);
    std::vector<int> comp;
    for (int v = 0; v < n; ++v)
      if (s.registered[v] && !out.registered[v]) comp.push_back(v);
    for (std::size_t e = 0; e < rel.size(); ++e)
      if (s.edge_accepted[e]) accepted[rel_pair[e]] = true;
    Pose G = Pose::Identity();
    if (root != opt.reference) {
      PoseList A, B;
      for (int v : comp) {
        A.push_back(s.poses[v]);
        B.push_back(init_fixed[v]);
      }
      G = se3::chordal_align(A, B);
      if (comp.size() == 1) isolated.push_back(root);
      else detached.insert(detached.end(), comp.begin(), comp.end());
    }
    for (int v : comp) {
      out.poses[v] = G * s.poses[v];
      out.registered[v] = true;
    }
    root = -1;
    for (int v = 0; v < n; ++v)
      if (!out.registered[v] && is_valid_pose(initial[v])) {
        root = v;
        break;
      }
  }
  if (out.registered[opt.reference] && isolated.size() + 1 == std::size_t(n) && rel.empty() && !pairs.empty())
    out.warnings.push_back("every ICP edge failed; all scans keep their initial poses");
  if (!isolated.empty()) {
    std::ostringstream s;
    s << "all ICP edges failed for scan(s)";
    for (int v : isolated) s << ' ' << v;
    s << "; kept their initial pose";
    out.warnings.push_back(s.str());
  }
  if (!detached.empty()) {
    std::ostringstream s;
    s << "scan(s)";
    for (int v : detached) s << ' ' << v;
    s << " not connected to the reference by ICP edges; placed by their initial layout";
    out.warnings.push_back(s.str());
  }
  for (int v = 0; v < n; ++v)
    if (!is_valid_pose(initial[v])) out.warnings.push_back("scan " + std::to_string(v) + " has no initial pose; unregistered");

  std::vector<std::pair<int, int>> mv_pairs;
  for (std::size_t k = 0; k < results.size(); ++k)
    if (accepted[k]) mv_pairs.emplace_back(results[k].i, results[k].j);
  // Pairwise ICP from a prior leaves weakly observed directions at the prior, so the joint stage
  // starts wider than after RANSAC + ICP.
  joint_refine(feats, mv_pairs, voxel, 3.0, opt.multiview_icp_iterations, opt.reference, opt.threads, opt.progress,
               out.poses);
  finish(out, feats, results, usable, accepted, voxel, opt.threads);
  out.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  return out;
}

}  // namespace pcl_fuser::classical
