#pragma once
// The FUSER predictor: scans -> one global pose per scan (MODEL_SPEC sections 1-6).
#include <memory>
#include <string>
#include <vector>

#include "pcl_fuser/core/types.hpp"
#include "pcl_fuser/engine/model_config.hpp"
#include "pcl_fuser/engine/network.hpp"
#include "pcl_fuser/engine/trace.hpp"
#include "pcl_fuser/engine/voxelizer.hpp"

namespace pcl_fuser::engine {

/// FLOPs (multiply-add = 2) and wall seconds per stage of one predict().
struct FuserStats {
  double encoder_flops = 0.0, aggregator_flops = 0.0, head_flops = 0.0;
  double encoder_seconds = 0.0, aggregator_seconds = 0.0, head_seconds = 0.0;
  double total_flops() const { return encoder_flops + aggregator_flops + head_flops; }
};

struct FuserOutput {
  PoseList poses;        ///< pose head, T^_i (arbitrary common gauge)
  PoseList world_poses;  ///< weighted Procrustes onto the world head; empty without world head
  std::vector<int> num_voxels;
  std::vector<int> num_superpoints;
  std::vector<std::size_t> dropped_points;  ///< per scan: non-finite / out-of-range points
  FuserStats stats;
};

class Fuser {
 public:
  /// Loads a model file. expected_role "" accepts any role; otherwise "prior" / "surrogate".
  /// threads <= 0: all cores.
  explicit Fuser(const std::string& weights_path, int threads = 0,
                 const std::string& expected_role = "");
  explicit Fuser(Network network, int threads = 0);

  /// At least one scan; every scan needs a finite point (InvalidInput naming the scan index).
  /// Thread-safe: several threads may call predict on one Fuser.
  FuserOutput predict(const std::vector<Cloud>& scans, Trace* trace = nullptr) const;
  /// Pre-voxelised input (coordinates in base voxels of config().voxel, means in metres).
  /// Voxel sets are sorted here if needed; duplicates are an InvalidInput.
  FuserOutput predict_voxels(const std::vector<VoxelSet>& scans, Trace* trace = nullptr) const;

  const ModelConfig& config() const { return net_->config; }
  const std::string& role() const { return net_->role; }
  int threads() const { return threads_; }
  const Network& network() const { return *net_; }

 private:
  struct ScanInput;
  FuserOutput run(std::size_t num_scans, const std::vector<Cloud>* clouds,
                  const std::vector<VoxelSet>* voxels, Trace* trace) const;

  std::shared_ptr<const Network> net_;
  int threads_ = 1;
};

}  // namespace pcl_fuser::engine
