#include "pcl_fuser/engine/weights.hpp"

#include <cmath>
#include <set>
#include <sstream>

#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/engine/safetensors.hpp"

namespace pcl_fuser::engine {
namespace {

std::string shape_str(const std::vector<std::int64_t>& s) {
  std::ostringstream o;
  o << "[";
  for (std::size_t i = 0; i < s.size(); ++i) o << (i ? ", " : "") << s[i];
  o << "]";
  return o.str();
}

/// Takes tensors out of a ModelFile by name, converting to the inference layouts.
class Builder {
 public:
  explicit Builder(ModelFile& m) : m_(m) {}

  std::vector<float> take(const std::string& name) {
    auto it = m_.tensors.find(name);
    if (it == m_.tensors.end()) throw InvalidInput("model: missing tensor '" + name + "'");
    std::vector<float> v = std::move(it->second.data);
    m_.tensors.erase(it);
    return v;
  }

  Eigen::VectorXf vec(const std::string& name) {
    const std::vector<float> v = take(name);
    return Eigen::Map<const Eigen::VectorXf>(v.data(), static_cast<Eigen::Index>(v.size()));
  }

  Linear linear(const std::string& p, int out, int in) {
    Linear l;
    const std::vector<float> w = take(p + ".weight");
    l.set_weight(Eigen::Map<const MatrixRM>(w.data(), out, in));
    l.bias = vec(p + ".bias");
    return l;
  }

  LayerNorm norm(const std::string& p, double eps) {
    LayerNorm n;
    n.weight = vec(p + ".weight");
    n.bias = vec(p + ".bias");
    n.eps = eps;
    return n;
  }

  /// conv [27, cin, cout] with BatchNorm folded: W' = W * g, b' = bias - mean * g.
  SparseConv conv_bn(const std::string& conv, const std::string& bn, int cin, int cout) {
    const std::vector<float> w = take(conv + ".weight");
    const Eigen::VectorXf gamma = vec(bn + ".weight"), beta = vec(bn + ".bias"),
                          mean = vec(bn + ".running_mean"), var = vec(bn + ".running_var");
    SparseConv c;
    c.weight = Eigen::Map<const MatrixRM>(w.data(), kKernelVolume * cin, cout);
    c.bias.resize(cout);
    Eigen::RowVectorXf scale(cout);
    const double eps = m_.config.bn_eps;
    for (int o = 0; o < cout; ++o) {
      const double g = double(gamma[o]) / std::sqrt(double(var[o]) + eps);
      scale[o] = static_cast<float>(g);
      c.bias[o] = static_cast<float>(double(beta[o]) - double(mean[o]) * g);
    }
    c.weight.array().rowwise() *= scale.array();  // row by row: contiguous, unlike column scaling
    return c;
  }

  TransformerBlock block(const std::string& p, bool aggregator) {
    const ModelConfig& c = m_.config;
    const int d = c.dim;
    TransformerBlock b;
    b.heads = c.heads;
    b.norm1 = norm(p + ".norm1", c.ln_eps);
    b.qkv = linear(p + ".attn.qkv", 3 * d, d);
    b.qk_norm = aggregator;
    if (aggregator) {
      b.q_norm = norm(p + ".attn.q_norm", c.qk_ln_eps);
      b.k_norm = norm(p + ".attn.k_norm", c.qk_ln_eps);
    }
    b.proj = linear(p + ".attn.proj", d, d);
    b.layer_scale = aggregator;
    if (aggregator) b.ls1 = vec(p + ".ls1.gamma");
    b.norm2 = norm(p + ".norm2", c.ln_eps);
    b.fc1 = linear(p + ".mlp.fc1", c.mlp_hidden(), d);
    b.fc2 = linear(p + ".mlp.fc2", d, c.mlp_hidden());
    if (aggregator) b.ls2 = vec(p + ".ls2.gamma");
    return b;
  }

