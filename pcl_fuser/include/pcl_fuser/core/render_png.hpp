#pragma once
// A picture of a registration result: top view (x-y) and side view (x-z) of the merged cloud,
// one colour per scan, written as an RGB PNG (stored deflate blocks, no library needed).
#include <cstdint>
#include <string>
#include <vector>

#include "pcl_fuser/core/types.hpp"

namespace pcl_fuser {

/// Writes an 8-bit RGB PNG (pixels row-major, 3 bytes each). Throws FileError on I/O failure.
void write_png(const std::string& path, int width, int height, const std::vector<std::uint8_t>& rgb);

/// Renders scans placed by poses (skipping unregistered ones) into a side-by-side top/side view.
void render_png(const std::string& path, const std::vector<Cloud>& scans, const PoseList& poses,
                const std::vector<bool>& registered, int view_size = 600);

}  // namespace pcl_fuser
