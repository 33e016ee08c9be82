// Registers every scan of a folder with pcl_fuser::FuserRegistration and prints the poses.
//
//   example_align_folder <folder with .ply/.pcd scans> [method] [voxel]
//   example_align_folder ../shared/data/3dmatch_toolbox_rgbd_clip10 classical-full 0.05
//
// Each printed line is `name` + the 16 values of the 4x4 pose (row-major) that maps the scan
// into the frame of the first scan: the pose text format pcl_fuser's tools read.
#include <cstdio>
#include <string>

#include <pcl/io/auto_io.h>
#include <pcl/point_types.h>

#include "pcl_fuser/core/scan_io.hpp"
#include "pcl_fuser/pcl/fuser_registration.hpp"

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s <folder> [method=fuser+icp] [voxel=0 (method default)]\n", argv[0]);
    return 2;
  }
  using Cloud = pcl::PointCloud<pcl::PointXYZ>;
  pcl_fuser::FuserRegistration<pcl::PointXYZ> reg;
  reg.setMethod(argc > 2 ? argv[2] : "fuser+icp");
  reg.setVoxelLeafSize(argc > 3 ? std::stod(argv[3]) : 0.0);

  // scan_*.ply if there are any, else every .ply/.pcd, sorted by name.
  const auto files = pcl_fuser::list_scan_files(argv[1]);
  for (const auto& file : files) {
    Cloud::Ptr cloud(new Cloud);
    if (pcl::io::load(file, *cloud) < 0) return 1;  // PCL prints why
    reg.addInputCloud(cloud);
  }

  pcl_fuser::FuserRegistration<pcl::PointXYZ>::Matrix4List poses;
  if (!reg.align(poses)) return 1;  // PCL_ERROR said why
  for (std::size_t i = 0; i < poses.size(); ++i) {
    std::printf("%s", pcl_fuser::scan_name_from_path(files[i]).c_str());
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) std::printf(" %.9g", poses[i](r, c));
    std::printf("\n");
  }
  std::fprintf(stderr, "%zu scans, converged: %s, %zu pose-graph edges, %.2f s\n", poses.size(),
               reg.hasConverged() ? "yes" : "no", reg.getResult().edges.size(),
               reg.getResult().seconds);
  return reg.hasConverged() ? 0 : 3;
}
