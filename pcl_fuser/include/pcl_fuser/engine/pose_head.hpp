#pragma once
// MODEL_SPEC section 5: the pose head. Per scan: attention blocks over the scan's tokens,
// residual MLPs, mean over the superpoint tokens, MLP, then t (3) and R = rotation_from_9d (9).
#include <vector>

#include "pcl_fuser/core/types.hpp"
#include "pcl_fuser/engine/transformer_block.hpp"

namespace pcl_fuser::engine {

struct ResidualMlp {
  Linear fc1, fc2, fc3;  ///< h = h + fc3(ReLU(fc2(ReLU(fc1(ReLU(h))))))
};

struct PoseHeadOutput {
  PoseList poses;           ///< one per scan, arbitrary common gauge
  MatrixRM pose_features;   ///< [N, d] after pose_head.mlp
  double flops = 0.0;
};

struct PoseHead {
  Linear proj_in;
  std::vector<TransformerBlock> blocks;
  Linear proj_mid;
  std::vector<ResidualMlp> res;
  Linear mlp_fc1, mlp_fc2;
  Linear fc_t, fc_rot;

  /// concat: [T, 2d] = (out_{L-2}, out_{L-1}) of all scans; scans: one segment per scan, each
  /// starting with `registers` register rows.
  PoseHeadOutput forward(const MatrixRM& concat, const std::vector<Segment>& scans, int registers,
                         int threads) const;
};

}  // namespace pcl_fuser::engine
