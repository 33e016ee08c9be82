#pragma once
// FUSER-DF reverse chain (DESIGN section 4), written against a denoiser callback so it runs
// (and is tested) without a network. engine/diffusion_model.hpp plugs in the surrogate network.
#include <cstdint>
#include <functional>
#include <vector>

#include "pcl_fuser/core/types.hpp"

namespace pcl_fuser::engine {

/// Given the scans moved by the current state T_t (p' = R p + t), returns one residual pose f_i per
/// scan, an estimate of T0_i T_t,i^-1 in any common gauge (the sampler removes it). t = 1..steps.
using Denoiser = std::function<PoseList(const std::vector<Cloud>& moved_scans, int t)>;

struct DiffusionOptions {
  int steps = 5;            ///< reverse steps = T of the inference schedule (AlignOptions)
  bool noise = false;       ///< inject Exp(sqrt(beta~_t) gamma eps) between steps
  double gamma = 0.1;       ///< noise scale (rad and m), as in training
  std::uint64_t seed = 0;   ///< noise RNG seed
};

/// Points of `cloud` mapped by T (computed in double, stored float32).
Cloud move_cloud(const Cloud& cloud, const Pose& T);

/// Left-multiplies the poses by the inverse of their chordal mean; the mean is returned in
/// `mean` if given (so poses = mean * canonical).
PoseList canonical_gauge(const PoseList& poses, Pose* mean = nullptr);

/// Refines `prior` (scan -> world, one per scan, any gauge) with the reverse chain. The result is
/// in the prior's gauge, and left-multiplying the prior by G left-multiplies the result by G.
/// InvalidInput on steps <= 0, gamma < 0, size mismatch, no scans or non-finite prior poses;
/// std::runtime_error if the denoiser returns the wrong number of poses or non-finite ones.
PoseList refine(const std::vector<Cloud>& scans, const PoseList& prior, const Denoiser& denoiser,
                const DiffusionOptions& options = {});

}  // namespace pcl_fuser::engine
