// PLY reader/writer; see ply_io.hpp. Bounds: every read goes through Reader/AsciiReader, which
// check the remaining size first.
#include "pcl_fuser/core/ply_io.hpp"

#include <algorithm>
#include <cstring>
#include <limits>
#include <string_view>
#include <utility>

#include "pcl_fuser/core/io_util.hpp"
#include "pcl_fuser/core/error.hpp"

namespace pcl_fuser {
namespace {

enum class Fmt { Ascii, BinaryLE, BinaryBE };
enum class Type { I8, U8, I16, U16, I32, U32, F32, F64 };

bool parse_type(std::string_view s, Type& t) {
  if (s == "char" || s == "int8") t = Type::I8;
  else if (s == "uchar" || s == "uint8") t = Type::U8;
  else if (s == "short" || s == "int16") t = Type::I16;
  else if (s == "ushort" || s == "uint16") t = Type::U16;
  else if (s == "int" || s == "int32") t = Type::I32;
  else if (s == "uint" || s == "uint32") t = Type::U32;
  else if (s == "float" || s == "float32") t = Type::F32;
  else if (s == "double" || s == "float64") t = Type::F64;
  else return false;
  return true;
}

std::size_t type_size(Type t) {
  switch (t) {
    case Type::I8: case Type::U8: return 1;
    case Type::I16: case Type::U16: return 2;
    case Type::I32: case Type::U32: case Type::F32: return 4;
    case Type::F64: return 8;
  }
  return 1;
}

struct Property {
  std::string name;
  Type type = Type::F32;
  bool is_list = false;
  Type count_type = Type::U8;
};

struct Element {
  std::string name;
  std::uint64_t count = 0;
  std::vector<Property> props;
};

bool host_is_little_endian() {
  const std::uint16_t one = 1;
  unsigned char b;
  std::memcpy(&b, &one, 1);
  return b == 1;
}

// Decodes one binary value of type t from p (exactly type_size(t) bytes available).
double decode(const unsigned char* p, Type t, bool swap) {
  unsigned char b[8];
  const std::size_t n = type_size(t);
  for (std::size_t k = 0; k < n; ++k) b[k] = swap ? p[n - 1 - k] : p[k];
  switch (t) {
    case Type::I8: { std::int8_t v; std::memcpy(&v, b, 1); return v; }
    case Type::U8: { std::uint8_t v; std::memcpy(&v, b, 1); return v; }
    case Type::I16: { std::int16_t v; std::memcpy(&v, b, 2); return v; }
    case Type::U16: { std::uint16_t v; std::memcpy(&v, b, 2); return v; }
    case Type::I32: { std::int32_t v; std::memcpy(&v, b, 4); return v; }
    case Type::U32: { std::uint32_t v; std::memcpy(&v, b, 4); return v; }
    case Type::F32: { float v; std::memcpy(&v, b, 4); return v; }
    case Type::F64: { double v; std::memcpy(&v, b, 8); return v; }
  }
  return 0.0;
}

struct Header {
  Fmt fmt = Fmt::Ascii;
  std::vector<Element> elements;
  std::size_t data_offset = 0;
};

Header parse_header(const char* data, std::size_t size, const std::string& name) {
  const std::string_view all(data, size);
  if (size < 3 || all.substr(0, 3) != "ply" || (size > 3 && all[3] != '\n' && all[3] != '\r'))
    throw FileError(name, "not a PLY file (does not start with 'ply')");
  Header h;
  bool have_format = false;
  std::size_t pos = 0;
  std::size_t line_no = 0;
  while (true) {
    if (pos >= size) throw FileError(name, "PLY header has no 'end_header' line");
    std::size_t end = all.find('\n', pos);
    const bool last = end == std::string_view::npos;
    std::string_view line = all.substr(pos, (last ? size : end) - pos);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    ++line_no;
    pos = last ? size : end + 1;
    const auto tok = io::split_ws(line);
    const std::string where = "PLY header line " + std::to_string(line_no) + ": ";
    if (line_no == 1) continue;  // "ply"
    if (tok.empty()) continue;
    const std::string_view key = tok[0];
    if (key == "end_header") {
      if (last) {
        // "end_header" without a newline: only valid if there is no data at all.
        h.data_offset = size;
      } else {
        h.data_offset = pos;
      }
      break;
    }
    if (key == "comment" || key == "obj_info") continue;
    if (key == "format") {
      if (tok.size() < 2) throw FileError(name, where + "format line without a format");
      if (tok[1] == "ascii") h.fmt = Fmt::Ascii;
      else if (tok[1] == "binary_little_endian") h.fmt = Fmt::BinaryLE;
      else if (tok[1] == "binary_big_endian") h.fmt = Fmt::BinaryBE;
      else throw FileError(name, where + "unknown PLY format '" + std::string(tok[1]) + "'");
      have_format = true;
    } else if (key == "element") {
      if (tok.size() != 3) throw FileError(name, where + "expected 'element <name> <count>'");
      long long count;
      if (!io::parse_int(tok[2], count) || count < 0)
        throw FileError(name, where + "element count '" + std::string(tok[2]) + "' is not a non-negative integer");
      Element e;
      e.name = std::string(tok[1]);
      e.count = static_cast<std::uint64_t>(count);
      h.elements.push_back(std::move(e));
    } else if (key == "property") {
      if (h.elements.empty()) throw FileError(name, where + "property before any element");
      Property p;
      if (tok.size() >= 2 && tok[1] == "list") {
        if (tok.size() != 5) throw FileError(name, where + "expected 'property list <count type> <item type> <name>'");
        if (!parse_type(tok[2], p.count_type) || !parse_type(tok[3], p.type))
          throw FileError(name, where + "unknown property type");
        if (p.count_type == Type::F32 || p.count_type == Type::F64)
          throw FileError(name, where + "list count type must be an integer type");
        p.is_list = true;
        p.name = std::string(tok[4]);
      } else {
        if (tok.size() != 3) throw FileError(name, where + "expected 'property <type> <name>'");
        if (!parse_type(tok[1], p.type))
          throw FileError(name, where + "unknown property type '" + std::string(tok[1]) + "'");
        p.name = std::string(tok[2]);
      }
      h.elements.back().props.push_back(std::move(p));
    } else {
      throw FileError(name, where + "unknown header keyword '" + std::string(key) + "'");
    }
  }
  if (!have_format) throw FileError(name, "PLY header has no format line");
  return h;
}

struct XyzIndex {
  int idx[3] = {-1, -1, -1};
};

XyzIndex find_xyz(const Element& v, const std::string& name) {
  XyzIndex xi;
  const char* axes[3] = {"x", "y", "z"};
  for (int a = 0; a < 3; ++a) {
    for (std::size_t k = 0; k < v.props.size(); ++k)
      if (v.props[k].name == axes[a]) {
        if (v.props[k].is_list) throw FileError(name, std::string("vertex property '") + axes[a] + "' is a list");
        xi.idx[a] = static_cast<int>(k);
        break;
      }
    if (xi.idx[a] < 0) throw FileError(name, std::string("vertex element has no '") + axes[a] + "' property");
  }
  return xi;
}

std::string truncated(const Element& e, std::uint64_t record) {
  return "truncated data: element '" + e.name + "' declares " + std::to_string(e.count) +
         " records but the data ends in record " + std::to_string(record);
}

Cloud parse_binary(const char* data, std::size_t size, const Header& h, const std::string& name) {
  const bool swap = (h.fmt == Fmt::BinaryLE) != host_is_little_endian();
  const auto* p = reinterpret_cast<const unsigned char*>(data) + h.data_offset;
  std::size_t left = size - h.data_offset;
  for (const Element& e : h.elements) {
    const bool is_vertex = e.name == "vertex";
    XyzIndex xi;
    if (is_vertex) xi = find_xyz(e, name);
    bool fixed = true;
    std::size_t stride = 0;
    std::vector<std::size_t> offset(e.props.size());
    for (std::size_t k = 0; k < e.props.size(); ++k) {
      if (e.props[k].is_list) fixed = false;
      offset[k] = stride;
      stride += type_size(e.props[k].type);
    }
    if (fixed) {
      if (stride > 0 && e.count > left / stride)
        throw FileError(name, truncated(e, left / stride) + " (" + std::to_string(left) +
                                  " bytes left, " + std::to_string(stride) + " bytes per record)");
      if (is_vertex) {
        Cloud cloud(static_cast<std::size_t>(e.count));
        for (std::size_t r = 0; r < cloud.size(); ++r) {
          const unsigned char* rec = p + r * stride;
          for (int a = 0; a < 3; ++a)
            cloud[r][a] = static_cast<float>(decode(rec + offset[xi.idx[a]], e.props[xi.idx[a]].type, swap));
        }
        return cloud;
      }
      p += e.count * stride;
      left -= e.count * stride;
      continue;
    }
    // Variable-size records (list properties): walk them one by one.
    Cloud cloud;
    if (is_vertex) cloud.reserve(static_cast<std::size_t>(std::min<std::uint64_t>(e.count, left)));
    for (std::uint64_t r = 0; r < e.count; ++r) {
      float xyz[3] = {0, 0, 0};
      for (std::size_t k = 0; k < e.props.size(); ++k) {
        const Property& pr = e.props[k];
        if (pr.is_list) {
          const std::size_t cs = type_size(pr.count_type);
          if (left < cs) throw FileError(name, truncated(e, r));
          const double n = decode(p, pr.count_type, swap);
          p += cs;
          left -= cs;
          if (n < 0) throw FileError(name, "negative list length in element '" + e.name + "'");
          const std::uint64_t items = static_cast<std::uint64_t>(n);
          const std::size_t is = type_size(pr.type);
          if (items > left / is) throw FileError(name, truncated(e, r));
          p += items * is;
          left -= items * is;
        } else {
          const std::size_t ts = type_size(pr.type);
          if (left < ts) throw FileError(name, truncated(e, r));
          if (is_vertex)
            for (int a = 0; a < 3; ++a)
              if (xi.idx[a] == static_cast<int>(k)) xyz[a] = static_cast<float>(decode(p, pr.type, swap));
          p += ts;
          left -= ts;
        }
      }
      if (is_vertex) cloud.emplace_back(xyz[0], xyz[1], xyz[2]);
    }
    if (is_vertex) return cloud;
  }
  throw FileError(name, "PLY file has no 'vertex' element");
}

// Whitespace-separated tokens over [p, end).
class AsciiReader {
 public:
  AsciiReader(const char* p, const char* end) : p_(p), end_(end) {}
  bool next(std::string_view& tok) {
    while (p_ < end_ && is_ws(*p_)) ++p_;
    if (p_ >= end_) return false;
    const char* s = p_;
    while (p_ < end_ && !is_ws(*p_)) ++p_;
    tok = std::string_view(s, static_cast<std::size_t>(p_ - s));
    return true;
  }
  std::size_t left() const { return static_cast<std::size_t>(end_ - p_); }

