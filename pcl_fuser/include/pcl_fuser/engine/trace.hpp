#pragma once
// Named intermediate tensors of one predict() call (MODEL_SPEC section 8), in insertion order.
#include <cstdint>
#include <string>
#include <vector>

namespace pcl_fuser::engine {

class Trace {
 public:
  struct Entry {
    std::string name;
    std::vector<std::int64_t> shape;
    bool is_int = false;
    std::vector<float> values;      ///< float tensors
    std::vector<std::int32_t> ints; ///< int32 tensors
  };

  void add(const std::string& name, std::vector<std::int64_t> shape, std::vector<float> values);
  void add_int(const std::string& name, std::vector<std::int64_t> shape,
               std::vector<std::int32_t> values);
  const std::vector<Entry>& entries() const { return entries_; }
  const Entry* find(const std::string& name) const;  ///< nullptr if absent
  void clear() { entries_.clear(); }
  /// Writes every entry as F32 / I32 into a safetensors file.
  void save(const std::string& path) const;

 private:
  std::vector<Entry> entries_;
};

}  // namespace pcl_fuser::engine
