#pragma once
// Helpers for the foundation tests (file formats, metrics, tools).
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <unistd.h>
#include <vector>

#include "pcl_fuser/core/se3.hpp"
#include "pcl_fuser/core/types.hpp"

namespace test_util {

/// A fresh folder under the system temp dir, removed at scope exit.
class TempDir {
 public:
  TempDir() {
    static std::atomic<int> counter{0};
    path_ = std::filesystem::temp_directory_path() /
            ("pcl_fuser_test_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  std::string file(const std::string& name) const { return (path_ / name).string(); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

inline void write_text(const std::string& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
}

/// The shared real sequences (folders with poses.txt), empty if the data is not there.
inline std::vector<std::string> shared_sets() {
  std::vector<std::string> out;
  std::error_code ec;
  const std::filesystem::path root(PCL_FUSER_SHARED_DATA);
  if (!std::filesystem::is_directory(root, ec)) return out;
  for (const auto& e : std::filesystem::directory_iterator(root, ec))
    if (e.is_directory() && std::filesystem::exists(e.path() / "poses.txt")) out.push_back(e.path().string());
  std::sort(out.begin(), out.end());
  return out;
}

inline pcl_fuser::Pose random_pose(std::mt19937& rng, double max_angle = 3.0, double max_t = 2.0) {
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> ang(0.0, max_angle), u(-max_t, max_t);
  const Eigen::Vector3d axis = Eigen::Vector3d(n(rng), n(rng), n(rng)).normalized();
  return pcl_fuser::se3::make_pose(pcl_fuser::se3::so3_exp(ang(rng) * axis),
                                   Eigen::Vector3d(u(rng), u(rng), u(rng)));
}

inline double max_abs_diff(const pcl_fuser::Pose& a, const pcl_fuser::Pose& b) {
  return (a - b).cwiseAbs().maxCoeff();
}

}  // namespace test_util
