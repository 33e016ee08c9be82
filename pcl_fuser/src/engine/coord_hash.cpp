#include "pcl_fuser/engine/coord_hash.hpp"

namespace pcl_fuser::engine {

CoordHash::CoordHash(const std::vector<Eigen::Vector3i>& coords) {
  std::size_t cap = 16;
  while (cap < 2 * coords.size() + 1) cap <<= 1;  // load factor <= 0.5
  keys_.assign(cap, Eigen::Vector3i::Zero());
  values_.assign(cap, -1);
  mask_ = cap - 1;
  for (std::size_t i = 0; i < coords.size(); ++i) {
    std::size_t slot = hash(coords[i]) & mask_;
    while (values_[slot] >= 0 && keys_[slot] != coords[i]) slot = (slot + 1) & mask_;
    if (values_[slot] < 0) {  // first occurrence wins (coordinates are unique by construction)
      keys_[slot] = coords[i];
      values_[slot] = static_cast<int>(i);
    }
  }
}

}  // namespace pcl_fuser::engine
