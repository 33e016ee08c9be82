#pragma once
// The FUSER network configuration (docs/MODEL_SPEC.md, "Config"): every size of the network.
// It is stored as JSON in the weights file (__metadata__["fuser_config"]).
#include <cstdint>
#include <string>
#include <vector>

namespace pcl_fuser::engine {

/// Name and shape of one tensor of a model file.
struct TensorSpec {
  std::string name;
  std::vector<std::int64_t> shape;
};

struct ModelConfig {
  std::string name = "tiny";
  double voxel = 0.05;                       ///< base voxel size, metres
  int in_channels = 4;                       ///< input feature [1, x, y, z]
  std::vector<int> enc_channels{8, 16, 32, 32};  ///< stem width c0, then one per strided level
  int dim = 32;                              ///< token width d
  int heads = 2;
  int blocks = 2;                            ///< aggregator blocks L
  int registers = 5;
  int mlp_ratio = 4;
  double pe_min_wavelength = 0.5;
  double pe_max_wavelength = 50.0;
  int head_blocks = 2;
  int head_res_blocks = 2;
  bool world_head = true;
  double bn_eps = 1e-5;
  double ln_eps = 1e-6;
  double qk_ln_eps = 1e-5;

  static ModelConfig tiny();
  static ModelConfig small();
  static ModelConfig large();
  /// "tiny", "small" or "large"; InvalidInput otherwise.
  static ModelConfig preset(const std::string& name);

  /// Parses the JSON object; every field is required, unknown fields are an error (InvalidInput).
  static ModelConfig from_json(const std::string& json);
  std::string to_json() const;

  /// Throws InvalidInput naming the first inconsistent field.
  void validate() const;

  int levels() const { return static_cast<int>(enc_channels.size()) - 1; }  ///< n
  int final_stride() const { return 1 << levels(); }                         ///< S = 2^n
  int encoder_out_channels() const { return enc_channels.back(); }           ///< c_n
  int head_dim() const { return dim / heads; }
  int mlp_hidden() const { return mlp_ratio * dim; }
  int pe_frequencies() const { return dim / 6; }

  /// Every tensor a model file of this config holds, in a fixed order (the single source of
  /// truth for the loader and the writers).
  std::vector<TensorSpec> expected_tensors() const;
  /// Total number of parameters (sum of the expected tensors' sizes).
  std::int64_t num_parameters() const;

  bool operator==(const ModelConfig& o) const;
  bool operator!=(const ModelConfig& o) const { return !(*this == o); }
};

}  // namespace pcl_fuser::engine