 private:
  ModelFile& m_;
};

}  // namespace

void check_role(const std::string& role, const std::string& source) {
  if (role != "prior" && role != "surrogate")
    throw FileError(source, "fuser_role must be 'prior' or 'surrogate', found '" + role + "'");
}

void check_tensors(const ModelConfig& config, const TensorMap& tensors, const std::string& source) {
  std::set<std::string> expected_names;
  for (const TensorSpec& s : config.expected_tensors()) {
    expected_names.insert(s.name);
    auto it = tensors.find(s.name);
    if (it == tensors.end())
      throw FileError(source, "missing tensor '" + s.name + "' (expected shape " +
                                  shape_str(s.shape) + ")");
    if (it->second.shape != s.shape)
      throw FileError(source, "tensor '" + s.name + "' has shape " + shape_str(it->second.shape) +
                                  ", expected " + shape_str(s.shape) + " for config '" +
                                  config.name + "'");
    std::int64_t n = 1;
    for (auto d : s.shape) n *= d;
    if (static_cast<std::int64_t>(it->second.data.size()) != n)
      throw FileError(source, "tensor '" + s.name + "' holds " +
                                  std::to_string(it->second.data.size()) + " values, expected " +
                                  std::to_string(n));
  }
  for (const auto& [name, t] : tensors)
    if (!expected_names.count(name))
      throw FileError(source, "unexpected tensor '" + name + "' (shape " + shape_str(t.shape) +
                                  ") not part of config '" + config.name + "'");
}

ModelFile read_model_file(const std::string& path, const std::string& expected_role) {
  const SafetensorsFile file = SafetensorsFile::open(path);
  ModelFile m;
  auto cfg = file.metadata().find("fuser_config");
  if (cfg == file.metadata().end())
    throw FileError(path, "no __metadata__.fuser_config (not a FUSER model file)");
  try {
    m.config = ModelConfig::from_json(cfg->second);
  } catch (const InvalidInput& e) {
    throw FileError(path, std::string("bad fuser_config: ") + e.what());
  }
  auto role = file.metadata().find("fuser_role");
  if (role == file.metadata().end()) throw FileError(path, "no __metadata__.fuser_role");
  m.role = role->second;
  check_role(m.role, path);
  if (!expected_role.empty() && m.role != expected_role)
    throw FileError(path, "model role is '" + m.role + "' but a '" + expected_role +
                              "' model was expected");

  std::set<std::string> expected_names;
  for (const TensorSpec& s : m.config.expected_tensors()) {
    expected_names.insert(s.name);
    if (!file.contains(s.name))
      throw FileError(path, "missing tensor '" + s.name + "' (expected shape " +
                                shape_str(s.shape) + ")");
    const TensorInfo& info = file.info(s.name);
    if (info.dtype != DType::F32 && info.dtype != DType::F16 && info.dtype != DType::BF16)
      throw FileError(path, "tensor '" + s.name + "' has dtype " + dtype_name(info.dtype) +
                                ", expected F32, F16 or BF16");
    if (info.shape != s.shape)
      throw FileError(path, "tensor '" + s.name + "' has shape " + shape_str(info.shape) +
                                ", expected " + shape_str(s.shape) + " for config '" +
                                m.config.name + "'");
  }
  for (const std::string& name : file.names())
    if (!expected_names.count(name))
      throw FileError(path, "unexpected tensor '" + name + "' (shape " +
                                shape_str(file.info(name).shape) + ", dtype " +
                                dtype_name(file.info(name).dtype) + ") not part of config '" +
                                m.config.name + "'");
  for (const TensorSpec& s : m.config.expected_tensors()) {
    Tensor t;
    t.shape = s.shape;
    t.data = file.to_float(s.name);
    for (float v : t.data)
      if (!std::isfinite(v)) throw FileError(path, "tensor '" + s.name + "' has non-finite values");
    m.tensors.emplace(s.name, std::move(t));
  }
  return m;
}

void write_model_file(const ModelFile& model, const std::string& path, bool f16) {
  model.config.validate();
  check_role(model.role, path);
  check_tensors(model.config, model.tensors, path);
  SafetensorsWriter w;
  w.set_metadata("fuser_config", model.config.to_json());
  w.set_metadata("fuser_role", model.role);
  for (const TensorSpec& s : model.config.expected_tensors()) {
    const Tensor& t = model.tensors.at(s.name);
    if (f16) w.add_f16(s.name, t.shape, t.data.data());
    else w.add_f32(s.name, t.shape, t.data.data());
  }
  w.write(path);
}

Network build_network(ModelFile m) {
  m.config.validate();
  check_role(m.role, "model");
  check_tensors(m.config, m.tensors, "model");
  const ModelConfig& c = m.config;
  Builder b(m);
  Network net;
  net.config = c;
  net.role = m.role;
  const auto& ch = c.enc_channels;
  net.encoder.stem = b.conv_bn("encoder.stem.conv", "encoder.stem.bn", c.in_channels, ch[0]);
  for (int l = 0; l < c.levels(); ++l) {
    const std::string p = "encoder.levels." + std::to_string(l);
    EncoderLevel level;
    level.down = b.conv_bn(p + ".down.conv", p + ".down.bn", ch[l], ch[l + 1]);
    level.res.conv1 = b.conv_bn(p + ".res.conv1", p + ".res.bn1", ch[l + 1], ch[l + 1]);
    level.res.conv2 = b.conv_bn(p + ".res.conv2", p + ".res.bn2", ch[l + 1], ch[l + 1]);
    net.encoder.levels.push_back(std::move(level));
  }
  net.tokens.proj = b.linear("token_proj", c.dim, c.encoder_out_channels());
  {
    const std::vector<float> r = b.take("register_token");
    net.tokens.registers = Eigen::Map<const MatrixRM>(r.data(), c.registers, c.dim);
  }
  for (int i = 0; i < c.blocks; ++i)
    net.decoder.push_back(b.block("decoder." + std::to_string(i), true));
  PoseHead& h = net.pose_head;
  h.proj_in = b.linear("pose_head.proj_in", c.dim, 2 * c.dim);
  for (int k = 0; k < c.head_blocks; ++k)
    h.blocks.push_back(b.block("pose_head.blocks." + std::to_string(k), false));
  h.proj_mid = b.linear("pose_head.proj_mid", c.dim, c.dim);
  for (int k = 0; k < c.head_res_blocks; ++k) {
    const std::string p = "pose_head.res." + std::to_string(k);
    h.res.push_back({b.linear(p + ".fc1", c.dim, c.dim), b.linear(p + ".fc2", c.dim, c.dim),
                     b.linear(p + ".fc3", c.dim, c.dim)});
  }
  h.mlp_fc1 = b.linear("pose_head.mlp.fc1", c.dim, c.dim);
  h.mlp_fc2 = b.linear("pose_head.mlp.fc2", c.dim, c.dim);
  h.fc_t = b.linear("pose_head.fc_t", 3, c.dim);
  h.fc_rot = b.linear("pose_head.fc_rot", 9, c.dim);
  net.has_world_head = c.world_head;
  if (c.world_head) {
    net.world_head.fc1 = b.linear("world_head.fc1", c.dim, 2 * c.dim);
    net.world_head.fc2 = b.linear("world_head.fc2", c.dim, c.dim);
    net.world_head.fc3 = b.linear("world_head.fc3", 4, c.dim);
  }
  return net;
}

Network load_network(const std::string& path, const std::string& expected_role) {
  return build_network(read_model_file(path, expected_role));
}

}  // namespace pcl_fuser::engine
