#include "pcl_fuser/pcl/pcd_io.hpp"

#include <mutex>

#include <pcl/PCLPointCloud2.h>
#include <pcl/conversions.h>
#include <pcl/io/pcd_io.h>
#include <pcl/point_types.h>

#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/core/scan_io.hpp"

namespace pcl_fuser {

Cloud read_pcd(const std::string& path) {
  pcl::PCLPointCloud2 blob;
  pcl::PCDReader reader;
  // PCDReader prints its own diagnostics through pcl::console; we report the failure ourselves.
  if (reader.read(path, blob) < 0) throw FileError(path, "PCL cannot read this PCD file (missing, truncated or malformed)");
  bool has[3] = {false, false, false};
  for (const auto& f : blob.fields)
    for (int a = 0; a < 3; ++a)
      if (f.name == std::string(1, static_cast<char>('x' + a))) has[a] = true;
  if (!(has[0] && has[1] && has[2])) throw FileError(path, "PCD file has no x/y/z fields");
  pcl::PointCloud<pcl::PointXYZ> pc;
  pcl::fromPCLPointCloud2(blob, pc);
  Cloud cloud;
  cloud.reserve(pc.size());
  for (const auto& p : pc.points) cloud.emplace_back(p.x, p.y, p.z);
  return cloud;
}

void register_pcd_reader() {
  static std::once_flag once;
  std::call_once(once, [] { register_cloud_reader(".pcd", read_pcd); });
}

namespace {
// Registers at start-up whenever this object file is linked in.
const bool kRegistered = (register_pcd_reader(), true);
}  // namespace

}  // namespace pcl_fuser
