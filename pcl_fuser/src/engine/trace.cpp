#include "pcl_fuser/engine/trace.hpp"

#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/engine/safetensors.hpp"

namespace pcl_fuser::engine {
namespace {
std::size_t numel(const std::vector<std::int64_t>& shape) {
  std::size_t n = 1;
  for (auto d : shape) n *= static_cast<std::size_t>(d);
  return n;
}
}  // namespace

void Trace::add(const std::string& name, std::vector<std::int64_t> shape, std::vector<float> v) {
  if (numel(shape) != v.size()) throw std::logic_error("trace '" + name + "': shape/size mismatch");
  Entry e;
  e.name = name;
  e.shape = std::move(shape);
  e.values = std::move(v);
  entries_.push_back(std::move(e));
}

void Trace::add_int(const std::string& name, std::vector<std::int64_t> shape,
                    std::vector<std::int32_t> v) {
  if (numel(shape) != v.size()) throw std::logic_error("trace '" + name + "': shape/size mismatch");
  Entry e;
  e.name = name;
  e.shape = std::move(shape);
  e.is_int = true;
  e.ints = std::move(v);
  entries_.push_back(std::move(e));
}

const Trace::Entry* Trace::find(const std::string& name) const {
  for (const Entry& e : entries_)
    if (e.name == name) return &e;
  return nullptr;
}

void Trace::save(const std::string& path) const {
  SafetensorsWriter w;
  w.set_metadata("format", "fuser_trace");
  for (const Entry& e : entries_) {
    if (e.is_int) w.add_i32(e.name, e.shape, e.ints.data());
    else w.add_f32(e.name, e.shape, e.values.data());
  }
  w.write(path);
}

}  // namespace pcl_fuser::engine
