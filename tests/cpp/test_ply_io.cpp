// PLY reader/writer: formats, skipped elements, validation, robustness on damaged input.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>

#include "foundation_test_util.hpp"
#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/core/io_util.hpp"
#include "pcl_fuser/core/ply_io.hpp"

using namespace pcl_fuser;
using test_util::TempDir;

namespace {

template <typename T>
void put(std::string& out, T v, bool big_endian) {
  unsigned char b[sizeof(T)];
  std::memcpy(b, &v, sizeof(T));
  if (big_endian) std::reverse(b, b + sizeof(T));  // tests run on little-endian hosts
  out.append(reinterpret_cast<const char*>(b), sizeof(T));
}

Cloud sample_cloud(std::size_t n, unsigned seed = 1) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-5.0f, 5.0f);
  Cloud c;
  for (std::size_t k = 0; k < n; ++k) c.emplace_back(u(rng), u(rng), u(rng));
  return c;
}

void expect_cloud_eq(const Cloud& a, const Cloud& b) {
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t k = 0; k < a.size(); ++k) EXPECT_EQ(a[k], b[k]) << k;
}

Cloud parse(const std::string& s) { return parse_ply(s.data(), s.size(), "test.ply"); }

std::string error_of(const std::string& s) {
  try {
    parse(s);
  } catch (const FileError& e) {
    return e.what();
  }
  return "";
}

// A binary PLY: faces first (list property), then vertices with double xyz between other props.
std::string binary_with_faces(bool big, bool faces_first) {
  std::string h = std::string("ply\nformat ") + (big ? "binary_big_endian" : "binary_little_endian") +
                  " 1.0\ncomment test\n";
  const std::string vhead = "element vertex 3\nproperty uchar flag\nproperty float64 x\nproperty double y\n"
                            "property float32 nx\nproperty double z\nproperty list uchar int extra\n";
  const std::string fhead = "element face 2\nproperty list uchar int vertex_indices\nproperty float quality\n";
  h += faces_first ? fhead + vhead : vhead + fhead;
  h += "end_header\n";
  std::string faces, verts;
  for (int f = 0; f < 2; ++f) {
    put<std::uint8_t>(faces, 3, big);
    for (int k = 0; k < 3; ++k) put<std::int32_t>(faces, k, big);
    put<float>(faces, 0.5f, big);
  }
  for (int v = 0; v < 3; ++v) {
    put<std::uint8_t>(verts, 7, big);
    put<double>(verts, v + 0.25, big);
    put<double>(verts, -v - 0.5, big);
    put<float>(verts, 9.0f, big);
    put<double>(verts, 100.0 + v, big);
    put<std::uint8_t>(verts, static_cast<std::uint8_t>(v), big);  // list of v ints
    for (int k = 0; k < v; ++k) put<std::int32_t>(verts, 42, big);
  }
  return h + (faces_first ? faces + verts : verts + faces);
}

const Cloud kExpected3 = {Eigen::Vector3f(0.25f, -0.5f, 100.0f), Eigen::Vector3f(1.25f, -1.5f, 101.0f),
                          Eigen::Vector3f(2.25f, -2.5f, 102.0f)};

}  // namespace

TEST(Ply, WriteReadRoundTrip) {
  TempDir dir;
  const Cloud c = sample_cloud(1000);
  write_ply(dir.file("a.ply"), c);
  expect_cloud_eq(read_ply(dir.file("a.ply")), c);
  // With colours: still readable (rgb skipped), header declares uchar red/green/blue.
  std::vector<Rgb> rgb(c.size(), Rgb{10, 20, 30});
  write_ply(dir.file("b.ply"), c, rgb);
  expect_cloud_eq(read_ply(dir.file("b.ply")), c);
  const std::string bytes = io::read_file(dir.file("b.ply"));
  EXPECT_NE(bytes.find("property uchar red"), std::string::npos);
  EXPECT_EQ(bytes.size(), bytes.find("end_header\n") + 11 + c.size() * 15);
  EXPECT_EQ(static_cast<unsigned char>(bytes[bytes.size() - 1]), 30);
  EXPECT_THROW(write_ply(dir.file("c.ply"), c, std::vector<Rgb>(3)), InvalidInput);
  // Empty cloud.
  write_ply(dir.file("e.ply"), Cloud{});
  EXPECT_TRUE(read_ply(dir.file("e.ply")).empty());
}

