#include "pcl_fuser/pcl/fuser_registration.hpp"

#include <exception>

#include <pcl/console/print.h>

#include "pcl_fuser/core/pose_io.hpp"
#include "pcl_fuser/pcl/impl/fuser_registration.hpp"

namespace pcl_fuser {

bool PoseGraph::saveG2O(const std::string& path) const {
  try {
    write_g2o(path, nodes, edges);
    return true;
  } catch (const std::exception& e) {
    PCL_ERROR("[pcl_fuser::PoseGraph::saveG2O] %s\n", e.what());
    return false;
  }
}

bool PoseGraph::saveOpen3DJSON(const std::string& path) const {
  try {
    write_open3d_pose_graph(path, nodes, edges);
    return true;
  } catch (const std::exception& e) {
    PCL_ERROR("[pcl_fuser::PoseGraph::saveOpen3DJSON] %s\n", e.what());
    return false;
  }
}

}  // namespace pcl_fuser

template class pcl_fuser::FuserRegistration<pcl::PointXYZ>;
template class pcl_fuser::FuserRegistration<pcl::PointXYZI>;
template class pcl_fuser::FuserRegistration<pcl::PointXYZRGB>;
template class pcl_fuser::FuserRegistration<pcl::PointXYZRGBA>;
template class pcl_fuser::FuserRegistration<pcl::PointNormal>;
