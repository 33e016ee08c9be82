#pragma once
// Helpers shared by the test_engine_*.cpp tests: synthetic scans and random matrices.
#include <cmath>
#include <random>
#include <string>

#include "pcl_fuser/core/types.hpp"
#include "pcl_fuser/engine/layers.hpp"

namespace engine_test {

/// A depth-frame-like scan: points on a floor, two walls and a box face, in the sensor frame.
inline pcl_fuser::Cloud synthetic_scan(unsigned seed, int points = 3000, float extent = 2.0f) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  std::normal_distribution<float> noise(0.0f, 0.005f);
  const float ox = 0.3f * u(rng), oy = 0.3f * u(rng);
  pcl_fuser::Cloud c;
  for (int i = 0; i < points; ++i) {
    const float a = u(rng) * extent, b = u(rng) * extent;
    Eigen::Vector3f p;
    switch (i % 4) {
      case 0: p = {a + ox, b + oy, 0.0f}; break;                   // floor
      case 1: p = {a + ox, oy, 0.5f * b}; break;                   // wall y = oy
      case 2: p = {ox, b + oy, 0.5f * a}; break;                   // wall x = ox
      default: p = {0.5f * a + 0.8f, 0.3f * b + 0.7f, 0.4f}; break;  // box top
    }
    c.push_back(p + Eigen::Vector3f(noise(rng), noise(rng), noise(rng)));
  }
  return c;
}

inline pcl_fuser::engine::MatrixRM random_matrix(int rows, int cols, unsigned seed, float scale = 1.0f) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> n(0.0f, scale);
  pcl_fuser::engine::MatrixRM m(rows, cols);
  for (int r = 0; r < rows; ++r)
    for (int k = 0; k < cols; ++k) m(r, k) = n(rng);
  return m;
}

inline double max_rel_diff(const pcl_fuser::engine::MatrixRM& a, const Eigen::MatrixXd& b) {
  const double scale = std::max(1.0, b.cwiseAbs().maxCoeff());
  return (a.cast<double>() - b).cwiseAbs().maxCoeff() / scale;
}

}  // namespace engine_test
