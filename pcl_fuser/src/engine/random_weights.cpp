#include "pcl_fuser/engine/random_weights.hpp"

#include <cmath>

namespace pcl_fuser::engine {
namespace {

std::uint64_t splitmix64(std::uint64_t& s) {
  std::uint64_t z = (s += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

std::uint64_t name_hash(const std::string& s, std::uint64_t seed) {
  std::uint64_t h = 1469598103934665603ull ^ seed;  // FNV-1a
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  return h;
}

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

}  // namespace

ModelFile random_model(const ModelConfig& config, std::uint64_t seed, const std::string& role) {
  config.validate();
  ModelFile m;
  m.config = config;
  m.role = role;
  for (const TensorSpec& s : config.expected_tensors()) {
    Tensor t;
    t.shape = s.shape;
    std::int64_t n = 1;
    for (auto d : s.shape) n *= d;
    t.data.resize(static_cast<std::size_t>(n));
    std::uint64_t state = name_hash(s.name, seed);
    auto uniform = [&state]() {  // in [-1, 1)
      return static_cast<float>((splitmix64(state) >> 40) * (2.0 / 16777216.0) - 1.0);
    };
    const bool bn = s.name.find(".bn") != std::string::npos;
    float scale = 0.0f, offset = 0.0f;
    bool abs_value = false;
    if (ends_with(s.name, "conv.weight") || ends_with(s.name, "conv1.weight") ||
        ends_with(s.name, "conv2.weight")) {
      // [27, cin, cout]; a surface occupies about 9 of the 27 neighbours
      scale = static_cast<float>(std::sqrt(3.0 * 2.0 / (9.0 * double(s.shape[1]))));
    } else if (bn && ends_with(s.name, ".weight")) {
      offset = 1.0f, scale = 0.1f;
    } else if (bn && ends_with(s.name, ".running_var")) {
      offset = 1.0f, scale = 0.2f, abs_value = true;
    } else if (bn) {  // bias, running_mean
      scale = 0.1f;
    } else if (ends_with(s.name, "gamma")) {
      offset = 0.1f, scale = 0.01f;
    } else if (s.name.find("norm") != std::string::npos) {
      offset = ends_with(s.name, ".weight") ? 1.0f : 0.0f, scale = 0.05f;
    } else if (s.name == "register_token") {
      scale = 0.5f;
    } else if (ends_with(s.name, ".weight")) {  // Linear [out, in]: PyTorch's default bound
      scale = static_cast<float>(1.0 / std::sqrt(double(s.shape[1])));
    } else {  // Linear bias
      scale = 0.02f;
    }
    for (float& v : t.data) {
      const float u = uniform();
      v = offset + scale * (abs_value ? std::fabs(u) : u);
    }
    m.tensors.emplace(s.name, std::move(t));
  }
  return m;
}

}  // namespace pcl_fuser::engine
