#pragma once
// Model files: a safetensors file whose __metadata__ holds "fuser_config" (ModelConfig JSON)
// and "fuser_role" ("prior" | "surrogate"), with exactly the tensors of
// ModelConfig::expected_tensors() (F32, F16 or BF16). Loading validates everything and folds
// BatchNorm into the convolutions.
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "pcl_fuser/engine/model_config.hpp"
#include "pcl_fuser/engine/network.hpp"

namespace pcl_fuser::engine {

struct Tensor {
  std::vector<std::int64_t> shape;
  std::vector<float> data;
};
using TensorMap = std::map<std::string, Tensor>;

/// Raw (unfolded) model parameters in PyTorch layout.
struct ModelFile {
  ModelConfig config;
  std::string role = "prior";
  TensorMap tensors;
};

/// Throws InvalidInput unless role is "prior" or "surrogate".
void check_role(const std::string& role, const std::string& source);

/// Every expected tensor present with its shape, nothing else. Messages name the tensor and the
/// expected vs found shape; `source` (a path) prefixes them.
void check_tensors(const ModelConfig& config, const TensorMap& tensors, const std::string& source);

/// Reads and validates a model file. expected_role: "" (any), "prior" or "surrogate"; a
/// mismatch is an InvalidInput naming both roles.
ModelFile read_model_file(const std::string& path, const std::string& expected_role = "");

/// Writes a model file (F32, or F16 if f16), metadata included. Validates first.
void write_model_file(const ModelFile& model, const std::string& path, bool f16 = false);

/// Validates, then builds the inference network (BatchNorm folded with config.bn_eps). The
/// tensors are consumed (moved from) to keep the peak memory near one copy of the weights.
Network build_network(ModelFile model);

/// read_model_file + build_network.
Network load_network(const std::string& path, const std::string& expected_role = "");

}  // namespace pcl_fuser::engine
