#pragma once
// Basic value types shared by every part of pcl_fuser (no PCL, no Python).
#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

namespace pcl_fuser {

/// Rigid transform as a 4x4 matrix. A pose T_i maps points of scan i (its sensor frame) into the
/// common frame: p_world = R_i p + t_i. Relative pose T_{i<-j} = T_i^-1 T_j.
using Pose = Eigen::Matrix4d;
using PoseList = std::vector<Pose>;
using Vector6d = Eigen::Matrix<double, 6, 1>;
using Matrix6d = Eigen::Matrix<double, 6, 6>;

/// One scan: xyz points in its own sensor frame, metres.
using Cloud = std::vector<Eigen::Vector3f>;

/// An ordered set of scans, with names (file stems) used in pose files.
struct ScanSequence {
  std::vector<std::string> names;
  std::vector<Cloud> clouds;
  std::size_t size() const { return clouds.size(); }
};

/// A pose that may be missing (a scan the method could not register).
/// Missing poses are stored as NaN-filled matrices in PoseList; use is_valid_pose().
inline Pose invalid_pose() { return Pose::Constant(std::numeric_limits<double>::quiet_NaN()); }
inline bool is_valid_pose(const Pose& T) { return T.allFinite(); }

}  // namespace pcl_fuser
