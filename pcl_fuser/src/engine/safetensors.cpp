#include "pcl_fuser/engine/safetensors.hpp"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>

#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/core/io_util.hpp"

namespace pcl_fuser::engine {

using nlohmann::json;

namespace {

constexpr std::size_t kMaxHeaderBytes = std::size_t(256) << 20;  // a sane cap (256 MiB)
constexpr std::int64_t kMaxDim = std::int64_t(1) << 40;

bool parse_dtype(const std::string& s, DType* out) {
  static const std::pair<const char*, DType> table[] = {
      {"F64", DType::F64}, {"F32", DType::F32}, {"F16", DType::F16},
      {"BF16", DType::BF16}, {"I64", DType::I64}, {"I32", DType::I32}};
  for (const auto& [name, t] : table)
    if (s == name) {
      *out = t;
      return true;
    }
  return false;
}

bool json_size(const json& v, std::uint64_t* out) {
  if (v.is_number_unsigned()) {
    *out = v.get<std::uint64_t>();
    return true;
  }
  if (v.is_number_integer()) {
    const auto x = v.get<std::int64_t>();
    if (x < 0) return false;
    *out = static_cast<std::uint64_t>(x);
    return true;
  }
  return false;
}

template <typename T>
T load(const std::uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

}  // namespace

const char* dtype_name(DType t) {
  switch (t) {
    case DType::F64: return "F64";
    case DType::F32: return "F32";
    case DType::F16: return "F16";
    case DType::BF16: return "BF16";
    case DType::I64: return "I64";
    case DType::I32: return "I32";
  }
  return "?";
}

std::size_t dtype_size(DType t) {
  switch (t) {
    case DType::F64: case DType::I64: return 8;
    case DType::F32: case DType::I32: return 4;
    case DType::F16: case DType::BF16: return 2;
  }
  return 0;
}

float half_to_float(std::uint16_t h) {
  const std::uint32_t sign = std::uint32_t(h & 0x8000u) << 16;
  const std::uint32_t exp = (h >> 10) & 0x1fu;
  std::uint32_t mant = h & 0x3ffu;
  std::uint32_t bits;
  if (exp == 0) {
    if (mant == 0) {
      bits = sign;
    } else {  // subnormal: normalise
      int e = -1;
      do {
        ++e;
        mant <<= 1;
      } while ((mant & 0x400u) == 0);
      mant &= 0x3ffu;
      bits = sign | (std::uint32_t(127 - 15 - e) << 23) | (mant << 13);
    }
  } else if (exp == 0x1f) {
    bits = sign | 0x7f800000u | (mant << 13);  // inf or NaN (payload kept)
  } else {
    bits = sign | ((exp + (127 - 15)) << 23) | (mant << 13);
  }
  float f;
  std::memcpy(&f, &bits, 4);
  return f;
}

std::uint16_t float_to_half(float f) {
  std::uint32_t x;
  std::memcpy(&x, &f, 4);
  const std::uint16_t sign = static_cast<std::uint16_t>((x >> 16) & 0x8000u);
  const std::uint32_t abs = x & 0x7fffffffu;
  if (abs >= 0x7f800000u)  // inf or NaN
    return sign | 0x7c00u | (abs > 0x7f800000u ? 0x200u : 0u);
  if (abs >= 0x477ff000u) return sign | 0x7c00u;  // rounds to >= 65520: overflow to inf
  if (abs < 0x38800000u) {                        // below the smallest normal half: subnormal
    if (abs < 0x33000000u) return sign;           // < 2^-25 rounds to zero
    const std::uint32_t e = abs >> 23;
    const std::uint32_t m = (abs & 0x7fffffu) | 0x800000u;
    const int shift = 126 - static_cast<int>(e);  // 14 + (113 - e) ... result = m >> (shift)
    const std::uint32_t half_m = m >> shift;
    const std::uint32_t rem = m & ((1u << shift) - 1u);
    const std::uint32_t halfway = 1u << (shift - 1);
    std::uint32_t r = half_m;
    if (rem > halfway || (rem == halfway && (half_m & 1u))) ++r;
    return sign | static_cast<std::uint16_t>(r);
  }
  // normal: rebias exponent, round mantissa to nearest even
  std::uint32_t r = abs - 0x38000000u;  // exponent 127 -> 15
  const std::uint32_t rem = r & 0x1fffu;
  r >>= 13;
  if (rem > 0x1000u || (rem == 0x1000u && (r & 1u))) ++r;
  return sign | static_cast<std::uint16_t>(r);
}

std::int64_t TensorInfo::numel() const {
  std::int64_t n = 1;
  for (auto d : shape) n *= d;
  return n;
}

struct SafetensorsFile::Storage {
  std::vector<std::uint8_t> bytes;
  void* map = nullptr;
  std::size_t map_size = 0;
  ~Storage() {
    if (map) munmap(map, map_size);
  }
  const std::uint8_t* data() const {
    return map ? static_cast<const std::uint8_t*>(map) : bytes.data();
  }
  std::size_t size() const { return map ? map_size : bytes.size(); }
};

SafetensorsFile SafetensorsFile::open(const std::string& path) {
  SafetensorsFile f;
  f.path_ = path;
  f.storage_ = std::make_shared<Storage>();
  const int fd = ::open(path.c_str(), O_RDONLY);
  if (fd < 0) throw FileError(path, std::string("cannot open: ") + std::strerror(errno));
  struct stat st {};
  if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) {
    ::close(fd);
    throw FileError(path, "not a regular file");
  }
  const auto size = static_cast<std::size_t>(st.st_size);
  if (size > 0) {
    void* m = mmap(nullptr, size, PROT_READ, MAP_PRIVATE, fd, 0);
    if (m == MAP_FAILED) {
      ::close(fd);
      throw FileError(path, std::string("cannot map: ") + std::strerror(errno));
    }
    f.storage_->map = m;
    f.storage_->map_size = size;
  }
  ::close(fd);
  f.parse();
  return f;
}

SafetensorsFile SafetensorsFile::from_bytes(std::vector<std::uint8_t> bytes,
                                            const std::string& name) {
  SafetensorsFile f;
  f.path_ = name;
  f.storage_ = std::make_shared<Storage>();
  f.storage_->bytes = std::move(bytes);
  f.parse();
  return f;
}

void SafetensorsFile::parse() {
  const std::uint8_t* base = storage_->data();
  const std::size_t size = storage_->size();
  if (size < 8)
    throw FileError(path_, "truncated: " + std::to_string(size) +
                               " bytes, too short for the 8-byte header length");
  const auto header_len = load<std::uint64_t>(base);
  if (header_len > size - 8)
    throw FileError(path_, "header length " + std::to_string(header_len) + " beyond file size " +
                               std::to_string(size) + " (truncated file?)");
  if (header_len > kMaxHeaderBytes)
    throw FileError(path_, "header length " + std::to_string(header_len) + " too large");
  const char* hbegin = reinterpret_cast<const char*>(base + 8);
  json header = json::parse(hbegin, hbegin + header_len, nullptr, /*allow_exceptions=*/false);
  if (header.is_discarded()) throw FileError(path_, "header is not valid JSON");
  if (!header.is_object()) throw FileError(path_, "header is not a JSON object");
  data_ = base + 8 + header_len;
  data_size_ = size - 8 - static_cast<std::size_t>(header_len);

  std::vector<const TensorInfo*> by_offset;
  for (auto it = header.begin(); it != header.end(); ++it) {
    const std::string& key = it.key();
    const json& v = it.value();
    if (key == "__metadata__") {
      if (!v.is_object()) throw FileError(path_, "__metadata__ is not a JSON object");
      for (auto m = v.begin(); m != v.end(); ++m) {
        if (!m.value().is_string())
          throw FileError(path_, "__metadata__ value '" + m.key() + "' is not a string");
        metadata_[m.key()] = m.value().get<std::string>();
      }
      continue;
    }
    auto bad = [&](const std::string& what) {
      throw FileError(path_, "tensor '" + key + "': " + what);
    };
    if (!v.is_object()) bad("entry is not a JSON object");
    TensorInfo t;
    t.name = key;
    auto dt = v.find("dtype");
    if (dt == v.end() || !dt->is_string()) bad("missing dtype");
    if (!parse_dtype(dt->get<std::string>(), &t.dtype))
      bad("unsupported dtype '" + dt->get<std::string>() + "'");
    auto sh = v.find("shape");
    if (sh == v.end() || !sh->is_array()) bad("missing shape");
    if (sh->size() > 16) bad("too many dimensions");
    std::uint64_t numel = 1;
    for (const json& d : *sh) {
      std::uint64_t x = 0;
      if (!json_size(d, &x) || x > static_cast<std::uint64_t>(kMaxDim))
        bad("shape entries must be non-negative integers");
      t.shape.push_back(static_cast<std::int64_t>(x));
      if (x != 0 && numel > static_cast<std::uint64_t>(kMaxDim) / x) bad("shape too large");
      numel *= x;
    }
    auto off = v.find("data_offsets");
    if (off == v.end() || !off->is_array() || off->size() != 2) bad("missing data_offsets");
    std::uint64_t b = 0, e = 0;
    if (!json_size((*off)[0], &b) || !json_size((*off)[1], &e))
      bad("data_offsets must be non-negative integers");
    if (b > e) bad("data_offsets begin > end");
    if (e > data_size_)
      bad("data_offsets [" + std::to_string(b) + ", " + std::to_string(e) +
          "] out of range (data section has " + std::to_string(data_size_) + " bytes)");
    const std::uint64_t expected = numel * dtype_size(t.dtype);
    if (e - b != expected)
      bad("data_offsets span " + std::to_string(e - b) + " bytes but dtype " +
          dtype_name(t.dtype) + " and shape need " + std::to_string(expected));
    t.begin = static_cast<std::size_t>(b);
    t.end = static_cast<std::size_t>(e);
    tensors_[key] = std::move(t);
  }
  for (const auto& [k, t] : tensors_) by_offset.push_back(&t);
  std::sort(by_offset.begin(), by_offset.end(), [](const TensorInfo* a, const TensorInfo* b) {
    return a->begin != b->begin ? a->begin < b->begin : a->end < b->end;
  });
  for (std::size_t i = 1; i < by_offset.size(); ++i)
    if (by_offset[i]->begin < by_offset[i - 1]->end)
      throw FileError(path_, "tensor '" + by_offset[i]->name + "' overlaps tensor '" +
                                 by_offset[i - 1]->name + "'");
  for (const TensorInfo* t : by_offset) order_.push_back(t->name);
}

const TensorInfo& SafetensorsFile::info(const std::string& name) const {
  auto it = tensors_.find(name);
  if (it == tensors_.end()) throw FileError(path_, "no tensor '" + name + "'");
  return it->second;
}

const std::uint8_t* SafetensorsFile::raw(const std::string& name) const {
  return data_ + info(name).begin;
}

std::vector<float> SafetensorsFile::to_float(const std::string& name) const {
  const TensorInfo& t = info(name);
  const std::size_t n = static_cast<std::size_t>(t.numel());
  const std::uint8_t* p = data_ + t.begin;
  std::vector<float> out(n);
  switch (t.dtype) {
    case DType::F32: if (n) std::memcpy(out.data(), p, n * 4); break;
    case DType::F64: for (std::size_t i = 0; i < n; ++i) out[i] = float(load<double>(p + 8 * i)); break;
    case DType::F16: for (std::size_t i = 0; i < n; ++i) out[i] = half_to_float(load<std::uint16_t>(p + 2 * i)); break;
    case DType::BF16:
      for (std::size_t i = 0; i < n; ++i) {
        const std::uint32_t bits = std::uint32_t(load<std::uint16_t>(p + 2 * i)) << 16;
        std::memcpy(&out[i], &bits, 4);
      }
      break;
    case DType::I64: for (std::size_t i = 0; i < n; ++i) out[i] = float(load<std::int64_t>(p + 8 * i)); break;
    case DType::I32: for (std::size_t i = 0; i < n; ++i) out[i] = float(load<std::int32_t>(p + 4 * i)); break;
  }
  return out;
}

std::vector<std::int32_t> SafetensorsFile::to_int32(const std::string& name) const {
  const TensorInfo& t = info(name);
  const std::size_t n = static_cast<std::size_t>(t.numel());
  const std::uint8_t* p = data_ + t.begin;
  std::vector<std::int32_t> out(n);
  if (t.dtype == DType::I32) {
    if (n) std::memcpy(out.data(), p, n * 4);
  } else if (t.dtype == DType::I64) {
    for (std::size_t i = 0; i < n; ++i) {
      const auto v = load<std::int64_t>(p + 8 * i);
      if (v < std::numeric_limits<std::int32_t>::min() || v > std::numeric_limits<std::int32_t>::max())
        throw FileError(path_, "tensor '" + name + "': value out of int32 range");
      out[i] = static_cast<std::int32_t>(v);
    }
  } else {
    throw FileError(path_, "tensor '" + name + "': dtype " + dtype_name(t.dtype) +
                               " is not an integer type");
  }
  return out;
}

void SafetensorsWriter::set_metadata(const std::string& key, const std::string& value) {
  metadata_[key] = value;
}

void SafetensorsWriter::add(const std::string& name, DType dtype,
                            const std::vector<std::int64_t>& shape,
                            std::vector<std::uint8_t> bytes) {
  if (name.empty() || name == "__metadata__") throw InvalidInput("invalid tensor name '" + name + "'");
  for (const Entry& e : entries_)
    if (e.name == name) throw InvalidInput("duplicate tensor name '" + name + "'");
  entries_.push_back({name, dtype, shape, std::move(bytes)});
}

namespace {
std::size_t numel_of(const std::vector<std::int64_t>& shape) {
  std::size_t n = 1;
  for (auto d : shape) {
    if (d < 0) throw InvalidInput("negative tensor dimension");
    n *= static_cast<std::size_t>(d);
  }
  return n;
}
}  // namespace

void SafetensorsWriter::add_f32(const std::string& name, const std::vector<std::int64_t>& shape,
                                const float* data) {
  const std::size_t n = numel_of(shape);
  std::vector<std::uint8_t> b(n * 4);
  if (n) std::memcpy(b.data(), data, n * 4);
  add(name, DType::F32, shape, std::move(b));
}

void SafetensorsWriter::add_f16(const std::string& name, const std::vector<std::int64_t>& shape,
                                const float* data) {
  const std::size_t n = numel_of(shape);
  std::vector<std::uint8_t> b(n * 2);
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint16_t h = float_to_half(data[i]);
    std::memcpy(b.data() + 2 * i, &h, 2);
  }
  add(name, DType::F16, shape, std::move(b));
}