TEST(Ply, Ascii) {
  const std::string s =
      "ply\r\nformat ascii 1.0\r\ncomment made by hand\r\nobj_info none\r\n"
      "element vertex 3\r\nproperty float x\r\nproperty float y\r\nproperty float z\r\nproperty uchar red\r\n"
      "element face 1\r\nproperty list uchar int vertex_indices\r\nend_header\r\n"
      "0.25 -0.5 100 255\r\n1.25 -1.5 101 0\r\n2.25 -2.5 1.02e2 3\r\n3 0 1 2\r\n";
  expect_cloud_eq(parse(s), kExpected3);
  // Faces first: their lists are skipped token by token.
  const std::string f =
      "ply\nformat ascii 1.0\nelement face 2\nproperty list uchar int vertex_indices\n"
      "element vertex 3\nproperty double x\nproperty double y\nproperty double z\nend_header\n"
      "3 0 1 2\n4 0 1 2 3\n0.25 -0.5 100\n1.25 -1.5 101\n2.25 -2.5 102\n";
  expect_cloud_eq(parse(f), kExpected3);
}

TEST(Ply, BinaryBothEndiansDoubleAndLists) {
  for (bool big : {false, true})
    for (bool faces_first : {false, true}) {
      SCOPED_TRACE(std::string(big ? "big" : "little") + (faces_first ? ", faces first" : ", vertex first"));
      expect_cloud_eq(parse(binary_with_faces(big, faces_first)), kExpected3);
    }
}

TEST(Ply, FloatBigEndian) {
  std::string s = "ply\nformat binary_big_endian 1.0\nelement vertex 2\nproperty float x\nproperty float y\n"
                  "property float z\nend_header\n";
  for (float v : {1.0f, 2.0f, 3.0f, -4.0f, 5.5f, 6.0f}) put<float>(s, v, true);
  expect_cloud_eq(parse(s), Cloud{Eigen::Vector3f(1, 2, 3), Eigen::Vector3f(-4, 5.5f, 6)});
}

TEST(Ply, Validation) {
  const std::string head = "ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\nproperty float y\n"
                           "property float z\nend_header\n";
  std::string three = head;
  for (int k = 0; k < 9; ++k) put<float>(three, 1.0f, false);
  EXPECT_NE(error_of(three).find("truncated"), std::string::npos) << error_of(three);
  EXPECT_NE(error_of(three).find("test.ply"), std::string::npos);

  EXPECT_NE(error_of("ply\nformat binary_little_endian 1.0\nelement vertex 1\nproperty float x\nproperty float y\n"
                     "end_header\n123456789012")
                .find("no 'z'"),
            std::string::npos);
  EXPECT_NE(error_of("ply\nformat binary_middle_endian 1.0\nend_header\n").find("unknown PLY format"), std::string::npos);
  EXPECT_NE(error_of("PLY\nformat ascii 1.0\n").find("not a PLY"), std::string::npos);
  EXPECT_NE(error_of("").find("not a PLY"), std::string::npos);
  EXPECT_NE(error_of("ply\nformat ascii 1.0\nelement vertex 1\n").find("end_header"), std::string::npos);
  EXPECT_NE(error_of("ply\nelement vertex 0\nend_header\n").find("format"), std::string::npos);
  EXPECT_NE(error_of("ply\nformat ascii 1.0\nelement face 0\nproperty list uchar int x\nend_header\n").find("vertex"),
            std::string::npos);
  EXPECT_NE(error_of("ply\nformat ascii 1.0\nelement vertex 1\nproperty list uchar float x\nproperty float y\n"
                     "property float z\nend_header\n1 2 3 4\n")
                .find("list"),
            std::string::npos);
  EXPECT_NE(error_of("ply\nformat ascii 1.0\nelement vertex 1\nproperty int128 x\nend_header\n").find("unknown property type"),
            std::string::npos);
  EXPECT_NE(error_of("ply\nformat ascii 1.0\nelement vertex 1\nproperty float x\nproperty float y\nproperty float z\n"
                     "end_header\n1 two 3\n")
                .find("not a number"),
            std::string::npos);
  EXPECT_NE(error_of("ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
                     "end_header\n1 2 3\n4 5\n")
                .find("truncated"),
            std::string::npos);
  EXPECT_NE(error_of("ply\nformat ascii 1.0\nelement vertex -1\nend_header\n").find("count"), std::string::npos);
  // A huge count must fail fast, not allocate or loop forever.
  std::string huge = "ply\nformat binary_little_endian 1.0\nelement vertex 18446744073\nproperty float x\n"
                     "property float y\nproperty float z\nend_header\n";
  put<float>(huge, 1.0f, false);
  EXPECT_NE(error_of(huge).find("truncated"), std::string::npos);
  EXPECT_TRUE(error_of("ply\nformat ascii 1.0\nelement junk 9223372036854775807\nelement vertex 0\nproperty float x\n"
                       "property float y\nproperty float z\nend_header\n")
                  .empty());
  std::string huge_list = "ply\nformat binary_little_endian 1.0\nelement face 1\nproperty list uint int idx\n"
                          "element vertex 1\nproperty float x\nproperty float y\nproperty float z\nend_header\n";
  put<std::uint32_t>(huge_list, 0xFFFFFFFFu, false);
  EXPECT_NE(error_of(huge_list).find("truncated"), std::string::npos);
  EXPECT_THROW(read_ply("/nonexistent/x.ply"), FileError);
}

