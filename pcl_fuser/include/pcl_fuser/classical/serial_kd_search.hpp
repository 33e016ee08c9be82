#pragma once
// A pcl::search::Search backed by our KdTree, for PCL's feature estimators (normals, FPFH).
//
// pcl::search::KdTree answers every radiusSearch through flann::NNIndex::radiusSearch, which
// opens an OpenMP parallel region per query; inside NormalEstimationOMP that was ~730k futex
// calls and a second of system time per 50-scan fuser+icp run. This class runs the same FLANN
// tree (single index, 15 points per leaf) with findNeighbors and sorts like FLANN, so the
// neighbours, their order and therefore every normal and histogram are the same.
#include <pcl/point_cloud.h>
#include <pcl/search/search.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <vector>

#include "pcl_fuser/classical/kd_tree.hpp"

namespace pcl_fuser::classical {

template <typename PointT>
class SerialKdSearch : public pcl::search::Search<PointT> {
  using Base = pcl::search::Search<PointT>;

 public:
  using Ptr = std::shared_ptr<SerialKdSearch<PointT>>;
  using Base::nearestKSearch;
  using Base::radiusSearch;

  explicit SerialKdSearch(bool sorted = true) : Base("SerialKdSearch", sorted) {}

  void setInputCloud(const typename Base::PointCloudConstPtr& cloud,
                     const typename Base::IndicesConstPtr& indices = typename Base::IndicesConstPtr()) override {
    this->input_ = cloud;
    this->indices_ = indices;
    // Like pcl::KdTreeFLANN: the tree holds the finite points (of `indices`, if given) and maps
    // its positions back to cloud indices.
    pcl::PointCloud<PointT> valid;
    to_cloud_.clear();
    const std::size_t n = indices ? indices->size() : cloud->size();
    for (std::size_t k = 0; k < n; ++k) {
      const int i = indices ? (*indices)[k] : static_cast<int>(k);
      const PointT& p = (*cloud)[i];
      if (!std::isfinite(p.x) || !std::isfinite(p.y) || !std::isfinite(p.z)) continue;
      valid.push_back(p);
      to_cloud_.push_back(i);
    }
    tree_ = std::make_unique<KdTree<PointT>>(valid, 3, [](const PointT& p, float* o) {
      o[0] = p.x;
      o[1] = p.y;
      o[2] = p.z;
    });
  }

  int nearestKSearch(const PointT& point, int k, pcl::Indices& k_indices,
                     std::vector<float>& k_sqr_distances) const override {
    const float q[3] = {point.x, point.y, point.z};
    std::vector<int> idx;
    const int found = tree_ ? tree_->nearestKSearch(q, k, idx, k_sqr_distances) : 0;
    k_indices.resize(found);
    for (int i = 0; i < found; ++i) k_indices[i] = to_cloud_[idx[i]];
    k_sqr_distances.resize(found);
    return found;
  }

  int radiusSearch(const PointT& point, double radius, pcl::Indices& k_indices, std::vector<float>& k_sqr_distances,
                   unsigned int max_nn = 0) const override {
    k_indices.clear();
    k_sqr_distances.clear();
    if (!tree_) return 0;
    const float q[3] = {point.x, point.y, point.z};
    const int found = tree_->radius_search(q, static_cast<float>(radius * radius), max_nn, this->sorted_results_,
                                           k_indices, k_sqr_distances);
    for (auto& i : k_indices) i = to_cloud_[i];
    return found;
  }

 private:
  std::unique_ptr<KdTree<PointT>> tree_;
  std::vector<int> to_cloud_;
};

}  // namespace pcl_fuser::classical
