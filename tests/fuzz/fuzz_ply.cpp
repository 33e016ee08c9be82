// libFuzzer harness: PLY reader (parse_ply, the in-memory entry point of read_ply) and a
// write/read round trip of what it returns. Exceptions other than InvalidInput are findings.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>

#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/core/ply_io.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace pcl_fuser;
  Cloud cloud;
  try {
    cloud = parse_ply(reinterpret_cast<const char*>(data), size, "fuzz.ply");
  } catch (const InvalidInput&) {
    return 0;
  }
  // What was read must survive the writer and read back with the same point count (values as
  // float: the writer stores float32).
  const std::string bytes = encode_ply(cloud);
  const Cloud back = parse_ply(bytes.data(), bytes.size(), "roundtrip.ply");
  if (back.size() != cloud.size()) __builtin_trap();
  return 0;
}
