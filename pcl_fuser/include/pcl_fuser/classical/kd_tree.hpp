#pragma once
// Exact nearest-neighbour search on a FLANN single kd-tree, one query at a time.
//
// pcl::KdTreeFLANN::nearestKSearch goes through flann::NNIndex::knnSearch, which opens an
// OpenMP parallel region for every call; inside our own parallel loops that costs a futex round
// trip per query (9 M futex calls, ~40% of fuser+icp's wall time on an 8-scan sequence,
// measured with strace/perf). findNeighbors() searches the same tree without it.
#include <flann/flann.hpp>
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <vector>

#include <pcl/point_cloud.h>

namespace pcl_fuser::classical {

template <typename PointT>
class KdTree {
 public:
  /// dim floats per point, read by get(point, out).
  template <typename Getter>
  KdTree(const pcl::PointCloud<PointT>& cloud, int dim, Getter get) : dim_(dim), data_(cloud.size() * dim) {
    for (std::size_t k = 0; k < cloud.size(); ++k) get(cloud[k], &data_[k * dim]);
    if (cloud.empty()) return;
    index_ = std::make_unique<Index>(flann::Matrix<float>(data_.data(), cloud.size(), dim),
                                     flann::KDTreeSingleIndexParams(15));
    index_->buildIndex();
  }

  /// Same contract as pcl::KdTreeFLANN::nearestKSearch: k nearest, squared distances, ascending.
  int nearestKSearch(const float* query, int k, std::vector<int>& indices, std::vector<float>& sqr_dists) const {
    if (!index_ || k <= 0) return 0;
    flann::KNNSimpleResultSet<float> result(static_cast<std::size_t>(k));
    index_->findNeighbors(result, query, flann::SearchParams(-1, 0.0f));
    const int found = static_cast<int>(std::min<std::size_t>(k, size()));
    std::size_t idx_small[8];
    std::vector<std::size_t> idx_large(k > 8 ? k : 0);
    std::size_t* idx = k > 8 ? idx_large.data() : idx_small;
    sqr_dists.resize(k);
    result.copy(idx, sqr_dists.data(), static_cast<std::size_t>(k), true);
    indices.resize(found);
    sqr_dists.resize(found);
    for (int q = 0; q < found; ++q) indices[q] = static_cast<int>(idx[q]);
    return found;
  }

  /// Index of the point nearest to `query` if its squared distance is <= max_sqr_dist (else -1),
  /// with that squared distance. The same answer as nearestKSearch(k = 1) plus the distance test,
  /// but the search prunes every branch beyond the bound and allocates nothing: what ICP and the
  /// overlap tests need, where most far queries have no partner.
  int nearest_within(const float* query, double max_sqr_dist, float& sqr_dist) const {
    if (!index_ || !(max_sqr_dist >= 0.0)) return -1;
    BoundedNearest result(std::nextafter(static_cast<float>(max_sqr_dist), std::numeric_limits<float>::infinity()));
    index_->findNeighbors(result, query, flann::SearchParams(-1, 0.0f));
    if (result.index < 0 || double(result.dist) > max_sqr_dist) return -1;
    sqr_dist = result.dist;
    return result.index;
  }

  /// Points with squared distance < radius_sq (FLANN's strict test), at most max_nn of them
  /// (0 = all), sorted by (distance, index) when `sorted`: flann::Index::radiusSearch's answer,
  /// without its per-call OpenMP region.
  template <typename IndexT>
  int radius_search(const float* query, float radius_sq, unsigned max_nn, bool sorted, std::vector<IndexT>& indices,
                    std::vector<float>& sqr_dists) const {
    indices.clear();
    sqr_dists.clear();
    if (!index_) return 0;
    thread_local std::vector<std::size_t> idx;
    std::size_t n = 0;
    if (max_nn == 0 || max_nn >= size()) {
      flann::RadiusResultSet<float> result(radius_sq);
      index_->findNeighbors(result, query, flann::SearchParams(-1, 0.0f, sorted));
      n = result.size();
      idx.resize(n);
      sqr_dists.resize(n);
      if (n) result.copy(idx.data(), sqr_dists.data(), n, sorted);
    } else {
      flann::KNNRadiusResultSet<float> result(radius_sq, max_nn);
      index_->findNeighbors(result, query, flann::SearchParams(-1, 0.0f, sorted));
      n = std::min<std::size_t>(result.size(), max_nn);
      idx.resize(n);
      sqr_dists.resize(n);
      if (n) result.copy(idx.data(), sqr_dists.data(), n, sorted);
    }
    indices.assign(idx.begin(), idx.begin() + n);
    return static_cast<int>(n);
  }

  std::size_t size() const { return data_.size() / dim_; }

 private:
  /// One nearest neighbour below a bound; ties keep the first point found, as
  /// flann::KNNSimpleResultSet does.
  struct BoundedNearest : flann::ResultSet<float> {
    explicit BoundedNearest(float bound) : dist(bound) {}
    bool full() const override { return true; }
    void addPoint(float d, std::size_t i) override {
      if (d >= dist) return;
      dist = d;
      index = static_cast<int>(i);
    }
    float worstDist() const override { return dist; }
    float dist;
    int index = -1;
  };

  using Index = flann::KDTreeSingleIndex<flann::L2_Simple<float>>;
  int dim_;
  std::vector<float> data_;
  std::unique_ptr<Index> index_;
};

}  // namespace pcl_fuser::classical
