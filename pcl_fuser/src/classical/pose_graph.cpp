// Candidate pair selection and parallel pairwise registration.
#include "pcl_fuser/classical/pose_graph.hpp"

#include <algorithm>
#include <atomic>
#include <limits>
#include <numeric>
#include <set>
#include <sstream>

#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/core/parallel_progress.hpp"

namespace pcl_fuser::classical {
namespace {

int find_root(std::vector<int>& p, int x) {
  while (p[x] != x) x = p[x] = p[p[x]];
  return x;
}

/// Pairs scoring below this never enter the synchronisation.
double usable_score(const GraphOptions& opt) {
  return opt.graph == "pruned" ? std::max(opt.min_score, opt.prune_score) : opt.min_score;
}

}  // namespace

std::size_t sparse_first_pass_pairs(int n) {
  if (n < 2) return 0;
  return std::max<std::size_t>(std::size_t(n) - 1, std::size_t(n) * (n - 1) / 6);
}

std::vector<std::pair<int, int>> all_pairs(int n) {
  std::vector<std::pair<int, int>> out;
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) out.emplace_back(i, j);
  return out;
}

double descriptor_distance(const Eigen::VectorXf& a, const Eigen::VectorXf& b) {
  if (a.size() != b.size()) throw InvalidInput("descriptor_distance: size mismatch");
  double d = 0.0;
  for (Eigen::Index k = 0; k < a.size(); ++k) {
    const double s = double(a[k]) + double(b[k]);
    if (s > 0) d += (double(a[k]) - b[k]) * (double(a[k]) - b[k]) / s;
  }
  return d;
}

std::vector<std::pair<int, int>> descriptor_neighbour_pairs(const std::vector<ScanFeatures>& scans, int k,
                                                            std::size_t max_pairs) {
  const int n = static_cast<int>(scans.size());
  std::vector<std::vector<double>> D(n, std::vector<double>(n, 0.0));
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) D[i][j] = D[j][i] = descriptor_distance(scans[i].descriptor, scans[j].descriptor);
  auto closer = [&](const std::pair<int, int>& a, const std::pair<int, int>& b) {
    return D[a.first][a.second] < D[b.first][b.second];
  };
  // Minimum spanning tree (Kruskal, ties by index) guarantees a connected candidate graph.
  auto edges = all_pairs(n);
  std::stable_sort(edges.begin(), edges.end(), closer);
  std::vector<int> parent(n);
  std::iota(parent.begin(), parent.end(), 0);
  std::set<std::pair<int, int>> chosen;
  for (const auto& [i, j] : edges) {
    const int a = find_root(parent, i), b = find_root(parent, j);
    if (a == b) continue;
    parent[a] = b;
    chosen.insert({i, j});
  }
  std::vector<std::pair<int, int>> neighbours;
  for (int i = 0; i < n; ++i) {
    std::vector<int> order;
    for (int j = 0; j < n; ++j)
      if (j != i) order.push_back(j);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return D[i][a] < D[i][b]; });
    for (int q = 0; q < std::min<int>(k, int(order.size())); ++q)
      neighbours.push_back({std::min(i, order[q]), std::max(i, order[q])});
  }
  // Over the cap, the most similar neighbour pairs are kept (the tree always is).
  std::stable_sort(neighbours.begin(), neighbours.end(), closer);
  for (const auto& p : neighbours) {
    if (max_pairs > 0 && chosen.size() >= max_pairs && !chosen.count(p)) break;
    chosen.insert(p);
  }
  return {chosen.begin(), chosen.end()};
}