 private:
  static bool is_ws(char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\f' || c == '\v'; }
  const char* p_;
  const char* end_;
};

Cloud parse_ascii(const char* data, std::size_t size, const Header& h, const std::string& name) {
  AsciiReader in(data + h.data_offset, data + size);
  std::string_view tok;
  for (const Element& e : h.elements) {
    const bool is_vertex = e.name == "vertex";
    XyzIndex xi;
    if (is_vertex) xi = find_xyz(e, name);
    if (e.props.empty()) continue;  // records without properties hold no tokens
    Cloud cloud;
    // Each ascii record needs at least 2 bytes per property; never reserve more than the data.
    if (is_vertex) cloud.reserve(static_cast<std::size_t>(std::min<std::uint64_t>(e.count, in.left() / 2 + 1)));
    for (std::uint64_t r = 0; r < e.count; ++r) {
      float xyz[3] = {0, 0, 0};
      for (std::size_t k = 0; k < e.props.size(); ++k) {
        const Property& pr = e.props[k];
        if (!in.next(tok)) throw FileError(name, truncated(e, r));
        if (pr.is_list) {
          long long n;
          if (!io::parse_int(tok, n) || n < 0)
            throw FileError(name, "element '" + e.name + "' record " + std::to_string(r) +
                                      ": list length '" + std::string(tok) + "' is not a non-negative integer");
          for (long long q = 0; q < n; ++q)
            if (!in.next(tok)) throw FileError(name, truncated(e, r));
          continue;
        }
        if (is_vertex) {
          for (int a = 0; a < 3; ++a)
            if (xi.idx[a] == static_cast<int>(k)) {
              double v;
              if (!io::parse_double(tok, v))
                throw FileError(name, "vertex " + std::to_string(r) + ": '" + std::string(tok) + "' is not a number");
              xyz[a] = static_cast<float>(v);
            }
        }
      }
      if (is_vertex) cloud.emplace_back(xyz[0], xyz[1], xyz[2]);
    }
    if (is_vertex) return cloud;
  }
  throw FileError(name, "PLY file has no 'vertex' element");
}

}  // namespace

Cloud parse_ply(const char* data, std::size_t size, const std::string& name) {
  if (data == nullptr && size > 0) throw FileError(name, "no data");
  const Header h = parse_header(data, size, name);
  if (h.fmt == Fmt::Ascii) return parse_ascii(data, size, h, name);
  return parse_binary(data, size, h, name);
}

Cloud read_ply(const std::string& path) {
  const std::string bytes = io::read_file(path);
  return parse_ply(bytes.data(), bytes.size(), path);
}

std::string encode_ply(const Cloud& cloud, const std::vector<Rgb>& colors) {
  if (!colors.empty() && colors.size() != cloud.size())
    throw InvalidInput("write_ply: " + std::to_string(colors.size()) + " colours for " +
                       std::to_string(cloud.size()) + " points");
  const bool rgb = !colors.empty();
  std::string out = "ply\nformat binary_little_endian 1.0\ncomment written by pcl_fuser\nelement vertex " +
                    std::to_string(cloud.size()) + "\nproperty float x\nproperty float y\nproperty float z\n";
  if (rgb) out += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  out += "end_header\n";
  const std::size_t stride = 12 + (rgb ? 3 : 0);
  const std::size_t head = out.size();
  out.resize(head + stride * cloud.size());
  const bool swap = !host_is_little_endian();
  char* p = out.data() + head;
  for (std::size_t i = 0; i < cloud.size(); ++i) {
    for (int a = 0; a < 3; ++a) {
      const float v = cloud[i][a];
      unsigned char b[4];
      std::memcpy(b, &v, 4);
      if (swap) std::swap(b[0], b[3]), std::swap(b[1], b[2]);
      std::memcpy(p, b, 4);
      p += 4;
    }
    if (rgb) {
      std::memcpy(p, colors[i].data(), 3);
      p += 3;
    }
  }
  return out;
}

void write_ply(const std::string& path, const Cloud& cloud, const std::vector<Rgb>& colors) {
  io::write_file_atomic(path, encode_ply(cloud, colors));
}

}  // namespace pcl_fuser
