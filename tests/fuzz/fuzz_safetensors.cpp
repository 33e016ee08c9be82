// libFuzzer harness: safetensors parser (SafetensorsFile::from_bytes) + tensor conversions +
// the model config JSON in the metadata. Any exception other than InvalidInput (FileError is
// one) escapes and counts as a finding, as do sanitizer reports.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/engine/model_config.hpp"
#include "pcl_fuser/engine/safetensors.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace pcl_fuser;
  try {
    auto f = engine::SafetensorsFile::from_bytes(std::vector<std::uint8_t>(data, data + size),
                                                 "fuzz.safetensors");
    for (const auto& name : f.names()) {
      const auto& info = f.info(name);
      (void)f.raw(name);
      try {
        const auto v = f.to_float(name);
        if (static_cast<std::int64_t>(v.size()) != info.numel()) __builtin_trap();
      } catch (const InvalidInput&) {
      }
      try {
        const auto v = f.to_int32(name);
        if (static_cast<std::int64_t>(v.size()) != info.numel()) __builtin_trap();
      } catch (const InvalidInput&) {
      }
    }
    const auto it = f.metadata().find("fuser_config");
    if (it != f.metadata().end()) {
      const auto config = engine::ModelConfig::from_json(it->second);
      (void)config.expected_tensors();
    }
  } catch (const InvalidInput&) {
  }
  return 0;
}
