// Model config JSON, safetensors reader/writer (F16 conversion, malformed files), and the model
// loader's errors: each a clear message naming the problem, never a crash.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>

#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/engine/random_weights.hpp"
#include "pcl_fuser/engine/safetensors.hpp"
#include "pcl_fuser/engine/weights.hpp"

using namespace pcl_fuser;
using namespace pcl_fuser::engine;

namespace {

std::string temp_path(const std::string& name) {
  return ::testing::TempDir() + "engine_" + name + ".safetensors";
}

std::vector<std::uint8_t> read_bytes(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::vector<std::uint8_t>(std::istreambuf_iterator<char>(f), {});
}

void write_bytes(const std::string& path, const std::vector<std::uint8_t>& b) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  f.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
}

std::vector<std::uint8_t> with_header(const std::string& header, std::size_t data_bytes) {
  std::vector<std::uint8_t> b(8);
  const std::uint64_t n = header.size();
  std::memcpy(b.data(), &n, 8);
  b.insert(b.end(), header.begin(), header.end());
  b.resize(b.size() + data_bytes, 0);
  return b;
}

/// Writes a model file with arbitrary tensors/metadata (bypassing write_model_file's checks).
void write_custom(const std::string& path, const ModelFile& m, const std::string& config_json,
                  const std::string& role, const std::string& int_tensor = "") {
  SafetensorsWriter w;
  w.set_metadata("fuser_config", config_json);
  w.set_metadata("fuser_role", role);
  for (const auto& [name, t] : m.tensors) {
    if (name == int_tensor) {
      std::vector<std::int32_t> v(t.data.size(), 1);
      w.add_i32(name, t.shape, v.data());
    } else {
      w.add_f32(name, t.shape, t.data.data());
    }
  }
  w.write(path);
}

/// Expects read_model_file to throw FileError whose message contains every substring.
void expect_load_error(const std::string& path, const std::vector<std::string>& substrings,
                       const std::string& role = "") {
  try {
    read_model_file(path, role);
    FAIL() << "no error for " << path;
  } catch (const FileError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find(path), std::string::npos) << msg;
    for (const auto& s : substrings) EXPECT_NE(msg.find(s), std::string::npos) << msg << " lacks " << s;
  }
}

void expect_parse_error(const std::vector<std::uint8_t>& bytes, const std::string& substring) {
  try {
    SafetensorsFile::from_bytes(bytes, "mem.safetensors");
    FAIL() << "no error, expected " << substring;
  } catch (const FileError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("mem.safetensors"), std::string::npos) << msg;
    EXPECT_NE(msg.find(substring), std::string::npos) << msg << " lacks " << substring;
  }
}

}  // namespace

TEST(EngineModelFile, ConfigJsonRoundTripAndPresets) {
  for (const ModelConfig& c : {ModelConfig::tiny(), ModelConfig::small(), ModelConfig::large()}) {
    EXPECT_EQ(ModelConfig::from_json(c.to_json()), c) << c.name;
    EXPECT_EQ(c.final_stride(), 1 << (int(c.enc_channels.size()) - 1));
  }
  EXPECT_EQ(ModelConfig::small().final_stride(), 8);
  EXPECT_EQ(ModelConfig::large().final_stride(), 16);
  EXPECT_EQ(ModelConfig::large().voxel * 16, 0.4);
  const std::int64_t small = ModelConfig::small().num_parameters();
  EXPECT_GT(small, 10'000'000);
  EXPECT_LT(small, 20'000'000);
  EXPECT_GT(ModelConfig::large().num_parameters(), 400'000'000);
  EXPECT_LT(ModelConfig::tiny().num_parameters(), 300'000);
  // the spec's example JSON parses to tiny
  const std::string spec =
      R"({"name": "tiny", "voxel": 0.05, "in_channels": 4, "enc_channels": [8, 16, 32, 32],
          "dim": 32, "heads": 2, "blocks": 2, "registers": 5, "mlp_ratio": 4,
          "pe_min_wavelength": 0.5, "pe_max_wavelength": 50.0,
          "head_blocks": 2, "head_res_blocks": 2, "world_head": true,
          "bn_eps": 1e-5, "ln_eps": 1e-6, "qk_ln_eps": 1e-5})";
  EXPECT_EQ(ModelConfig::from_json(spec), ModelConfig::tiny());
}

