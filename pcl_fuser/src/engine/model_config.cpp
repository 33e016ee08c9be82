#include "pcl_fuser/engine/model_config.hpp"

#include <cmath>
#include <nlohmann/json.hpp>
#include <set>

#include "pcl_fuser/core/error.hpp"

namespace pcl_fuser::engine {
namespace {

using nlohmann::json;

const char* const kFields[] = {"name", "voxel", "in_channels", "enc_channels", "dim", "heads",
                               "blocks", "registers", "mlp_ratio", "pe_min_wavelength",
                               "pe_max_wavelength", "head_blocks", "head_res_blocks",
                               "world_head", "bn_eps", "ln_eps", "qk_ln_eps"};

void fail(const std::string& what) { throw InvalidInput("model config: " + what); }

const json& field(const json& j, const char* key) {
  auto it = j.find(key);
  if (it == j.end()) fail(std::string("missing field '") + key + "'");
  return *it;
}

int get_int(const json& j, const char* key) {
  const json& v = field(j, key);
  if (!v.is_number_integer()) fail(std::string("field '") + key + "' must be an integer");
  const auto x = v.get<std::int64_t>();
  if (x < -(1LL << 30) || x > (1LL << 30)) fail(std::string("field '") + key + "' out of range");
  return static_cast<int>(x);
}

double get_double(const json& j, const char* key) {
  const json& v = field(j, key);
  if (!v.is_number()) fail(std::string("field '") + key + "' must be a number");
  return v.get<double>();
}

void add_bn(std::vector<TensorSpec>& out, const std::string& prefix, int c) {
  for (const char* p : {"weight", "bias", "running_mean", "running_var"})
    out.push_back({prefix + "." + p, {c}});
}

void add_linear(std::vector<TensorSpec>& out, const std::string& prefix, int out_dim, int in_dim) {
  out.push_back({prefix + ".weight", {out_dim, in_dim}});
  out.push_back({prefix + ".bias", {out_dim}});
}

void add_norm(std::vector<TensorSpec>& out, const std::string& prefix, int c) {
  out.push_back({prefix + ".weight", {c}});
  out.push_back({prefix + ".bias", {c}});
}

/// An attention + MLP block; aggregator blocks also have q/k norms and LayerScale.
void add_block(std::vector<TensorSpec>& out, const std::string& p, const ModelConfig& c,
               bool aggregator) {
  const int d = c.dim;
  add_norm(out, p + ".norm1", d);
  add_linear(out, p + ".attn.qkv", 3 * d, d);
  if (aggregator) {
    add_norm(out, p + ".attn.q_norm", c.head_dim());
    add_norm(out, p + ".attn.k_norm", c.head_dim());
  }
  add_linear(out, p + ".attn.proj", d, d);
  if (aggregator) out.push_back({p + ".ls1.gamma", {d}});
  add_norm(out, p + ".norm2", d);
  add_linear(out, p + ".mlp.fc1", c.mlp_hidden(), d);
  add_linear(out, p + ".mlp.fc2", d, c.mlp_hidden());
  if (aggregator) out.push_back({p + ".ls2.gamma", {d}});
}

}  // namespace

ModelConfig ModelConfig::tiny() { return ModelConfig{}; }

ModelConfig ModelConfig::small() {
  ModelConfig c;
  c.name = "small";
  c.enc_channels = {32, 64, 128, 256};
  c.dim = 256;
  c.heads = 8;
  c.blocks = 8;
  return c;
}

ModelConfig ModelConfig::large() {
  ModelConfig c;
  c.name = "large";
  c.voxel = 0.025;
  c.enc_channels = {64, 128, 256, 512, 1024};
  c.dim = 1024;
  c.heads = 16;
  c.blocks = 32;
  return c;
}

ModelConfig ModelConfig::preset(const std::string& name) {
  if (name == "tiny") return tiny();
  if (name == "small") return small();
  if (name == "large") return large();
  throw InvalidInput("unknown model config preset '" + name + "' (expected tiny, small or large)");
}

ModelConfig ModelConfig::from_json(const std::string& text) {
  json j = json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded()) fail("not valid JSON");
  if (!j.is_object()) fail("not a JSON object");
  const std::set<std::string> known(std::begin(kFields), std::end(kFields));
  for (auto it = j.begin(); it != j.end(); ++it)
    if (!known.count(it.key())) fail("unknown field '" + it.key() + "'");

