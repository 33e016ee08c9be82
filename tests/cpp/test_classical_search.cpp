// Nearest-neighbour search of the classical pipeline against PCL's own: SerialKdSearch must give
// pcl::search::KdTree's neighbours in the same order (so normals and FPFH do not change), and
// KdTree::nearest_within must give nearestKSearch(k = 1) plus the distance test.
#include <gtest/gtest.h>

#include <pcl/features/normal_3d_omp.h>
#include <pcl/point_types.h>
#include <pcl/search/kdtree.h>

#include <cmath>
#include <limits>
#include <random>

#include "pcl_fuser/classical/kd_tree.hpp"
#include "pcl_fuser/classical/serial_kd_search.hpp"

using pcl_fuser::classical::KdTree;
using pcl_fuser::classical::SerialKdSearch;

namespace {

// Points on two planes plus scatter, some on a regular grid (exact distance ties), some NaN.
pcl::PointCloud<pcl::PointXYZ>::Ptr test_cloud(unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.f, 1.f);
  pcl::PointCloud<pcl::PointXYZ>::Ptr c(new pcl::PointCloud<pcl::PointXYZ>);
  for (int i = 0; i < 1500; ++i) c->push_back({u(rng), u(rng), 0.01f * u(rng)});
  for (int i = 0; i < 1500; ++i) c->push_back({u(rng), 0.01f * u(rng), u(rng)});
  for (int i = 0; i < 10; ++i)
    for (int j = 0; j < 10; ++j) c->push_back({0.05f * i, 0.05f * j, 0.5f});
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (int i = 0; i < 20; ++i) c->push_back({nan, 0.f, 0.f});
  c->is_dense = false;
  return c;
}

}  // namespace

TEST(ClassicalSearch, SerialKdSearchGivesPclKdTreeNeighboursInOrder) {
  const auto cloud = test_cloud(1);
  pcl::IndicesPtr subset(new pcl::Indices);
  for (int i = 0; i < static_cast<int>(cloud->size()); i += 3) subset->push_back(i);
  for (const bool use_subset : {false, true}) {
    pcl::search::KdTree<pcl::PointXYZ> ref;
    SerialKdSearch<pcl::PointXYZ> ours;
    ref.setInputCloud(cloud, use_subset ? subset : pcl::IndicesPtr());
    ours.setInputCloud(cloud, use_subset ? subset : pcl::IndicesPtr());
    pcl::Indices ri, oi;
    std::vector<float> rd, od;
    for (std::size_t q = 0; q < 3100; q += 7) {
      const auto& p = (*cloud)[q];
      if (!std::isfinite(p.x)) continue;
      for (const double radius : {0.02, 0.06, 0.2})
        for (const unsigned max_nn : {0u, 5u}) {
          const int nr = ref.radiusSearch(p, radius, ri, rd, max_nn);
          const int no = ours.radiusSearch(p, radius, oi, od, max_nn);
          ASSERT_EQ(no, nr) << "query " << q << " radius " << radius << " max_nn " << max_nn;
          EXPECT_EQ(oi, ri) << "query " << q << " radius " << radius << " max_nn " << max_nn;
          EXPECT_EQ(od, rd) << "query " << q << " radius " << radius;
        }
      ASSERT_EQ(ours.nearestKSearch(p, 4, oi, od), ref.nearestKSearch(p, 4, ri, rd));
      EXPECT_EQ(oi, ri) << "k-nearest of query " << q;
      EXPECT_EQ(od, rd);
    }
  }
}

TEST(ClassicalSearch, NormalsThroughSerialKdSearchAreBitIdentical) {
  const auto cloud = test_cloud(2);
  pcl::PointCloud<pcl::PointXYZ>::Ptr finite(new pcl::PointCloud<pcl::PointXYZ>);
  for (const auto& p : *cloud)
    if (std::isfinite(p.x)) finite->push_back(p);
  pcl::PointCloud<pcl::Normal> a, b;
  for (auto* out : {&a, &b}) {
    pcl::NormalEstimationOMP<pcl::PointXYZ, pcl::Normal> ne(2);
    ne.setInputCloud(finite);
    if (out == &a) ne.setSearchMethod(pcl::search::KdTree<pcl::PointXYZ>::Ptr(new pcl::search::KdTree<pcl::PointXYZ>));
    else ne.setSearchMethod(std::make_shared<SerialKdSearch<pcl::PointXYZ>>());
    ne.setRadiusSearch(0.05);
    ne.compute(*out);
  }
  ASSERT_EQ(a.size(), b.size());
  int valid = 0;
  for (std::size_t k = 0; k < a.size(); ++k) {
    if (!std::isfinite(a[k].normal_x)) {
      EXPECT_FALSE(std::isfinite(b[k].normal_x)) << k;
      continue;
    }
    ++valid;
    EXPECT_EQ(a[k].normal_x, b[k].normal_x) << k;
    EXPECT_EQ(a[k].normal_y, b[k].normal_y) << k;
    EXPECT_EQ(a[k].normal_z, b[k].normal_z) << k;
    EXPECT_EQ(a[k].curvature, b[k].curvature) << k;
  }
  EXPECT_GT(valid, 2500);
}

TEST(ClassicalSearch, NearestWithinIsNearestNeighbourPlusDistanceTest) {
  const auto cloud = test_cloud(3);
  pcl::PointCloud<pcl::PointXYZ> finite;
  for (const auto& p : *cloud)
    if (std::isfinite(p.x)) finite.push_back(p);
  const KdTree<pcl::PointXYZ> tree(finite, 3, [](const pcl::PointXYZ& p, float* o) {
    o[0] = p.x;
    o[1] = p.y;
    o[2] = p.z;
  });
  std::mt19937 rng(4);
  std::uniform_real_distribution<float> u(-0.2f, 1.2f);
  std::vector<int> idx;
  std::vector<float> d2;
  int inside = 0, outside = 0;
  for (int q = 0; q < 2000; ++q) {
    const float query[3] = {u(rng), u(rng), u(rng)};
    ASSERT_EQ(tree.nearestKSearch(query, 1, idx, d2), 1);
    for (const float max_d2 : {0.0004f, 0.01f, d2[0]}) {  // d2[0] itself: the bound is inclusive
      float got = -1.f;
      const int i = tree.nearest_within(query, max_d2, got);
      if (d2[0] <= max_d2) {
        ++inside;
        EXPECT_EQ(i, idx[0]);
        EXPECT_EQ(got, d2[0]);
      } else {
        ++outside;
        EXPECT_EQ(i, -1);
      }
    }
  }
  EXPECT_GT(inside, 2000);
  EXPECT_GT(outside, 500);
  float unused;
  EXPECT_EQ(tree.nearest_within(std::vector<float>{0.5f, 0.5f, 0.f}.data(), -1.0, unused), -1) << "negative bound";
}