std::vector<PairResult> register_pairs(const std::vector<ScanFeatures>& scans,
                                       const std::vector<std::pair<int, int>>& pairs,
                                       const PairwiseOptions& opt, int threads, std::uint64_t seed,
                                       const ProgressCallback& progress, std::size_t done,
                                       std::size_t total) {
  const int n = static_cast<int>(scans.size());
  for (const auto& [i, j] : pairs)
    if (i < 0 || j < 0 || i >= n || j >= n || i == j)
      throw InvalidInput("register_pairs: pair (" + std::to_string(i) + ", " + std::to_string(j) +
                         ") is not two distinct scans in [0, " + std::to_string(n) + ")");
  std::vector<PairResult> out(pairs.size());
  if (total == 0) total = pairs.size();
  std::atomic<std::size_t> finished{0};
  std::string error;
  ParallelProgress report(progress);
  const int nt = resolve_threads(threads);
#pragma omp parallel for schedule(dynamic) num_threads(nt)
  for (std::ptrdiff_t k = 0; k < std::ptrdiff_t(pairs.size()); ++k) {
    if (report.stopped()) continue;
    try {
      const auto [i, j] = pairs[k];
      out[k] = register_pair(scans[i], scans[j], i, j, opt, pair_seed(seed, i, j));
    } catch (const std::exception& e) {
#pragma omp critical(pcl_fuser_pair_error)
      if (error.empty()) error = e.what();
    }
    const std::size_t f = ++finished;
    report.report("pairs", std::min(1.0, double(done + f) / double(std::max<std::size_t>(1, total))));
  }
  report.rethrow_if_failed();
  if (!error.empty()) throw InvalidInput(error);
  return out;
}

PoseGraph build_pose_graph(const std::vector<ScanFeatures>& scans, const PairwiseOptions& pairwise,
                           const GraphOptions& opt) {
  const int n = static_cast<int>(scans.size());
  if (opt.graph != "full" && opt.graph != "pruned" && opt.graph != "sparse")
    throw InvalidInput("unknown pose graph '" + opt.graph + "' (expected full, pruned or sparse)");
  if (opt.sparse_neighbors < 0)
    throw InvalidInput("sparse_neighbors must be >= 0 (0 = automatic), got " + std::to_string(opt.sparse_neighbors));
  if (opt.sequence_edges < -1 || opt.sequence_edges > 1)
    throw InvalidInput("sequence_edges must be -1 (automatic), 0 (off) or 1 (on), got " +
                       std::to_string(opt.sequence_edges));
  PoseGraph g;
  const double keep = usable_score(opt);
  auto usable = [&](const PairResult& p) { return p.valid && p.score >= keep; };
  if (opt.graph != "sparse") {
    g.pairs = register_pairs(scans, all_pairs(n), pairwise, opt.threads, opt.seed, opt.progress);
    if (opt.free_space.max_violation < 1.0) reject_free_space_violations(g.pairs, opt.free_space);
  } else {
    const std::size_t budget = std::size_t(n) * (n - 1) / 2;
    const int k = opt.sparse_neighbors > 0 ? opt.sparse_neighbors : (n < 8 ? 1 : 2);
    auto candidates = descriptor_neighbour_pairs(scans, k, opt.sparse_neighbors > 0 || !opt.sparse_pair_cap ? 0 : sparse_first_pass_pairs(n));
    if (opt.sequence_edges == 1 || (opt.sequence_edges < 0 && n >= kSequenceEdgesFromScans)) {
      std::set<std::pair<int, int>> c(candidates.begin(), candidates.end());
      for (int i = 0; i + 1 < n; ++i) c.insert({i, i + 1});
      candidates.assign(c.begin(), c.end());
    }
    std::set<std::pair<int, int>> tried;
    std::vector<std::vector<double>> D(n, std::vector<double>(n, 0.0));
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) D[i][j] = descriptor_distance(scans[i].descriptor, scans[j].descriptor);
    std::size_t expected = candidates.size();
    while (!candidates.empty()) {
      auto res = register_pairs(scans, candidates, pairwise, opt.threads, opt.seed, opt.progress,
                                g.pairs.size(), std::max(expected, g.pairs.size() + candidates.size()));
      for (auto& r : res) g.pairs.push_back(r);
      if (opt.free_space.max_violation < 1.0) reject_free_space_violations(g.pairs, opt.free_space);
      for (const auto& c : candidates) tried.insert(c);
      // Components over verified edges; bridge them with the next most similar untried pairs.
      std::vector<int> parent(n);
      std::iota(parent.begin(), parent.end(), 0);
      // Verified = good overlap and a residual not far above the typical one (a plane-only
      // misalignment of a cluttered scene has a similar overlap but a larger RMSE).
      std::vector<double> rm;
      for (const auto& p : g.pairs)
        if (p.valid && p.score >= opt.good_score) rm.push_back(p.rmse);
      double med = 0.0;
      if (!rm.empty()) {
        std::nth_element(rm.begin(), rm.begin() + rm.size() / 2, rm.end());
        med = rm[rm.size() / 2];
      }
      for (const auto& p : g.pairs)
        if (p.valid && p.score >= opt.good_score && p.rmse <= 1.5 * med)
          parent[find_root(parent, p.i)] = find_root(parent, p.j);
      std::vector<int> comp(n);
      std::set<int> roots;
      for (int v = 0; v < n; ++v) roots.insert(comp[v] = find_root(parent, v));
      candidates.clear();
      if (roots.size() <= 1 || tried.size() >= budget) break;
      // For every scan outside the largest component, its most similar untried partner in another component.
      std::vector<std::pair<double, std::pair<int, int>>> bridges;
      for (int i = 0; i < n; ++i)
        for (int j = i + 1; j < n; ++j)
          if (comp[i] != comp[j] && !tried.count({i, j})) bridges.push_back({D[i][j], {i, j}});
      std::stable_sort(bridges.begin(), bridges.end(),
                       [](const auto& a, const auto& b) { return a.first < b.first; });
      std::set<int> served;
      for (const auto& [d, ij] : bridges) {
        if (served.count(ij.first) && served.count(ij.second)) continue;
        candidates.push_back(ij);
        served.insert(ij.first);
        served.insert(ij.second);
        if (candidates.size() >= std::size_t(2 * (roots.size() - 1) + 2)) break;
      }
      std::sort(candidates.begin(), candidates.end());
      expected = g.pairs.size() + candidates.size();
    }
  }
  g.num_pair_registrations = g.pairs.size();
  g.usable.resize(g.pairs.size());
  std::size_t good = 0;
  for (std::size_t k = 0; k < g.pairs.size(); ++k) good += (g.usable[k] = usable(g.pairs[k]));
  if (good == 0) g.warnings.push_back("no pair could be registered with score >= " + std::to_string(keep));
  return g;
}