TEST(EngineModelFile, ConfigValidation) {
  auto expect_bad = [](const std::string& json, const std::string& what) {
    try {
      ModelConfig::from_json(json);
      FAIL() << json;
    } catch (const InvalidInput& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  std::string j = ModelConfig::tiny().to_json();
  expect_bad(j.substr(0, j.size() - 1) + R"(,"dropout":0.1})", "unknown field 'dropout'");
  expect_bad("[1,2]", "not a JSON object");
  expect_bad("{oops", "not valid JSON");
  ModelConfig c = ModelConfig::tiny();
  c.heads = 3;  // 32 % 3 != 0
  expect_bad(c.to_json(), "heads");
  c = ModelConfig::tiny();
  c.blocks = 1;
  expect_bad(c.to_json(), "blocks");
  c = ModelConfig::tiny();
  c.enc_channels = {8};
  expect_bad(c.to_json(), "enc_channels");
  c = ModelConfig::tiny();
  c.voxel = -1;
  expect_bad(c.to_json(), "voxel");
  std::string missing = ModelConfig::tiny().to_json();
  missing.replace(missing.find("\"dim\""), 5, "\"dimm\"");
  expect_bad(missing, "unknown field 'dimm'");
  EXPECT_THROW(ModelConfig::preset("huge"), InvalidInput);
}

TEST(EngineModelFile, HalfConversion) {
  EXPECT_EQ(half_to_float(0x3c00), 1.0f);
  EXPECT_EQ(half_to_float(0xc000), -2.0f);
  EXPECT_EQ(half_to_float(0x7bff), 65504.0f);
  EXPECT_EQ(half_to_float(0x0001), std::ldexp(1.0f, -24));  // smallest subnormal
  EXPECT_EQ(half_to_float(0x03ff), std::ldexp(1023.0f, -24));  // largest subnormal
  EXPECT_EQ(half_to_float(0x0400), std::ldexp(1.0f, -14));   // smallest normal
  EXPECT_TRUE(std::isinf(half_to_float(0x7c00)) && half_to_float(0x7c00) > 0);
  EXPECT_TRUE(std::isinf(half_to_float(0xfc00)) && half_to_float(0xfc00) < 0);
  EXPECT_TRUE(std::isnan(half_to_float(0x7e00)));
  EXPECT_TRUE(std::signbit(half_to_float(0x8000)));
  // every half round-trips through float
  for (std::uint32_t h = 0; h < 0x10000; ++h) {
    const float f = half_to_float(static_cast<std::uint16_t>(h));
    if (std::isnan(f)) {
      EXPECT_TRUE(std::isnan(half_to_float(float_to_half(f))));
      continue;
    }
    ASSERT_EQ(float_to_half(f), h) << std::hex << h;
  }
  EXPECT_EQ(float_to_half(1e6f), 0x7c00);          // overflow -> inf
  EXPECT_EQ(float_to_half(1.0f + 1.0f / 4096), 0x3c00);  // below half an ulp: rounds down
  EXPECT_EQ(float_to_half(std::ldexp(1.0f, -26)), 0x0000);
}

TEST(EngineModelFile, SafetensorsRoundTrip) {
  SafetensorsWriter w;
  const std::vector<float> f{1.5f, -2.0f, 3.25f, 0.0f, 1e-6f, 7.0f};
  const std::vector<std::int32_t> i{-1, 2, 2147483647};
  w.set_metadata("k", "v");
  w.add_f32("a.f32", {2, 3}, f.data());
  w.add_f16("b.f16", {6}, f.data());
  w.add_i32("c.i32", {3, 1}, i.data());
  w.add_f32("empty", {0, 4}, nullptr);
  const std::string path = temp_path("roundtrip");
  w.write(path);
  const SafetensorsFile r = SafetensorsFile::open(path);
  EXPECT_EQ(r.metadata().at("k"), "v");
  EXPECT_EQ(r.info("a.f32").shape, (std::vector<std::int64_t>{2, 3}));
  EXPECT_EQ(r.to_float("a.f32"), f);
  const auto h = r.to_float("b.f16");
  for (std::size_t k = 0; k < f.size(); ++k) EXPECT_NEAR(h[k], f[k], 1e-3 * std::fabs(f[k]) + 1e-7);
  EXPECT_EQ(r.to_int32("c.i32"), i);
  EXPECT_EQ(r.info("empty").numel(), 0);
  EXPECT_THROW(r.to_int32("a.f32"), FileError);
  EXPECT_THROW(r.info("nope"), FileError);
  EXPECT_EQ(SafetensorsFile::from_bytes(w.serialize(), "x").to_float("a.f32"), f);
  std::remove(path.c_str());
}

TEST(EngineModelFile, MalformedSafetensors) {
  expect_parse_error({1, 2, 3}, "truncated");
  {
    auto b = with_header("{}", 0);
    const std::uint64_t n = 1000;
    std::memcpy(b.data(), &n, 8);
    expect_parse_error(b, "header length 1000 beyond file size");
  }
  expect_parse_error(with_header("{\"a\": ", 0), "not valid JSON");
  expect_parse_error(with_header("[1]", 0), "not a JSON object");
  expect_parse_error(with_header(R"({"t":{"dtype":"Q8","shape":[1],"data_offsets":[0,1]}})", 1),
                     "tensor 't': unsupported dtype 'Q8'");
  expect_parse_error(with_header(R"({"t":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}})", 4),
                     "tensor 't': data_offsets [0, 8] out of range");
  expect_parse_error(with_header(R"({"t":{"dtype":"F32","shape":[3],"data_offsets":[0,8]}})", 8),
                     "tensor 't': data_offsets span 8 bytes but dtype F32 and shape need 12");
  expect_parse_error(with_header(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},)"
                                 R"("b":{"dtype":"F32","shape":[1],"data_offsets":[4,8]}})", 8),
                     "overlaps");
  expect_parse_error(with_header(R"({"t":{"dtype":"F32","shape":[-1],"data_offsets":[0,0]}})", 0),
                     "shape entries must be non-negative");
  expect_parse_error(with_header(R"({"t":{"dtype":"F32","shape":[4294967296,4294967296,4294967296],"data_offsets":[0,0]}})", 0),
                     "shape");
  expect_parse_error(with_header(R"({"t":{"dtype":"F32","shape":[1],"data_offsets":[8,4]}})", 8),
                     "begin > end");
  expect_parse_error(with_header(R"({"__metadata__":{"a":1}})", 0), "not a string");
  expect_parse_error(with_header(R"({"t":{"dtype":"F32","shape":[1]}})", 4), "data_offsets");
  EXPECT_THROW(SafetensorsFile::open("/nonexistent/x.safetensors"), FileError);
}

