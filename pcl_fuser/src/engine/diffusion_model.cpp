#include "pcl_fuser/engine/diffusion_model.hpp"

#include "pcl_fuser/engine/fuser.hpp"

namespace pcl_fuser::engine {

Denoiser make_denoiser(const Fuser& surrogate) {
  return [&surrogate](const std::vector<Cloud>& moved_scans, int /*t*/) {
    return surrogate.predict(moved_scans).poses;
  };
}

PoseList refine_with_model(const Fuser& surrogate, const std::vector<Cloud>& scans, const PoseList& prior,
                           const DiffusionOptions& options) {
  return refine(scans, prior, make_denoiser(surrogate), options);
}

}  // namespace pcl_fuser::engine
