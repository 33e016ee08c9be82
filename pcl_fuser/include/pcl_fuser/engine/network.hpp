#pragma once
// The FUSER network with its parameters in inference form (BatchNorm folded, float32).
#include <string>
#include <vector>

#include "pcl_fuser/engine/encoder.hpp"
#include "pcl_fuser/engine/model_config.hpp"
#include "pcl_fuser/engine/pose_head.hpp"
#include "pcl_fuser/engine/tokens.hpp"
#include "pcl_fuser/engine/transformer_block.hpp"
#include "pcl_fuser/engine/world_head.hpp"

namespace pcl_fuser::engine {

struct Network {
  ModelConfig config;
  std::string role;  ///< "prior" or "surrogate"
  Encoder encoder;
  TokenEmbedding tokens;
  std::vector<TransformerBlock> decoder;
  PoseHead pose_head;
  bool has_world_head = false;
  WorldHead world_head;
};

}  // namespace pcl_fuser::engine