TEST(EngineModelFile, ModelRoundTripF32AndF16) {
  const ModelFile m = random_model(ModelConfig::tiny(), 1, "surrogate");
  const std::string p32 = temp_path("tiny32"), p16 = temp_path("tiny16");
  write_model_file(m, p32, false);
  write_model_file(m, p16, true);
  const ModelFile a = read_model_file(p32, "surrogate");
  const ModelFile b = read_model_file(p16);
  EXPECT_EQ(a.config, m.config);
  EXPECT_EQ(a.role, "surrogate");
  ASSERT_EQ(a.tensors.size(), m.config.expected_tensors().size());
  for (const auto& [name, t] : m.tensors) {
    EXPECT_EQ(a.tensors.at(name).data, t.data) << name;
    for (std::size_t k = 0; k < t.data.size(); ++k)
      ASSERT_NEAR(b.tensors.at(name).data[k], t.data[k], 1e-3 * std::fabs(t.data[k]) + 1e-7) << name;
  }
  EXPECT_GT(read_bytes(p32).size(), read_bytes(p16).size() * 19 / 10);
  std::remove(p32.c_str());
  std::remove(p16.c_str());
}

TEST(EngineModelFile, LoaderErrors) {
  const ModelConfig cfg = ModelConfig::tiny();
  const ModelFile good = random_model(cfg, 2);
  const std::string path = temp_path("bad");
  write_model_file(good, path);
  const std::vector<std::uint8_t> bytes = read_bytes(path);

  // truncated file: offsets out of range
  write_bytes(path, std::vector<std::uint8_t>(bytes.begin(), bytes.begin() + bytes.size() - 100));
  expect_load_error(path, {"out of range"});
  // cut inside the header
  write_bytes(path, std::vector<std::uint8_t>(bytes.begin(), bytes.begin() + 40));
  expect_load_error(path, {"header length", "beyond file size"});
  // header length beyond the file
  {
    auto b = bytes;
    const std::uint64_t n = b.size() * 2;
    std::memcpy(b.data(), &n, 8);
    write_bytes(path, b);
    expect_load_error(path, {"beyond file size"});
  }
  // wrong dtype
  write_custom(path, good, cfg.to_json(), "prior", "decoder.1.mlp.fc2.weight");
  expect_load_error(path, {"'decoder.1.mlp.fc2.weight'", "dtype I32", "expected F32"});
  // missing tensor
  {
    ModelFile m = good;
    m.tensors.erase("pose_head.res.1.fc2.bias");
    write_custom(path, m, cfg.to_json(), "prior");
    expect_load_error(path, {"missing tensor 'pose_head.res.1.fc2.bias'", "[32]"});
  }
  // extra tensor
  {
    ModelFile m = good;
    m.tensors["encoder.stem.bn.num_batches_tracked"] = Tensor{{1}, {0.0f}};
    write_custom(path, m, cfg.to_json(), "prior");
    expect_load_error(path, {"unexpected tensor 'encoder.stem.bn.num_batches_tracked'"});
  }
  // shape mismatch
  {
    ModelFile m = good;
    m.tensors["decoder.0.attn.qkv.weight"] = Tensor{{96, 31}, std::vector<float>(96 * 31, 0.1f)};
    write_custom(path, m, cfg.to_json(), "prior");
    expect_load_error(path, {"'decoder.0.attn.qkv.weight'", "shape [96, 31]", "expected [96, 32]"});
  }
  // config mismatch: the metadata describes another model than the tensors
  {
    ModelConfig other = cfg;
    other.dim = 48;
    other.heads = 4;
    write_custom(path, good, other.to_json(), "prior");
    expect_load_error(path, {"shape", "expected"});
    other = cfg;
    other.world_head = false;
    write_custom(path, good, other.to_json(), "prior");
    expect_load_error(path, {"unexpected tensor 'world_head."});
  }
  // bad / missing config
  write_custom(path, good, R"({"name":"tiny"})", "prior");
  expect_load_error(path, {"bad fuser_config", "missing field"});
  {
    SafetensorsWriter w;
    w.add_f32("x", {1}, good.tensors.begin()->second.data.data());
    w.write(path);
    expect_load_error(path, {"fuser_config"});
  }
  // wrong role, and a role that is neither prior nor surrogate
  write_model_file(good, path);
  EXPECT_NO_THROW(read_model_file(path, "prior"));
  expect_load_error(path, {"role is 'prior'", "'surrogate' model was expected"}, "surrogate");
  write_custom(path, good, cfg.to_json(), "teacher");
  expect_load_error(path, {"fuser_role", "teacher"});
  // non-finite weights
  {
    ModelFile m = good;
    m.tensors["token_proj.bias"].data[3] = std::numeric_limits<float>::quiet_NaN();
    write_custom(path, m, cfg.to_json(), "prior");
    expect_load_error(path, {"'token_proj.bias'", "non-finite"});
  }
  std::remove(path.c_str());
}

