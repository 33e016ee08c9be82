#pragma once
// The PCL-free front end every user-facing layer (CLI, PCL class, Python module) goes through:
// it validates input, runs the chosen method and gauge-fixes the result. Models are loaded once
// and kept between calls.
#include <memory>
#include <string>
#include <vector>

#include "pcl_fuser/core/result.hpp"
#include "pcl_fuser/core/types.hpp"

namespace pcl_fuser {

/// Methods: "fuser", "fuser-df", "fuser+icp", "classical-full", "classical-sparse".
const std::vector<std::string>& available_methods();

/// Shipped model file for a role ("prior" or "surrogate"): $PCL_FUSER_MODEL_DIR, then the
/// installed share/pcl_fuser/models, then the source tree's models/. Throws FileError if none exists.
std::string default_model_path(const std::string& role);

class MultiviewRegistration {
 public:
  explicit MultiviewRegistration(AlignOptions options = {});
  ~MultiviewRegistration();
  MultiviewRegistration(MultiviewRegistration&&) noexcept;
  MultiviewRegistration& operator=(MultiviewRegistration&&) noexcept;

  /// Throws InvalidInput for an unknown method, bad voxel/threads/steps/reference values.
  void set_options(const AlignOptions& options);
  const AlignOptions& options() const;

  /// Registers the scans (sensor frames). Throws InvalidInput for fewer than two scans, an empty
  /// or all-non-finite scan, or a reference index out of range. Non-finite points are dropped and
  /// counted in result.warnings. Thread-safe for distinct objects; one object is not re-entrant.
  AlignResult align(const std::vector<Cloud>& scans);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// One-shot convenience.
AlignResult align_scans(const std::vector<Cloud>& scans, const AlignOptions& options = {});

}  // namespace pcl_fuser
