#include "pcl_fuser/core/render_png.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>

#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/core/io_util.hpp"

namespace pcl_fuser {
namespace {

std::uint32_t crc32(const std::uint8_t* data, std::size_t n, std::uint32_t crc = 0) {
  static const auto table = [] {
    std::array<std::uint32_t, 256> t{};
    for (std::uint32_t i = 0; i < 256; ++i) {
      std::uint32_t c = i;
      for (int k = 0; k < 8; ++k) c = (c & 1) ? 0xEDB88320u ^ (c >> 1) : c >> 1;
      t[i] = c;
    }
    return t;
  }();
  crc = ~crc;
  for (std::size_t i = 0; i < n; ++i) crc = table[(crc ^ data[i]) & 0xFF] ^ (crc >> 8);
  return ~crc;
}

void put_u32(std::vector<std::uint8_t>& v, std::uint32_t x) {
  for (int s = 24; s >= 0; s -= 8) v.push_back(static_cast<std::uint8_t>(x >> s));
}

void put_chunk(std::vector<std::uint8_t>& png, const char* type, const std::vector<std::uint8_t>& body) {
  put_u32(png, static_cast<std::uint32_t>(body.size()));
  std::vector<std::uint8_t> typed(type, type + 4);
  typed.insert(typed.end(), body.begin(), body.end());
  png.insert(png.end(), typed.begin(), typed.end());
  put_u32(png, crc32(typed.data(), typed.size()));
}

/// zlib stream made of stored (uncompressed) deflate blocks.
std::vector<std::uint8_t> zlib_stored(const std::vector<std::uint8_t>& raw) {
  std::vector<std::uint8_t> z = {0x78, 0x01};
  std::size_t pos = 0;
  do {
    const std::size_t len = std::min<std::size_t>(65535, raw.size() - pos);
    const bool last = pos + len == raw.size();
    z.push_back(last ? 1 : 0);
    z.push_back(len & 0xFF);
    z.push_back(len >> 8);
    z.push_back(~len & 0xFF);
    z.push_back((~len >> 8) & 0xFF);
    z.insert(z.end(), raw.begin() + pos, raw.begin() + pos + len);
    pos += len;
  } while (pos < raw.size());
  std::uint32_t a = 1, b = 0;
  for (std::uint8_t byte : raw) {
    a = (a + byte) % 65521;
    b = (b + a) % 65521;
  }
  put_u32(z, (b << 16) | a);
  return z;
}

}  // namespace

void write_png(const std::string& path, int width, int height, const std::vector<std::uint8_t>& rgb) {
  if (width <= 0 || height <= 0 || rgb.size() != static_cast<std::size_t>(width) * height * 3)
    throw InvalidInput("write_png: image size does not match the pixel buffer");
  std::vector<std::uint8_t> raw;
  raw.reserve((width * 3 + 1) * static_cast<std::size_t>(height));
  for (int y = 0; y < height; ++y) {
    raw.push_back(0);  // filter: none
    raw.insert(raw.end(), rgb.begin() + static_cast<std::size_t>(y) * width * 3,
               rgb.begin() + static_cast<std::size_t>(y + 1) * width * 3);
  }
  std::vector<std::uint8_t> png = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};
  std::vector<std::uint8_t> ihdr;
  put_u32(ihdr, width);
  put_u32(ihdr, height);
  ihdr.insert(ihdr.end(), {8, 2, 0, 0, 0});  // 8-bit RGB, deflate, no filter, no interlace
  put_chunk(png, "IHDR", ihdr);
  put_chunk(png, "IDAT", zlib_stored(raw));
  put_chunk(png, "IEND", {});
  io::write_file_atomic(path, std::string(png.begin(), png.end()));
}

void render_png(const std::string& path, const std::vector<Cloud>& scans, const PoseList& poses,
                const std::vector<bool>& registered, int view_size) {
  static const std::array<std::uint8_t, 3> palette[] = {
      {230, 25, 75}, {60, 180, 75}, {255, 225, 25}, {0, 130, 200}, {245, 130, 48}, {145, 30, 180},
      {70, 240, 240}, {240, 50, 230}, {210, 245, 60}, {250, 190, 212}, {0, 128, 128}, {170, 110, 40}};
  std::vector<std::vector<Eigen::Vector3d>> placed(scans.size());
  Eigen::Vector3d lo = Eigen::Vector3d::Constant(1e300), hi = -lo;
  for (std::size_t i = 0; i < scans.size(); ++i) {
    if (!registered[i] || !is_valid_pose(poses[i])) continue;
    for (const auto& p : scans[i]) {
      if (!p.allFinite()) continue;
      const Eigen::Vector3d q = poses[i].block<3, 3>(0, 0) * p.cast<double>() + poses[i].block<3, 1>(0, 3);
      placed[i].push_back(q);
      lo = lo.cwiseMin(q);
      hi = hi.cwiseMax(q);
    }
  }
  const int w = 2 * view_size, h = view_size;
  std::vector<std::uint8_t> img(static_cast<std::size_t>(w) * h * 3, 255);
  const double extent = std::max(1e-9, (hi - lo).maxCoeff()) * 1.05;
  const Eigen::Vector3d centre = (lo + hi) / 2;
  auto plot = [&](int panel, double u, double v, const std::array<std::uint8_t, 3>& c) {
    const int x = static_cast<int>((u / extent + 0.5) * (view_size - 1)) + panel * view_size;
    const int y = static_cast<int>((0.5 - v / extent) * (view_size - 1));
    if (x < panel * view_size || x >= (panel + 1) * view_size || y < 0 || y >= h) return;
    std::copy(c.begin(), c.end(), img.begin() + (static_cast<std::size_t>(y) * w + x) * 3);
  };
  for (std::size_t i = 0; i < placed.size(); ++i) {
    const auto& c = palette[i % (sizeof(palette) / sizeof(palette[0]))];
    for (const auto& q : placed[i]) {
      const Eigen::Vector3d d = q - centre;
      plot(0, d.x(), d.y(), c);  // top view
      plot(1, d.x(), d.z(), c);  // side view
    }
  }
  for (int y = 0; y < h; ++y)  // separator
    for (int k = 0; k < 3; ++k) img[(static_cast<std::size_t>(y) * w + view_size) * 3 + k] = 0;
  write_png(path, w, h, img);
}

}  // namespace pcl_fuser
