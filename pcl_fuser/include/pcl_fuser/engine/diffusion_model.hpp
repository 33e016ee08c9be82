#pragma once
// FUSER-DF with a network denoiser: the reverse chain of diffusion_sampler.hpp driven by a FUSER
// surrogate. The surrogate sees the scans moved by the current state T_t and predicts, like any
// FUSER model, one pose per scan mapping its (moved) input into a common frame: that is the
// residual T0 T_t^-1, up to the common gauge the sampler removes.
#include <vector>

#include "pcl_fuser/core/types.hpp"
#include "pcl_fuser/engine/diffusion_sampler.hpp"

namespace pcl_fuser::engine {

class Fuser;

/// The surrogate's pose-head output as a Denoiser (t is not an input of the network).
Denoiser make_denoiser(const Fuser& surrogate);

/// engine::refine with `surrogate` as the denoiser. A prior model also works here (untrained
/// for the diffusion states, so usually less accurate than a surrogate trained for them).
PoseList refine_with_model(const Fuser& surrogate, const std::vector<Cloud>& scans, const PoseList& prior,
                           const DiffusionOptions& options = {});

}  // namespace pcl_fuser::engine