TEST(Ply, DamagedInputNeverCrashes) {
  // Every prefix and many random mutations of valid files either parse or throw FileError
  // (run under ASan/UBSan in the sanitizer build).
  std::vector<std::string> seeds = {binary_with_faces(false, true), binary_with_faces(true, false),
                                    encode_ply(sample_cloud(5)),
                                    "ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int v\n"
                                    "element vertex 2\nproperty float x\nproperty float y\nproperty float z\n"
                                    "end_header\n3 0 1 2\n1 2 3\n4 5 6\n"};
  std::mt19937 rng(7);
  std::size_t parsed = 0, rejected = 0;
  for (const std::string& s : seeds) {
    for (std::size_t n = 0; n <= s.size(); ++n) {
      const std::string cut = s.substr(0, n);
      try {
        parse(cut);
        ++parsed;
      } catch (const FileError&) {
        ++rejected;
      }
    }
    for (int rep = 0; rep < 3000; ++rep) {
      std::string m = s;
      const int edits = 1 + rep % 4;
      for (int e = 0; e < edits; ++e) {
        const std::size_t pos = rng() % m.size();
        switch (rng() % 3) {
          case 0: m[pos] = static_cast<char>(rng() & 0xFF); break;
          case 1: m.erase(pos, 1 + rng() % 8); break;
          default: m.insert(pos, 1, static_cast<char>("0123456789 \n-"[rng() % 13])); break;
        }
        if (m.empty()) m = "p";
      }
      try {
        const Cloud c = parse(m);
        EXPECT_LE(c.size() * 3, m.size());
        ++parsed;
      } catch (const FileError&) {
        ++rejected;
      }
    }
  }
  EXPECT_GT(parsed, 0u);
  EXPECT_GT(rejected, 0u);
}

TEST(Ply, ReadsTheSharedScans) {
  const auto sets = test_util::shared_sets();
  if (sets.empty()) GTEST_SKIP() << "shared data not found at " << PCL_FUSER_SHARED_DATA;
  for (const auto& s : sets) {
    // name_map.txt: "scan_000.ply <source> <point count>".
    std::ifstream map(s + "/name_map.txt");
    std::string name, src;
    std::size_t count;
    int files = 0;
    while (map >> name >> src >> count) {
      const Cloud c = read_ply(s + "/" + name);
      EXPECT_EQ(c.size(), count) << s << "/" << name;
      std::size_t finite = 0;
      for (const auto& p : c) finite += p.allFinite();
      EXPECT_EQ(finite, c.size());
      ++files;
    }
    EXPECT_GE(files, 2) << s;
  }
}
