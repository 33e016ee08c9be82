// libFuzzer harness: the pose file readers (text, with its KITTI and unnamed 4x4 layouts; 3DMatch
// .log, TUM, Open3D JSON, g2o). The first input byte picks the reader, the rest is the file. The
// readers take paths, so the bytes go into an in-memory file (memfd, read back through
// /proc/self/fd/N; a /tmp file where memfd is unavailable). Exceptions other than InvalidInput
// (FileError is one) are findings.
#include <fcntl.h>
#include <sys/mman.h>
#include <unistd.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/core/pose_io.hpp"

namespace {

struct InputFile {
  int fd = -1;
  std::string path;
  InputFile() {
#ifdef MFD_CLOEXEC
    fd = memfd_create("fuzz_pose_io", MFD_CLOEXEC);
#endif
    if (fd >= 0) {
      path = "/proc/self/fd/" + std::to_string(fd);
    } else {
      path = "/tmp/pcl_fuser_fuzz_pose_io." + std::to_string(::getpid());
      fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
      if (fd < 0) __builtin_trap();
    }
  }
  void set(const std::uint8_t* data, std::size_t size) {
    if (::ftruncate(fd, 0) != 0) __builtin_trap();
    std::size_t done = 0;
    while (done < size) {
      const ssize_t w = ::pwrite(fd, data + done, size - done, static_cast<off_t>(done));
      if (w <= 0) __builtin_trap();
      done += static_cast<std::size_t>(w);
    }
  }
};

void check(const pcl_fuser::PoseFileData& d) {
  const std::size_t n = d.poses.size();
  if (!d.names.empty() && d.names.size() != n) __builtin_trap();
  if (!d.timestamps.empty() && d.timestamps.size() != n) __builtin_trap();
  for (const auto& e : d.edges) {
    if (e.i < 0 || e.j < 0 || static_cast<std::size_t>(e.i) >= n ||
        static_cast<std::size_t>(e.j) >= n)
      __builtin_trap();
  }
  // Every valid pose must be a rigid transform (the readers project rotations onto SO(3)).
  for (const auto& T : d.poses) {
    if (!T.allFinite()) continue;
    const Eigen::Matrix3d R = T.block<3, 3>(0, 0);
    if (!((R.transpose() * R - Eigen::Matrix3d::Identity()).norm() < 1e-6)) __builtin_trap();
  }
  if (!d.names.empty()) {
    std::vector<std::string> missing;
    (void)pcl_fuser::poses_for_scans(d, d.names, &missing);
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace pcl_fuser;
  static InputFile file;
  if (size < 1) return 0;
  const int which = data[0] % 5;
  file.set(data + 1, size - 1);
  try {
    switch (which) {
      case 0: check(read_pose_text(file.path)); break;
      case 1: check(read_3dmatch_log(file.path)); break;
      case 2: check(read_tum(file.path)); break;
      case 3: check(read_open3d_pose_graph(file.path)); break;
      default: check(read_g2o(file.path)); break;
    }
  } catch (const InvalidInput&) {
  }
  return 0;
}