std::size_t add_support_pairs(PoseGraph& g, const std::vector<ScanFeatures>& scans,
                              const std::vector<int>& scans_to_support, const PairwiseOptions& pairwise,
                              const GraphOptions& opt) {
  const int n = static_cast<int>(scans.size());
  std::set<std::pair<int, int>> tried;
  for (const auto& p : g.pairs) tried.insert({std::min(p.i, p.j), std::max(p.i, p.j)});
  std::set<std::pair<int, int>> chosen;
  for (int v : scans_to_support) {
    if (v < 0 || v >= n) throw InvalidInput("add_support_pairs: scan " + std::to_string(v) + " out of range");
    int best = -1;
    double best_d = 0.0;
    for (int u = 0; u < n; ++u) {
      const std::pair<int, int> uv{std::min(u, v), std::max(u, v)};
      if (u == v || tried.count(uv) || chosen.count(uv)) continue;
      const double d = descriptor_distance(scans[v].descriptor, scans[u].descriptor);
      if (best < 0 || d < best_d) {
        best = u;
        best_d = d;
      }
    }
    if (best >= 0) chosen.insert({std::min(best, v), std::max(best, v)});
  }
  if (chosen.empty()) return 0;
  const std::vector<std::pair<int, int>> pairs(chosen.begin(), chosen.end());
  auto res = register_pairs(scans, pairs, pairwise, opt.threads, opt.seed, opt.progress);
  if (opt.free_space.max_violation < 1.0) reject_free_space_violations(res, opt.free_space);
  const double keep = usable_score(opt);
  for (auto& r : res) {
    g.usable.push_back(r.valid && r.score >= keep);
    g.pairs.push_back(std::move(r));
  }
  g.num_pair_registrations = g.pairs.size();
  return pairs.size();
}

}  // namespace pcl_fuser::classical
