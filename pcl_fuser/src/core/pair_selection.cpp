#include "pcl_fuser/core/pair_selection.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <set>
#include <unordered_set>

#include "pcl_fuser/core/error.hpp"
#include <omp.h>

namespace pcl_fuser {
namespace {

std::uint64_t cell_key(const Eigen::Vector3d& p, double voxel) {
  // 21 bits per axis: +-1M cells, enough for any scene at the overlap voxel size.
  auto axis = [&](double v) {
    const std::int64_t c = static_cast<std::int64_t>(std::floor(v / voxel)) + (1 << 20);
    return static_cast<std::uint64_t>(std::clamp<std::int64_t>(c, 0, (1 << 21) - 1));
  };
  return axis(p.x()) | (axis(p.y()) << 21) | (axis(p.z()) << 42);
}

std::vector<std::uint64_t> occupied_cells(const Cloud& scan, const Pose& pose, double voxel) {
  const Eigen::Matrix3d R = pose.block<3, 3>(0, 0);
  const Eigen::Vector3d t = pose.block<3, 1>(0, 3);
  std::vector<std::uint64_t> cells;
  cells.reserve(scan.size());
  for (const auto& p : scan) {
    if (!p.allFinite()) continue;
    cells.push_back(cell_key(R * p.cast<double>() + t, voxel));
  }
  std::sort(cells.begin(), cells.end());
  cells.erase(std::unique(cells.begin(), cells.end()), cells.end());
  return cells;
}

std::size_t intersection_size(const std::vector<std::uint64_t>& a, const std::vector<std::uint64_t>& b) {
  std::size_t n = 0;
  auto ia = a.begin();
  auto ib = b.begin();
  while (ia != a.end() && ib != b.end()) {
    if (*ia < *ib) ++ia;
    else if (*ib < *ia) ++ib;
    else { ++n; ++ia; ++ib; }
  }
  return n;
}

}  // namespace

std::vector<std::vector<double>> layout_overlap(const std::vector<Cloud>& scans, const PoseList& poses,
                                                const PairSelectionOptions& options) {
  if (scans.size() != poses.size()) throw InvalidInput("layout_overlap: number of scans and poses differ");
  if (!(options.voxel > 0) || !std::isfinite(options.voxel))
    throw InvalidInput("layout_overlap: voxel must be a positive number");
  const int n = static_cast<int>(scans.size());
  std::vector<std::vector<std::uint64_t>> cells(n);
  const int threads = options.threads > 0 ? options.threads : 0;
#pragma omp parallel for schedule(dynamic) num_threads(threads > 0 ? threads : omp_get_max_threads())
  for (int i = 0; i < n; ++i) {
    if (is_valid_pose(poses[i])) cells[i] = occupied_cells(scans[i], poses[i], options.voxel);
  }
  std::vector<std::vector<double>> overlap(n, std::vector<double>(n, 0.0));
#pragma omp parallel for schedule(dynamic) num_threads(threads > 0 ? threads : omp_get_max_threads())
  for (int i = 0; i < n; ++i) {
    overlap[i][i] = 1.0;
    for (int j = i + 1; j < n; ++j) {
      const std::size_t denom = std::min(cells[i].size(), cells[j].size());
      overlap[i][j] = denom == 0 ? 0.0 : static_cast<double>(intersection_size(cells[i], cells[j])) / denom;
    }
  }
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < i; ++j) overlap[i][j] = overlap[j][i];
  return overlap;
}

std::vector<ScoredPair> select_pairs(const std::vector<std::vector<double>>& overlap,
                                     const PairSelectionOptions& options) {
  const int n = static_cast<int>(overlap.size());
  std::set<std::pair<int, int>> chosen;
  // k best partners per scan.
  for (int i = 0; i < n; ++i) {
    std::vector<int> order;
    for (int j = 0; j < n; ++j)
      if (j != i && overlap[i][j] >= options.min_overlap) order.push_back(j);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return overlap[i][a] > overlap[i][b]; });
    for (int r = 0; r < std::min<int>(options.neighbors, order.size()); ++r)
      chosen.insert({std::min(i, order[r]), std::max(i, order[r])});
  }
  // Maximum spanning tree (Prim) so the graph is connected wherever any overlap exists.
  std::vector<bool> in_tree(n, false);
  std::vector<double> best(n, -1.0);
  std::vector<int> parent(n, -1);
  for (int start = 0; start < n; ++start) {
    if (in_tree[start]) continue;
    best[start] = 2.0;
    while (true) {
      int u = -1;
      for (int v = 0; v < n; ++v)
        if (!in_tree[v] && best[v] >= 0 && (u < 0 || best[v] > best[u])) u = v;
      if (u < 0) break;
      in_tree[u] = true;
      if (parent[u] >= 0) chosen.insert({std::min(u, parent[u]), std::max(u, parent[u])});
      for (int v = 0; v < n; ++v) {
        if (!in_tree[v] && overlap[u][v] > 0 && overlap[u][v] > best[v]) {
          best[v] = overlap[u][v];
          parent[v] = u;
        }
      }
    }
  }
  std::vector<ScoredPair> pairs;
  for (const auto& [i, j] : chosen) pairs.push_back({i, j, overlap[i][j]});
  return pairs;
}

}  // namespace pcl_fuser
