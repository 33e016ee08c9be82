#include "pcl_fuser/engine/diffusion_sampler.hpp"

#include <cmath>
#include <random>
#include <stdexcept>
#include <string>

#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/core/se3.hpp"
#include "pcl_fuser/engine/diffusion_schedule.hpp"

namespace pcl_fuser::engine {
namespace {

/// Standard normals by Box-Muller on mt19937_64 (whose output sequence is fixed by the standard,
/// unlike std::normal_distribution's), so a seed gives the same chain on every platform.
class NormalSource {
 public:
  explicit NormalSource(std::uint64_t seed) : rng_(seed) {}
  double next() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u1 = uniform();
    while (u1 <= 0.0) u1 = uniform();
    const double u2 = uniform();
    const double r = std::sqrt(-2.0 * std::log(u1));
    const double a = 8.0 * std::atan(1.0) * u2;
    spare_ = r * std::sin(a);
    has_spare_ = true;
    return r * std::cos(a);
  }

 private:
  double uniform() { return static_cast<double>(rng_() >> 11) * 0x1.0p-53; }
  std::mt19937_64 rng_;
  double spare_ = 0.0;
  bool has_spare_ = false;
};

void check_inputs(const std::vector<Cloud>& scans, const PoseList& prior, const DiffusionOptions& o) {
  if (o.steps <= 0) throw InvalidInput("FUSER-DF: steps must be >= 1, got " + std::to_string(o.steps));
  if (!(o.gamma >= 0.0) || !std::isfinite(o.gamma)) throw InvalidInput("FUSER-DF: gamma must be finite and >= 0");
  if (scans.empty()) throw InvalidInput("FUSER-DF: no scans");
  if (scans.size() != prior.size())
    throw InvalidInput("FUSER-DF: " + std::to_string(scans.size()) + " scans but " +
                       std::to_string(prior.size()) + " prior poses");
  for (std::size_t i = 0; i < prior.size(); ++i)
    if (!is_valid_pose(prior[i])) throw InvalidInput("FUSER-DF: prior pose " + std::to_string(i) + " is not finite");
}

PoseList denoise(const Denoiser& denoiser, const std::vector<Cloud>& scans, const PoseList& state, int t) {
  std::vector<Cloud> moved(scans.size());
  for (std::size_t i = 0; i < scans.size(); ++i) moved[i] = move_cloud(scans[i], state[i]);
  PoseList f = denoiser(moved, t);
  if (f.size() != scans.size())
    throw std::runtime_error("FUSER-DF: denoiser returned " + std::to_string(f.size()) + " poses for " +
                             std::to_string(scans.size()) + " scans at step " + std::to_string(t));
  for (std::size_t i = 0; i < f.size(); ++i)
    if (!is_valid_pose(f[i]))
      throw std::runtime_error("FUSER-DF: denoiser residual " + std::to_string(i) + " is not finite at step " +
                               std::to_string(t));
  // The denoiser's gauge is arbitrary: remove the residuals' common left transform.
  return canonical_gauge(f);
}

}  // namespace

Cloud move_cloud(const Cloud& cloud, const Pose& T) {
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  const Eigen::Vector3d t = T.topRightCorner<3, 1>();
  Cloud out(cloud.size());
  for (std::size_t k = 0; k < cloud.size(); ++k) out[k] = (R * cloud[k].cast<double>() + t).cast<float>();
  return out;
}

PoseList canonical_gauge(const PoseList& poses, Pose* mean) {
  const Pose G = se3::chordal_mean(poses);
  const Pose G_inv = se3::inverse(G);
  PoseList out(poses.size());
  for (std::size_t i = 0; i < poses.size(); ++i) out[i] = G_inv * poses[i];
  if (mean) *mean = G;
  return out;
}

PoseList refine(const std::vector<Cloud>& scans, const PoseList& prior, const Denoiser& denoiser,
                const DiffusionOptions& options) {
  check_inputs(scans, prior, options);
  if (!denoiser) throw InvalidInput("FUSER-DF: no denoiser");
  const DiffusionSchedule schedule(options.steps);
  const std::size_t n = prior.size();

  Pose prior_mean;
  const PoseList P = canonical_gauge(prior, &prior_mean);
  PoseList P_inv(n);
  for (std::size_t i = 0; i < n; ++i) P_inv[i] = se3::inverse(P[i]);

  NormalSource normal(options.seed);
  PoseList state = P;  // T_T = prior
  PoseList A(n);
  for (int t = options.steps; t >= 1; --t) {
    const PoseList f = denoise(denoiser, scans, state, t);
    for (std::size_t i = 0; i < n; ++i) A[i] = f[i] * state[i];
    if (t == 1) break;

    const DiffusionStep& st = schedule.step(t);
    const double sigma = std::sqrt(st.beta_tilde) * options.gamma;
    for (std::size_t i = 0; i < n; ++i) {
      // Mix in the tangent space at the prior (gauge-equivariant: right-multiplied by P_i^-1).
      const Vector6d xi = st.l0 * se3::log(A[i] * P_inv[i]) + st.l1 * se3::log(state[i] * P_inv[i]);
      Pose next = se3::exp(xi) * P[i];
      if (options.noise) {
        Vector6d eps;
        for (int k = 0; k < 6; ++k) eps[k] = normal.next();
        next = se3::exp(sigma * eps) * next;
      }
      state[i] = next;
    }
  }

  PoseList out(n);
  for (std::size_t i = 0; i < n; ++i) out[i] = prior_mean * A[i];
  return out;
}

}  // namespace pcl_fuser::engine