  ModelConfig c;
  const json& name = field(j, "name");
  if (!name.is_string()) fail("field 'name' must be a string");
  c.name = name.get<std::string>();
  c.voxel = get_double(j, "voxel");
  c.in_channels = get_int(j, "in_channels");
  const json& enc = field(j, "enc_channels");
  if (!enc.is_array()) fail("field 'enc_channels' must be an array of integers");
  c.enc_channels.clear();
  for (const json& v : enc) {
    if (!v.is_number_integer()) fail("field 'enc_channels' must be an array of integers");
    const auto x = v.get<std::int64_t>();
    if (x <= 0 || x > (1 << 20)) fail("enc_channels entries must be in [1, 2^20]");
    c.enc_channels.push_back(static_cast<int>(x));
  }
  c.dim = get_int(j, "dim");
  c.heads = get_int(j, "heads");
  c.blocks = get_int(j, "blocks");
  c.registers = get_int(j, "registers");
  c.mlp_ratio = get_int(j, "mlp_ratio");
  c.pe_min_wavelength = get_double(j, "pe_min_wavelength");
  c.pe_max_wavelength = get_double(j, "pe_max_wavelength");
  c.head_blocks = get_int(j, "head_blocks");
  c.head_res_blocks = get_int(j, "head_res_blocks");
  const json& wh = field(j, "world_head");
  if (!wh.is_boolean()) fail("field 'world_head' must be a boolean");
  c.world_head = wh.get<bool>();
  c.bn_eps = get_double(j, "bn_eps");
  c.ln_eps = get_double(j, "ln_eps");
  c.qk_ln_eps = get_double(j, "qk_ln_eps");
  c.validate();
  return c;
}

std::string ModelConfig::to_json() const {
  json j;
  j["name"] = name;
  j["voxel"] = voxel;
  j["in_channels"] = in_channels;
  j["enc_channels"] = enc_channels;
  j["dim"] = dim;
  j["heads"] = heads;
  j["blocks"] = blocks;
  j["registers"] = registers;
  j["mlp_ratio"] = mlp_ratio;
  j["pe_min_wavelength"] = pe_min_wavelength;
  j["pe_max_wavelength"] = pe_max_wavelength;
  j["head_blocks"] = head_blocks;
  j["head_res_blocks"] = head_res_blocks;
  j["world_head"] = world_head;
  j["bn_eps"] = bn_eps;
  j["ln_eps"] = ln_eps;
  j["qk_ln_eps"] = qk_ln_eps;
  return j.dump();
}

void ModelConfig::validate() const {
  auto positive_finite = [](double v) { return std::isfinite(v) && v > 0.0; };
  if (!positive_finite(voxel)) fail("voxel must be a positive finite number");
  if (in_channels != 4) fail("in_channels must be 4 (feature [1, x, y, z])");
  if (enc_channels.size() < 2 || enc_channels.size() > 10)
    fail("enc_channels must have 2 to 10 entries (stem + strided levels)");
  for (int c : enc_channels)
    if (c <= 0 || c > (1 << 20)) fail("enc_channels entries must be in [1, 2^20]");
  if (dim <= 0 || dim > (1 << 16)) fail("dim must be in [1, 65536]");
  if (heads <= 0 || dim % heads != 0) fail("heads must be positive and divide dim");
  if (blocks < 2 || blocks > 1024) fail("blocks must be in [2, 1024] (the pose head reads the last two)");
  if (registers < 0 || registers > 1024) fail("registers must be in [0, 1024]");
  if (mlp_ratio <= 0 || mlp_ratio > 64) fail("mlp_ratio must be in [1, 64]");
  if (!positive_finite(pe_min_wavelength) || !positive_finite(pe_max_wavelength) ||
      pe_max_wavelength < pe_min_wavelength)
    fail("pe wavelengths must be positive, finite, with pe_min_wavelength <= pe_max_wavelength");
  if (head_blocks < 0 || head_blocks > 64) fail("head_blocks must be in [0, 64]");
  if (head_res_blocks < 0 || head_res_blocks > 64) fail("head_res_blocks must be in [0, 64]");
  if (!positive_finite(bn_eps)) fail("bn_eps must be positive");
  if (!positive_finite(ln_eps)) fail("ln_eps must be positive");
  if (!positive_finite(qk_ln_eps)) fail("qk_ln_eps must be positive");
}

