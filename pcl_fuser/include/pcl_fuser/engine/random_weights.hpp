#pragma once
// Random (untrained) FUSER parameters with sensible scales, for tests and benchmarks.
#include <cstdint>
#include <string>

#include "pcl_fuser/engine/weights.hpp"

namespace pcl_fuser::engine {

/// Kaiming-like uniform conv/linear weights, small biases, BatchNorm running stats near 0 / 1,
/// norms near 1, LayerScale gammas near 0.1. Deterministic in (config, seed); each tensor has
/// its own stream, so a tensor's values do not depend on the others.
ModelFile random_model(const ModelConfig& config, std::uint64_t seed = 0,
                       const std::string& role = "prior");

}  // namespace pcl_fuser::engine
