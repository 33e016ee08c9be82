// Uses the installed pcl_fuser: SE(3) maths, PLY I/O, the PCL side (PCD reader registration).
#include <cmath>
#include <cstdio>
#include <string>

#include "pcl_fuser/core/ply_io.hpp"
#include "pcl_fuser/core/se3.hpp"
#include "pcl_fuser/pcl/pcd_io.hpp"

int main(int argc, char** argv) {
  using namespace pcl_fuser;
  if (argc != 2) {
    std::fprintf(stderr, "usage: downstream_consumer SCRATCH_DIR\n");
    return 2;
  }
  Vector6d xi;
  xi << 0.1, -0.2, 0.3, 1.0, 2.0, 3.0;
  const Pose T = se3::exp(xi);
  const double err = (se3::log(T) - xi).norm();
  if (!(err < 1e-12)) {
    std::fprintf(stderr, "se3 round trip error %g\n", err);
    return 1;
  }
  const std::string path = std::string(argv[1]) + "/downstream.ply";
  Cloud cloud = {Eigen::Vector3f(1, 2, 3), Eigen::Vector3f(-1, 0.5f, 7)};
  write_ply(path, cloud);
  const Cloud back = read_ply(path);
  if (back.size() != 2 || back[1] != cloud[1]) {
    std::fprintf(stderr, "PLY round trip failed\n");
    return 1;
  }
  register_pcd_reader();
  std::printf("downstream ok: se3 error %.3g, %zu points\n", err, back.size());
  return 0;
}
