#include "pcl_fuser/pcl/pcd_io.hpp"

#include <cstdint>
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
  // The header is checked first: PCL 1.13's read() crashes on files whose header declares no
  // fields or no points (e.g. a text file that is not a PCD).
  Eigen::Vector4f origin;
  Eigen::Quaternionf orientation;
  int version = 0, data_type = 0;
  unsigned int data_idx = 0;
  if (reader.readHeader(path, blob, origin, orientation, version, data_type, data_idx) < 0)
    throw FileError(path, "PCL cannot read this PCD file (missing or malformed header)");
  bool has[3] = {false, false, false};
  for (const auto& f : blob.fields)
    for (int a = 0; a < 3; ++a)
      if (f.name == std::string(1, static_cast<char>('x' + a))) has[a] = true;
  if (!(has[0] && has[1] && has[2])) throw FileError(path, "not a PCD file with x/y/z fields");
  if (static_cast<std::uint64_t>(blob.width) * blob.height == 0) return {};
  if (reader.read(path, blob) < 0)
    throw FileError(path, "PCL cannot read this PCD file (truncated or malformed data)");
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