std::vector<TensorSpec> ModelConfig::expected_tensors() const {
  std::vector<TensorSpec> t;
  const int c0 = enc_channels[0];
  t.push_back({"encoder.stem.conv.weight", {27, in_channels, c0}});
  add_bn(t, "encoder.stem.bn", c0);
  for (int l = 0; l < levels(); ++l) {
    const std::string p = "encoder.levels." + std::to_string(l);
    const int ci = enc_channels[l], co = enc_channels[l + 1];
    t.push_back({p + ".down.conv.weight", {27, ci, co}});
    add_bn(t, p + ".down.bn", co);
    t.push_back({p + ".res.conv1.weight", {27, co, co}});
    add_bn(t, p + ".res.bn1", co);
    t.push_back({p + ".res.conv2.weight", {27, co, co}});
    add_bn(t, p + ".res.bn2", co);
  }
  add_linear(t, "token_proj", dim, encoder_out_channels());
  t.push_back({"register_token", {1, 1, registers, dim}});
  for (int i = 0; i < blocks; ++i) add_block(t, "decoder." + std::to_string(i), *this, true);
  add_linear(t, "pose_head.proj_in", dim, 2 * dim);
  for (int k = 0; k < head_blocks; ++k)
    add_block(t, "pose_head.blocks." + std::to_string(k), *this, false);
  add_linear(t, "pose_head.proj_mid", dim, dim);
  for (int k = 0; k < head_res_blocks; ++k)
    for (const char* fc : {"fc1", "fc2", "fc3"})
      add_linear(t, "pose_head.res." + std::to_string(k) + "." + fc, dim, dim);
  add_linear(t, "pose_head.mlp.fc1", dim, dim);
  add_linear(t, "pose_head.mlp.fc2", dim, dim);
  add_linear(t, "pose_head.fc_t", 3, dim);
  add_linear(t, "pose_head.fc_rot", 9, dim);
  if (world_head) {
    add_linear(t, "world_head.fc1", dim, 2 * dim);
    add_linear(t, "world_head.fc2", dim, dim);
    add_linear(t, "world_head.fc3", 4, dim);
  }
  return t;
}

std::int64_t ModelConfig::num_parameters() const {
  std::int64_t n = 0;
  for (const TensorSpec& s : expected_tensors()) {
    std::int64_t k = 1;
    for (auto d : s.shape) k *= d;
    n += k;
  }
  return n;
}

bool ModelConfig::operator==(const ModelConfig& o) const {
  return name == o.name && voxel == o.voxel && in_channels == o.in_channels &&
         enc_channels == o.enc_channels && dim == o.dim && heads == o.heads &&
         blocks == o.blocks && registers == o.registers && mlp_ratio == o.mlp_ratio &&
         pe_min_wavelength == o.pe_min_wavelength && pe_max_wavelength == o.pe_max_wavelength &&
         head_blocks == o.head_blocks && head_res_blocks == o.head_res_blocks &&
         world_head == o.world_head && bn_eps == o.bn_eps && ln_eps == o.ln_eps &&
         qk_ln_eps == o.qk_ln_eps;
}

}  // namespace pcl_fuser::engine
