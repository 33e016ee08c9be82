// Aligns a source scan to a target scan with pcl_fuser, the way any pcl::Registration is used.
#include <iostream>

#include <pcl/io/auto_io.h>
#include <pcl/point_types.h>

#include <pcl_fuser/pcl/fuser_registration.hpp>

int main(int argc, char** argv) {
  if (argc < 3) {
    std::cerr << "usage: " << argv[0] << " <source.ply|pcd> <target.ply|pcd> [method]\n";
    return 2;
  }
  using Cloud = pcl::PointCloud<pcl::PointXYZ>;
  Cloud::Ptr source(new Cloud), target(new Cloud);
  if (pcl::io::load(argv[1], *source) < 0 || pcl::io::load(argv[2], *target) < 0) return 1;

  pcl_fuser::FuserRegistration<pcl::PointXYZ> reg;
  reg.setMethod(argc > 3 ? argv[3] : "fuser+icp");
  reg.setInputSource(source);
  reg.setInputTarget(target);
  Cloud aligned;
  reg.align(aligned);
  if (!reg.hasConverged()) return 1;
  std::cout << "source -> target:\n" << reg.getFinalTransformation() << "\n";
  return 0;
}