TEST(EngineModelFile, RandomBytesNeverCrash) {
  // A light in-test fuzz: random mutations of a valid file either load or throw FileError.
  const ModelFile good = random_model(ModelConfig::tiny(), 3);
  const std::string path = temp_path("fuzz");
  write_model_file(good, path);
  const std::vector<std::uint8_t> bytes = read_bytes(path);
  std::uint64_t header_len;
  std::memcpy(&header_len, bytes.data(), 8);
  std::uint64_t s = 12345;
  auto next = [&s]() { s ^= s << 13; s ^= s >> 7; s ^= s << 17; return s; };
  int errors = 0;
  for (int iter = 0; iter < 300; ++iter) {
    std::vector<std::uint8_t> b = bytes;
    const int edits = 1 + int(next() % 4);
    for (int e = 0; e < edits; ++e) {
      const std::size_t pos = next() % (8 + header_len);  // mutate the length/header
      b[pos] = static_cast<std::uint8_t>(next());
    }
    if (next() % 5 == 0) b.resize(next() % b.size());
    try {
      const SafetensorsFile f = SafetensorsFile::from_bytes(b, "fuzz");
      for (const auto& n : f.names()) (void)f.to_float(n);
    } catch (const FileError&) {
      ++errors;
    }
  }
  EXPECT_GT(errors, 0);
  std::remove(path.c_str());
}
