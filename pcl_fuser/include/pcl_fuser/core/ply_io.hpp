#pragma once
// PLY point clouds without PCL.
//
// Reader: ascii, binary_little_endian and binary_big_endian; the vertex element's x, y, z
// (float/float32 or double/float64; integer types are converted too). Every other property and
// element (faces, normals, colours, ...) is skipped, list properties included, whichever order the
// elements come in. Points are returned as stored (non-finite points are kept; the registration
// front ends drop them). FileError (file name + problem) on: not a PLY, unknown format, no vertex
// element, missing x/y/z, list-typed x/y/z, unknown property type, truncated data, an element
// count larger than the data, non-numeric ascii data. The parser never reads outside the buffer
// (fuzzed through parse_ply).
//
// Writer: binary_little_endian, float x y z, optionally uchar red green blue per point.
#include <array>
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

#include "pcl_fuser/core/types.hpp"

namespace pcl_fuser {

using Rgb = std::array<std::uint8_t, 3>;

/// Reads the vertex positions of a PLY file.
Cloud read_ply(const std::string& path);

/// Same as read_ply on an in-memory file; name is used in error messages.
Cloud parse_ply(const char* data, std::size_t size, const std::string& name = "<memory>");

/// Writes a binary little-endian PLY (float xyz; uchar rgb if colors is non-empty, one per point;
/// InvalidInput if the sizes differ). Written to a temporary file, then renamed.
void write_ply(const std::string& path, const Cloud& cloud, const std::vector<Rgb>& colors = {});

/// The bytes write_ply would write.
std::string encode_ply(const Cloud& cloud, const std::vector<Rgb>& colors = {});

}  // namespace pcl_fuser
