#pragma once
// safetensors reader and writer: 8-byte little-endian header length N, N bytes of JSON header
// {"name": {"dtype", "shape", "data_offsets": [begin, end]}, "__metadata__": {str: str}},
// then the raw little-endian tensor bytes. Every offset is validated: nothing is ever read
// outside the buffer.
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

namespace pcl_fuser::engine {

enum class DType { F64, F32, F16, BF16, I64, I32 };

const char* dtype_name(DType t);
std::size_t dtype_size(DType t);

/// IEEE half -> float, including subnormals, infinities and NaN.
float half_to_float(std::uint16_t h);
/// float -> IEEE half, round to nearest even (overflow -> inf, NaN stays NaN).
std::uint16_t float_to_half(float f);

struct TensorInfo {
  std::string name;
  DType dtype = DType::F32;
  std::vector<std::int64_t> shape;
  std::size_t begin = 0;  ///< byte offsets inside the data section
  std::size_t end = 0;
  std::int64_t numel() const;
};

class SafetensorsFile {
 public:
  /// Maps the file (read-only). FileError naming the file (and the tensor) on any problem.
  static SafetensorsFile open(const std::string& path);
  /// Parses an in-memory file; `name` is used in error messages.
  static SafetensorsFile from_bytes(std::vector<std::uint8_t> bytes, const std::string& name);

  const std::string& path() const { return path_; }
  const std::map<std::string, std::string>& metadata() const { return metadata_; }
  /// Tensor names in file order (by data offset).
  const std::vector<std::string>& names() const { return order_; }
  bool contains(const std::string& name) const { return tensors_.count(name) != 0; }
  const TensorInfo& info(const std::string& name) const;  ///< FileError if absent

  /// Any float or integer dtype converted to float32 (row-major, numel values).
  std::vector<float> to_float(const std::string& name) const;
  /// I32 or I64 converted to int32 (FileError for other dtypes or out-of-range values).
  std::vector<std::int32_t> to_int32(const std::string& name) const;
  /// The raw bytes of a tensor (little-endian).
  const std::uint8_t* raw(const std::string& name) const;

 private:
  struct Storage;
  void parse();

  std::string path_;
  std::shared_ptr<Storage> storage_;
  const std::uint8_t* data_ = nullptr;  ///< start of the data section
  std::size_t data_size_ = 0;
  std::map<std::string, TensorInfo> tensors_;
  std::vector<std::string> order_;
  std::map<std::string, std::string> metadata_;
};

/// Collects tensors (in insertion order) and writes a safetensors file.
class SafetensorsWriter {
 public:
  void set_metadata(const std::string& key, const std::string& value);
  void add_f32(const std::string& name, const std::vector<std::int64_t>& shape, const float* data);
  /// Stores float data as F16 (round to nearest even).
  void add_f16(const std::string& name, const std::vector<std::int64_t>& shape, const float* data);
  void add_i32(const std::string& name, const std::vector<std::int64_t>& shape,
               const std::int32_t* data);
  /// Header + data as bytes.
  std::vector<std::uint8_t> serialize() const;
  /// FileError if the file cannot be written.
  void write(const std::string& path) const;

 private:
  struct Entry {
    std::string name;
    DType dtype;
    std::vector<std::int64_t> shape;
    std::vector<std::uint8_t> bytes;
  };
  std::string header() const;  ///< 8-byte length + padded JSON
  void add(const std::string& name, DType dtype, const std::vector<std::int64_t>& shape,
           std::vector<std::uint8_t> bytes);
  std::vector<Entry> entries_;
  std::map<std::string, std::string> metadata_;
};

}  // namespace pcl_fuser::engine
