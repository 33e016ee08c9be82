#pragma once
// Open-addressing (linear probing) hash map from int32 coordinate triples to row indices.
#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace pcl_fuser::engine {

class CoordHash {
 public:
  explicit CoordHash(const std::vector<Eigen::Vector3i>& coords);
  /// Row index of c, or -1.
  int find(const Eigen::Vector3i& c) const {
    std::size_t slot = hash(c) & mask_;
    while (true) {
      const int v = values_[slot];
      if (v < 0) return -1;
      if (keys_[slot] == c) return v;
      slot = (slot + 1) & mask_;
    }
  }

 private:
  static std::size_t hash(const Eigen::Vector3i& c) {
    std::uint64_t h = static_cast<std::uint32_t>(c.x());
    h = h * 0x9E3779B97F4A7C15ull ^ static_cast<std::uint32_t>(c.y());
    h = h * 0x9E3779B97F4A7C15ull ^ static_cast<std::uint32_t>(c.z());
    h ^= h >> 29;
    h *= 0xBF58476D1CE4E5B9ull;
    h ^= h >> 32;
    return static_cast<std::size_t>(h);
  }
  std::vector<Eigen::Vector3i> keys_;
  std::vector<int> values_;
  std::size_t mask_ = 0;
};

}  // namespace pcl_fuser::engine