void SafetensorsWriter::add_i32(const std::string& name, const std::vector<std::int64_t>& shape,
                                const std::int32_t* data) {
  const std::size_t n = numel_of(shape);
  std::vector<std::uint8_t> b(n * 4);
  if (n) std::memcpy(b.data(), data, n * 4);
  add(name, DType::I32, shape, std::move(b));
}

std::string SafetensorsWriter::header() const {
  json header = json::object();
  if (!metadata_.empty()) header["__metadata__"] = metadata_;
  std::size_t offset = 0;
  for (const Entry& e : entries_) {
    header[e.name] = {{"dtype", dtype_name(e.dtype)},
                      {"shape", e.shape},
                      {"data_offsets", {offset, offset + e.bytes.size()}}};
    offset += e.bytes.size();
  }
  std::string h = header.dump();
  while (h.size() % 8 != 0) h.push_back(' ');  // keep the data section 8-byte aligned
  const std::uint64_t n = h.size();
  std::string prefix(8, '\0');
  std::memcpy(&prefix[0], &n, 8);
  return prefix + h;
}

std::vector<std::uint8_t> SafetensorsWriter::serialize() const {
  const std::string h = header();
  std::vector<std::uint8_t> out(h.begin(), h.end());
  for (const Entry& e : entries_) out.insert(out.end(), e.bytes.begin(), e.bytes.end());
  return out;
}

void SafetensorsWriter::write(const std::string& path) const {
  // Streamed to a temporary beside the target, then renamed over it: a failed write (disk full,
  // target is a folder, ...) never leaves a partial or truncated model file behind.
  io::write_file_atomic(path, [&](std::ostream& f) {
    const std::string h = header();
    f.write(h.data(), static_cast<std::streamsize>(h.size()));
    for (const Entry& e : entries_)
      f.write(reinterpret_cast<const char*>(e.bytes.data()), static_cast<std::streamsize>(e.bytes.size()));
  });
}

}  // namespace pcl_fuser::engine
