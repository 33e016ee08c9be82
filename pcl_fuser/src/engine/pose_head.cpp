#include "pcl_fuser/engine/pose_head.hpp"

#include "pcl_fuser/core/se3.hpp"
#include "pcl_fuser/engine/parallel.hpp"

namespace pcl_fuser::engine {

PoseHeadOutput PoseHead::forward(const MatrixRM& concat, const std::vector<Segment>& scans,
                                 int registers, int threads) const {
  PoseHeadOutput out;
  const Eigen::Index T = concat.rows();
  const int d = proj_in.out_features();
  MatrixRM h(T, d);
  parallel_chunks(T, kTokenChunk, threads, [&](std::int64_t r0, std::int64_t r1) {
    MatrixRM y;
    proj_in.forward(concat.middleRows(r0, r1 - r0), y);
    h.middleRows(r0, r1 - r0) = y;
  });
  out.flops += proj_in.flops(T);
  for (const TransformerBlock& b : blocks) {
    b.forward(h, nullptr, scans, threads);
    out.flops += b.flops(T, scans);
  }
  parallel_chunks(T, kTokenChunk, threads, [&](std::int64_t r0, std::int64_t r1) {
    MatrixRM x, a, b;
    proj_mid.forward(h.middleRows(r0, r1 - r0), x);
    for (const ResidualMlp& r : res) {
      a = x.cwiseMax(0.0f);
      r.fc1.forward(a, b);
      relu_inplace(b);
      r.fc2.forward(b, a);
      relu_inplace(a);
      r.fc3.forward(a, b);
      x += b;
    }
    h.middleRows(r0, r1 - r0) = x;
  });
  out.flops += proj_mid.flops(T) * (1 + 3 * static_cast<double>(res.size()));

  // Mean over each scan's superpoint tokens (registers excluded), fixed order, in double.
  const Eigen::Index N = static_cast<Eigen::Index>(scans.size());
  MatrixRM g(N, d);
  for (Eigen::Index s = 0; s < N; ++s) {
    Eigen::VectorXd sum = Eigen::VectorXd::Zero(d);
    const std::int64_t b = scans[s].begin + registers, e = scans[s].begin + scans[s].size;
    for (std::int64_t r = b; r < e; ++r) sum += h.row(r).transpose().cast<double>();
    g.row(s) = (sum / static_cast<double>(std::max<std::int64_t>(1, e - b))).cast<float>().transpose();
  }

  MatrixRM t, rot;
  parallel_chunks(1, 1, threads, [&](std::int64_t, std::int64_t) {  // single-threaded GEMMs
    MatrixRM a;
    mlp_fc1.forward(g, a);
    relu_inplace(a);
    mlp_fc2.forward(a, g);
    relu_inplace(g);
    fc_t.forward(g, t);
    fc_rot.forward(g, rot);
  });
  out.flops += mlp_fc1.flops(N) + mlp_fc2.flops(N) + fc_t.flops(N) + fc_rot.flops(N);
  out.pose_features = g;
  for (Eigen::Index s = 0; s < N; ++s) {
    double m9[9];
    for (int k = 0; k < 9; ++k) m9[k] = rot(s, k);
    const Eigen::Matrix3d R = se3::rotation_from_9d(m9);
    const Eigen::Vector3d tr = t.row(s).transpose().cast<double>();
    out.poses.push_back(se3::make_pose(R, tr));
  }
  return out;
}

}  // namespace pcl_fuser::engine
