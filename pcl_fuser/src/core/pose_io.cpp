// Pose file formats; conventions in pose_io.hpp.
#include "pcl_fuser/core/pose_io.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <deque>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <unordered_map>

#include "pcl_fuser/core/io_util.hpp"
#include "pcl_fuser/core/error.hpp"
#include "pcl_fuser/core/se3.hpp"

namespace pcl_fuser {
namespace {

constexpr double kRotationTolerance = 1e-3;

std::string at_line(std::size_t line_no) { return "line " + std::to_string(line_no) + ": "; }

bool all_nan(const double* v, int n) {
  for (int k = 0; k < n; ++k)
    if (!std::isnan(v[k])) return false;
  return true;
}

// Parses tokens[first .. first+count) as numbers; FileError naming the line and column.
void parse_numbers(const std::string& path, std::size_t line_no,
                   const std::vector<std::string_view>& tokens, std::size_t first,
                   std::size_t count, double* out) {
  for (std::size_t k = 0; k < count; ++k) {
    if (!io::parse_double(tokens[first + k], out[k]))
      throw FileError(path, at_line(line_no) + "column " + std::to_string(first + k + 1) + " ('" +
                                std::string(tokens[first + k]) + "') is not a number");
  }
}

// Checks and projects the rotation block; throws unless it is a rotation to kRotationTolerance.
Eigen::Matrix3d checked_rotation(const std::string& path, const std::string& where,
                                 const Eigen::Matrix3d& R) {
  if (!se3::is_rotation(R, kRotationTolerance)) {
    const double orth = (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff();
    std::ostringstream ss;
    ss << where << "not a rotation matrix (max |R^T R - I| = " << orth
       << ", det = " << R.determinant() << ")";
    throw FileError(path, ss.str());
  }
  return se3::project_to_rotation(R);
}

// A 4x4 matrix from 16 row-major values: all NaN -> invalid; else validated and projected.
Pose checked_pose_rowmajor(const std::string& path, const std::string& where, const double* v) {
  if (all_nan(v, 16)) return invalid_pose();
  for (int k = 0; k < 16; ++k)
    if (!std::isfinite(v[k])) throw FileError(path, where + "non-finite value in pose");
  Pose T;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) T(r, c) = v[4 * r + c];
  if (std::abs(T(3, 0)) > 1e-6 || std::abs(T(3, 1)) > 1e-6 || std::abs(T(3, 2)) > 1e-6 ||
      std::abs(T(3, 3) - 1.0) > 1e-6)
    throw FileError(path, where + "bottom row of the pose is not 0 0 0 1");
  const Eigen::Matrix3d R = checked_rotation(path, where, T.topLeftCorner<3, 3>());
  return se3::make_pose(R, T.topRightCorner<3, 1>());
}

// A 3x4 matrix from 12 row-major values (KITTI): all NaN -> invalid; else as checked_pose_rowmajor.
Pose checked_pose_3x4(const std::string& path, const std::string& where, const double* v) {
  if (all_nan(v, 12)) return invalid_pose();
  double m[16] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1};
  std::copy(v, v + 12, m);
  return checked_pose_rowmajor(path, where, m);
}

// One KITTI record (12 tokens, 3x4 row-major).
Pose kitti_pose(const std::string& path, std::size_t line_no, const std::vector<std::string_view>& tok) {
  double v[12];
  parse_numbers(path, line_no, tok, 0, 12, v);
  return checked_pose_3x4(path, at_line(line_no), v);
}

// Translation + quaternion (x, y, z, w) -> pose; all NaN -> invalid.
Pose checked_pose_quat(const std::string& path, const std::string& where, const double* v) {
  if (all_nan(v, 7)) return invalid_pose();
  for (int k = 0; k < 7; ++k)
    if (!std::isfinite(v[k])) throw FileError(path, where + "non-finite value in pose");
  Eigen::Quaterniond q(v[6], v[3], v[4], v[5]);
  const double n = q.norm();
  if (std::abs(n - 1.0) > kRotationTolerance) {
    std::ostringstream ss;
    ss << where << "quaternion is not unit length (|q| = " << n << ")";
    throw FileError(path, ss.str());
  }
  q.normalize();
  return se3::make_pose(q.toRotationMatrix(), Eigen::Vector3d(v[0], v[1], v[2]));
}

void append_quat(std::string& out, const Pose& T) {
  if (!is_valid_pose(T)) {
    for (int k = 0; k < 7; ++k) out += " nan";
    return;
  }
  Eigen::Quaterniond q(Eigen::Matrix3d(T.topLeftCorner<3, 3>()));
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  for (double x : {T(0, 3), T(1, 3), T(2, 3), q.x(), q.y(), q.z(), q.w()})
    out += " " + io::format_double(x);
}

void check_names(const std::vector<std::string>& names, std::size_t n, bool required,
                 const std::string& path) {
  if (names.empty() && !required) return;
  if (names.size() != n)
    throw InvalidInput(path + ": " + std::to_string(names.size()) + " names for " +
                       std::to_string(n) + " poses");
  std::set<std::string> seen;
  for (const auto& s : names) {
    if (s.empty() || std::any_of(s.begin(), s.end(), [](char c) { return std::isspace(static_cast<unsigned char>(c)); }))
      throw InvalidInput(path + ": scan name '" + s + "' is empty or contains whitespace");
    if (!seen.insert(s).second) throw InvalidInput(path + ": duplicate scan name '" + s + "'");
  }
}

PairEdge make_edge(int i, int j, const Pose& T_ij) {
  PairEdge e;
  e.i = i;
  e.j = j;
  e.T_ij = T_ij;
  return e;
}

std::string file_stem(const std::string& name) {
  std::string base = name;
  const auto slash = base.find_last_of('/');
  if (slash != std::string::npos) base = base.substr(slash + 1);
  const auto dot = base.find_last_of('.');
  if (dot != std::string::npos && dot > 0) base = base.substr(0, dot);
  return base;
}

// Information of T^-1 given the information of T (left perturbations): Ad_T^T L Ad_T.
Matrix6d information_of_inverse(const Matrix6d& info, const Pose& T) {
  const Matrix6d A = se3::adjoint(T);
  return A.transpose() * info * A;
}

// Calls f(line_no, tokens) for every line of a text file that is not empty after removing
// '#' comments.
template <typename F>
void for_each_record(const std::string& path, F&& f) {
  const std::string text = io::read_file(path);
  const auto lines = io::split_lines(text);
  for (std::size_t ln = 0; ln < lines.size(); ++ln) {
    const std::string_view line = io::strip_comment(lines[ln]);
    if (line.empty()) continue;
    const auto tokens = io::split_ws(line);
    if (!tokens.empty()) f(ln + 1, tokens);
  }
}

void check_edge(const std::string& path, const PairEdge& e, std::size_t n) {
  if (e.i < 0 || e.j < 0 || e.i == e.j || static_cast<std::size_t>(std::max(e.i, e.j)) >= n)
    throw InvalidInput(path + ": edge (" + std::to_string(e.i) + ", " + std::to_string(e.j) +
                       ") is a self-loop or out of range for " + std::to_string(n) + " scans");
}

}  // namespace

// ---------------------------------------------------------------------------------------------
PoseFormat pose_format_from_path(const std::string& path) {
  const std::string ext = io::lower_extension(path);
  if (ext == ".txt") return PoseFormat::Text;
  if (ext == ".log") return PoseFormat::Log3DMatch;
  if (ext == ".tum") return PoseFormat::Tum;
  if (ext == ".json") return PoseFormat::Open3DJson;
  if (ext == ".g2o") return PoseFormat::G2o;
  if (ext == ".kitti") return PoseFormat::Kitti;
  throw InvalidInput(path + ": unknown pose file extension '" + ext +
                     "' (supported: .txt .log .tum .json .g2o .kitti)");
}

namespace {
PoseFileData read_poses_of_format(const std::string& path) {
  switch (pose_format_from_path(path)) {
    case PoseFormat::Text: return read_pose_text(path);
    case PoseFormat::Log3DMatch: return read_3dmatch_log(path);
    case PoseFormat::Tum: return read_tum(path);
    case PoseFormat::Open3DJson: return read_open3d_pose_graph(path);
    case PoseFormat::G2o: return read_g2o(path);
    case PoseFormat::Kitti: return read_kitti(path);
  }
  throw InvalidInput(path + ": unknown pose format");
}
}  // namespace

PoseFileData read_poses(const std::string& path) {
  PoseFileData data = read_poses_of_format(path);
  data.path = path;
  return data;
}

void write_poses(const std::string& path, const std::vector<std::string>& names,
                 const PoseList& poses, const std::vector<PairEdge>& edges) {
  const PoseFormat f = pose_format_from_path(path);
  if (f != PoseFormat::Text) check_names(names, poses.size(), false, path);  // text: checked there
  switch (f) {
    case PoseFormat::Text: write_pose_text(path, names, poses); return;
    case PoseFormat::Log3DMatch: write_3dmatch_log(path, poses); return;
    case PoseFormat::Tum: write_tum(path, poses); return;
    case PoseFormat::Open3DJson: write_open3d_pose_graph(path, poses, edges, names); return;
    case PoseFormat::G2o: write_g2o(path, poses, edges); return;
    case PoseFormat::Kitti: write_kitti(path, poses); return;
  }
}

PoseList poses_for_scans(const PoseFileData& file, const std::vector<std::string>& scan_names,
                         std::vector<std::string>* missing) {
  if (file.names.empty()) {
    if (file.poses.size() != scan_names.size())
      throw InvalidInput((file.path.empty() ? std::string("pose file") : file.path) + " has " +
                         std::to_string(file.poses.size()) +
                         " poses and no names, but there are " + std::to_string(scan_names.size()) +
                         " scans (poses without names are matched by order)");
    return file.poses;
  }
  std::unordered_map<std::string, std::size_t> exact, by_stem;
  std::set<std::string> ambiguous_stems;
  for (std::size_t k = 0; k < file.names.size(); ++k) {
    exact.emplace(file.names[k], k);
    if (!by_stem.emplace(file_stem(file.names[k]), k).second)
      ambiguous_stems.insert(file_stem(file.names[k]));
  }
  PoseList out(scan_names.size(), invalid_pose());
  for (std::size_t s = 0; s < scan_names.size(); ++s) {
    std::size_t k = file.names.size();
    if (auto it = exact.find(scan_names[s]); it != exact.end()) {
      k = it->second;
    } else if (const std::string stem = file_stem(scan_names[s]); !ambiguous_stems.count(stem)) {
      if (auto is = by_stem.find(stem); is != by_stem.end()) k = is->second;
    }
    if (k == file.names.size()) {
      if (missing) missing->push_back(scan_names[s]);
      continue;
    }
    out[s] = file.poses[k];
  }
  return out;
}

// --- ours (.txt) -------------------------------------------------------------------------------
namespace {
// The layouts a .txt pose file may have; its first record decides, the others must follow.
enum class TextLayout { Named, Kitti, Unnamed4x4 };

const char* describe(TextLayout layout) {
  switch (layout) {
    case TextLayout::Named: return "17 columns: name + 16 matrix entries";
    case TextLayout::Kitti: return "12 columns: a KITTI pose file, 3x4 row-major";
    case TextLayout::Unnamed4x4: return "16 columns: a 4x4 row-major matrix without name";
  }
  return "";
}

TextLayout text_layout(const std::vector<std::string_view>& tok) {
  double first;
  if (!io::parse_double(tok[0], first)) return TextLayout::Named;  // a name; checked for 17 columns
  if (tok.size() == 12) return TextLayout::Kitti;
  if (tok.size() == 16) return TextLayout::Unnamed4x4;
  return TextLayout::Named;
}

std::size_t columns(TextLayout layout) {
  return layout == TextLayout::Kitti ? 12 : layout == TextLayout::Unnamed4x4 ? 16 : 17;
}
}  // namespace

PoseFileData read_pose_text(const std::string& path) {
  PoseFileData data;
  std::set<std::string> seen;
  bool first = true;
  TextLayout layout = TextLayout::Named;
  for_each_record(path, [&](std::size_t ln, const std::vector<std::string_view>& tok) {
    if (first) layout = text_layout(tok);
    if (tok.size() != columns(layout)) {
      if (first)
        throw FileError(path, at_line(ln) + "expected 17 columns (name + 16 matrix entries), 12 (KITTI: 3x4 "
                                            "row-major) or 16 (a 4x4 without name), got " + std::to_string(tok.size()));
      throw FileError(path, at_line(ln) + std::to_string(tok.size()) + " columns, but the first pose line has " +
                                describe(layout));
    }
    first = false;
    double v[16];
    if (layout == TextLayout::Kitti) {
      data.poses.push_back(kitti_pose(path, ln, tok));
      return;
    }
    if (layout == TextLayout::Unnamed4x4) {
      parse_numbers(path, ln, tok, 0, 16, v);
      data.poses.push_back(checked_pose_rowmajor(path, at_line(ln), v));
      return;
    }
    parse_numbers(path, ln, tok, 1, 16, v);
    std::string name(tok[0]);
    if (!seen.insert(name).second) throw FileError(path, at_line(ln) + "duplicate scan name '" + name + "'");
    data.poses.push_back(checked_pose_rowmajor(path, at_line(ln), v));
    data.names.push_back(std::move(name));
  });
  return data;
}

void write_pose_text(const std::string& path, const std::vector<std::string>& names,
                     const PoseList& poses) {
  check_names(names, poses.size(), true, path);
  std::string out;
  for (std::size_t k = 0; k < poses.size(); ++k) {
    out += names[k];
    const Pose& T = poses[k];
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) {
        double x = T(r, c);
        if (r == 3 && is_valid_pose(T)) x = (c == 3) ? 1.0 : 0.0;
        out += " " + io::format_double(x);
      }
    out += "\n";
  }
  io::write_file_atomic(path, out);
}

// --- 3DMatch .log ------------------------------------------------------------------------------
PoseList poses_from_edges(const std::vector<PairEdge>& edges, std::size_t num_scans,
                          std::size_t root) {
  PoseList poses(num_scans, invalid_pose());
  if (root >= num_scans) return poses;
  std::vector<std::vector<std::pair<std::size_t, Pose>>> adj(num_scans);  // (neighbour, T_self<-nb)
  for (const PairEdge& e : edges) {
    if (e.i < 0 || e.j < 0 || static_cast<std::size_t>(e.i) >= num_scans ||
        static_cast<std::size_t>(e.j) >= num_scans || e.i == e.j || !is_valid_pose(e.T_ij))
      continue;
    adj[e.i].emplace_back(e.j, e.T_ij);
    adj[e.j].emplace_back(e.i, se3::inverse(e.T_ij));
  }
  poses[root] = Pose::Identity();
  std::deque<std::size_t> queue{root};
  std::vector<bool> seen(num_scans, false);
  seen[root] = true;
  while (!queue.empty()) {
    const std::size_t a = queue.front();
    queue.pop_front();
    for (const auto& [b, T_ab] : adj[a]) {
      if (seen[b]) continue;
      seen[b] = true;
      Pose T = poses[a] * T_ab;
      T.row(3) << 0, 0, 0, 1;
      poses[b] = T;
      queue.push_back(b);
    }
  }
  return poses;
}

PoseFileData read_3dmatch_log(const std::string& path) {
  const std::string text = io::read_file(path);
  const auto lines = io::split_lines(text);
  PoseFileData data;
  std::vector<std::pair<int, Pose>> trajectory;  // entries i == j
  std::size_t num_scans = 0;
  std::size_t ln = 0;
  auto next_content_line = [&]() -> bool {
    while (ln < lines.size() && io::strip_comment(lines[ln]).empty()) ++ln;
    return ln < lines.size();
  };
  while (next_content_line()) {
    const std::size_t header_line = ln + 1;
    const auto head = io::split_ws(io::strip_comment(lines[ln]));
    if (head.size() != 3)
      throw FileError(path, at_line(header_line) + "expected an entry header 'i j n' (3 columns), got " +
                                std::to_string(head.size()) + " columns");
    long long idx[3];
    for (int k = 0; k < 3; ++k)
      if (!io::parse_int(head[k], idx[k]) || idx[k] < 0 || idx[k] > 100000000)
        throw FileError(path, at_line(header_line) + "column " + std::to_string(k + 1) + " ('" +
                                  std::string(head[k]) + "') is not an integer in 0..100000000");
    ++ln;
    double v[16];
    for (int r = 0; r < 4; ++r) {
      if (!next_content_line())
        throw FileError(path, at_line(ln) + "file ends inside the matrix of entry '" +
                                  std::string(head[0]) + " " + std::string(head[1]) + "'");
      const auto tok = io::split_ws(io::strip_comment(lines[ln]));
      if (tok.size() != 4)
        throw FileError(path, at_line(ln + 1) + "expected 4 matrix entries, got " + std::to_string(tok.size()));
      parse_numbers(path, ln + 1, tok, 0, 4, v + 4 * r);
      ++ln;
    }
    const Pose M = checked_pose_rowmajor(path, "entry at " + at_line(header_line), v);
    const int i = static_cast<int>(idx[0]), j = static_cast<int>(idx[1]);
    num_scans = std::max<std::size_t>(num_scans, std::max<std::size_t>(idx[2], std::max(i, j) + 1));
    if (!is_valid_pose(M)) continue;
    if (i == j) {
      trajectory.emplace_back(i, M);
      continue;
    }
    data.edges.push_back(i < j ? make_edge(i, j, M) : make_edge(j, i, se3::inverse(M)));
  }
  if (data.edges.empty() && !trajectory.empty()) {  // a camera trajectory: M = T_i
    data.poses.assign(num_scans, invalid_pose());
    for (const auto& [i, M] : trajectory) data.poses[static_cast<std::size_t>(i)] = M;
    return data;
  }
  // Root: scan 0 unless no valid entry touches it (written with an invalid scan 0).
  std::size_t root = num_scans;
  for (const PairEdge& e : data.edges) root = std::min<std::size_t>(root, static_cast<std::size_t>(e.i));
  if (root == num_scans) root = 0;
  data.poses = poses_from_edges(data.edges, num_scans, root);
  if (num_scans == 1) data.poses[0] = Pose::Identity();
  return data;
}

namespace {
void append_log_entry(std::string& out, std::size_t i, std::size_t j, std::size_t n, const Pose& M) {
  out += std::to_string(i) + "\t" + std::to_string(j) + "\t" + std::to_string(n) + "\n";
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) {
      double x = M(r, c);
      if (r == 3 && is_valid_pose(M)) x = (c == 3) ? 1.0 : 0.0;
      out += (c ? "\t" : "") + io::format_double(x);
    }
    out += "\n";
  }
}
}  // namespace

void write_3dmatch_log(const std::string& path, const PoseList& poses) {
  const std::size_t n = poses.size();
  std::string out;
  std::size_t r = 0;
  while (r < n && !is_valid_pose(poses[r])) ++r;
  if (r == n) r = 0;
  if (n == 1) append_log_entry(out, 0, 0, 1, is_valid_pose(poses[0]) ? Pose::Identity() : invalid_pose());
  for (std::size_t k = 0; k < n; ++k) {
    if (k == r) continue;
    const bool ok = is_valid_pose(poses[r]) && is_valid_pose(poses[k]);
    const std::size_t a = std::min(r, k), b = std::max(r, k);
    append_log_entry(out, a, b, n, ok ? Pose(se3::inverse(poses[a]) * poses[b]) : invalid_pose());
  }
  io::write_file_atomic(path, out);
}

void write_3dmatch_log_pairs(const std::string& path, const std::vector<PairEdge>& edges,
                             std::size_t num_scans) {
  std::string out;
  for (const PairEdge& e : edges) {
    check_edge(path, e, num_scans);
    append_log_entry(out, e.i, e.j, num_scans, e.T_ij);
  }
  io::write_file_atomic(path, out);
}

// --- KITTI odometry (.kitti) ----------------------------------------------------------------------
PoseFileData read_kitti(const std::string& path) {
  PoseFileData data;
  for_each_record(path, [&](std::size_t ln, const std::vector<std::string_view>& tok) {
    if (tok.size() != 12)
      throw FileError(path, at_line(ln) + "expected 12 columns (KITTI: r00 r01 r02 t0 r10 r11 r12 t1 r20 r21 r22 t2), got " +
                                std::to_string(tok.size()));
    data.poses.push_back(kitti_pose(path, ln, tok));
  });
  return data;
}

void write_kitti(const std::string& path, const PoseList& poses) {
  std::string out;
  for (const Pose& T : poses) {
    for (int k = 0; k < 12; ++k) {
      if (k) out += ' ';
      out += is_valid_pose(T) ? io::format_double(T(k / 4, k % 4)) : "nan";
    }
    out += "\n";
  }
  io::write_file_atomic(path, out);
}

// --- TUM -----------------------------------------------------------------------------------------
PoseFileData read_tum(const std::string& path) {
  PoseFileData data;
  for_each_record(path, [&](std::size_t ln, const std::vector<std::string_view>& tok) {
    if (tok.size() != 8)
      throw FileError(path, at_line(ln) + "expected 8 columns (timestamp tx ty tz qx qy qz qw), got " +
                                std::to_string(tok.size()));
    double v[8];
    parse_numbers(path, ln, tok, 0, 8, v);
    if (!std::isfinite(v[0])) throw FileError(path, at_line(ln) + "timestamp is not finite");
    data.timestamps.push_back(v[0]);
    data.poses.push_back(checked_pose_quat(path, at_line(ln), v + 1));
  });
  return data;
}

void write_tum(const std::string& path, const PoseList& poses, const std::vector<double>& timestamps) {
  if (!timestamps.empty() && timestamps.size() != poses.size())
    throw InvalidInput(path + ": " + std::to_string(timestamps.size()) + " timestamps for " +
                       std::to_string(poses.size()) + " poses");
  std::string out = "# timestamp tx ty tz qx qy qz qw\n";
  for (std::size_t k = 0; k < poses.size(); ++k) {
    out += io::format_double(timestamps.empty() ? static_cast<double>(k) : timestamps[k]);
    append_quat(out, poses[k]);
    out += "\n";
  }
  io::write_file_atomic(path, out);
}

// --- Open3D PoseGraph JSON -----------------------------------------------------------------------
namespace {
using nlohmann::json;

// n doubles from a JSON array (null -> NaN); FileError naming the field.
std::vector<double> json_numbers(const std::string& path, const json& j, const std::string& what,
                                 std::size_t n) {
  if (!j.is_array() || j.size() != n)
    throw FileError(path, what + ": expected an array of " + std::to_string(n) + " numbers");
  std::vector<double> v(n);
  for (std::size_t k = 0; k < n; ++k) {
    if (j[k].is_null()) v[k] = std::numeric_limits<double>::quiet_NaN();
    else if (j[k].is_number()) v[k] = j[k].get<double>();
    else throw FileError(path, what + ": entry " + std::to_string(k) + " is not a number");
  }
  return v;
}

Pose json_pose(const std::string& path, const json& j, const std::string& what) {
  const std::vector<double> cm = json_numbers(path, j, what, 16);
  double rm[16];
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) rm[4 * r + c] = cm[4 * c + r];  // column-major -> row-major
  return checked_pose_rowmajor(path, what + ": ", rm);
}

json pose_json(const Eigen::Matrix4d& T) {
  json a = json::array();
  for (int c = 0; c < 4; ++c)
    for (int r = 0; r < 4; ++r) {
      if (std::isfinite(T(r, c))) a.push_back(T(r, c));
      else a.push_back(nullptr);
    }
  return a;
}

json matrix6_json(const Matrix6d& M) {
  json a = json::array();
  for (int c = 0; c < 6; ++c)
    for (int r = 0; r < 6; ++r) a.push_back(M(r, c));
  return a;
}

double json_number_or(const json& obj, const char* key, double dflt) {
  auto it = obj.find(key);
  return (it != obj.end() && it->is_number()) ? it->get<double>() : dflt;
}
}  // namespace

PoseFileData read_open3d_pose_graph(const std::string& path) {
  const std::string text = io::read_file(path);
  json doc;
  try {
    doc = json::parse(text);
  } catch (const json::exception& e) {
    throw FileError(path, std::string("not valid JSON (") + e.what() + ")");
  }
  if (!doc.is_object()) throw FileError(path, "expected a JSON object (Open3D PoseGraph)");
  if (doc.contains("class_name") && doc["class_name"] != "PoseGraph")
    throw FileError(path, "class_name is not \"PoseGraph\"");
  if (!doc.contains("nodes") || !doc["nodes"].is_array())
    throw FileError(path, "missing \"nodes\" array (Open3D PoseGraph)");
  PoseFileData data;
  const json& nodes = doc["nodes"];
  for (std::size_t k = 0; k < nodes.size(); ++k) {
    const std::string what = "nodes[" + std::to_string(k) + "].pose";
    if (!nodes[k].is_object() || !nodes[k].contains("pose")) throw FileError(path, what + " missing");
    data.poses.push_back(json_pose(path, nodes[k]["pose"], what));
  }
  const std::size_t n = data.poses.size();
  if (doc.contains("pcl_fuser_names")) {
    const json& jn = doc["pcl_fuser_names"];
    if (!jn.is_array() || jn.size() != n)
      throw FileError(path, "pcl_fuser_names: expected " + std::to_string(n) + " names");
    for (const auto& s : jn) {
      if (!s.is_string()) throw FileError(path, "pcl_fuser_names: not a string");
      data.names.push_back(s.get<std::string>());
    }
  }
  if (doc.contains("edges")) {
    const json& edges = doc["edges"];
    if (!edges.is_array()) throw FileError(path, "\"edges\" is not an array");
    for (std::size_t k = 0; k < edges.size(); ++k) {
      const std::string what = "edges[" + std::to_string(k) + "]";
      const json& e = edges[k];
      if (!e.is_object()) throw FileError(path, what + " is not an object");
      long long ids[2];
      const char* keys[2] = {"source_node_id", "target_node_id"};
      for (int q = 0; q < 2; ++q) {
        if (!e.contains(keys[q]) || !e[keys[q]].is_number_integer())
          throw FileError(path, what + "." + keys[q] + " missing or not an integer");
        ids[q] = e[keys[q]].get<long long>();
        if (ids[q] < 0 || static_cast<std::size_t>(ids[q]) >= n)
          throw FileError(path, what + "." + keys[q] + " = " + std::to_string(ids[q]) +
                                    " out of range (" + std::to_string(n) + " nodes)");
      }
      if (ids[0] == ids[1]) throw FileError(path, what + ": source and target are the same node");
      if (!e.contains("transformation")) throw FileError(path, what + ".transformation missing");
      const Pose X = json_pose(path, e["transformation"], what + ".transformation");
      Matrix6d info = Matrix6d::Identity();
      if (e.contains("information")) {
        const std::vector<double> v = json_numbers(path, e["information"], what + ".information", 36);
        for (int c = 0; c < 6; ++c)
          for (int r = 0; r < 6; ++r) info(r, c) = v[6 * c + r];
        if (!info.allFinite()) throw FileError(path, what + ".information: non-finite value");
      }
      const int s = static_cast<int>(ids[0]), t = static_cast<int>(ids[1]);
      PairEdge pe;
      if (s > t) {  // X maps s into t = T_{t<-s}: already an (i = t, j = s) edge
        pe = make_edge(t, s, X);
        pe.information = info;
      } else {
        pe = make_edge(s, t, is_valid_pose(X) ? se3::inverse(X) : X);
        pe.information = is_valid_pose(X) ? information_of_inverse(info, X) : info;
      }
      const double conf = json_number_or(e, "confidence", 1.0);
      pe.accepted = conf >= 0.25;
      pe.score = json_number_or(e, "pcl_fuser_score", conf);
      pe.fitness = json_number_or(e, "pcl_fuser_fitness", 0.0);
      pe.rmse = json_number_or(e, "pcl_fuser_rmse", 0.0);
      data.edges.push_back(pe);
    }
  }
  return data;
}

void write_open3d_pose_graph(const std::string& path, const PoseList& poses,
                             const std::vector<PairEdge>& edges,
                             const std::vector<std::string>& names) {
  check_names(names, poses.size(), false, path);
  json doc;
  doc["class_name"] = "PoseGraph";
  doc["version_major"] = 1;
  doc["version_minor"] = 0;
  json jnodes = json::array();
  for (const Pose& T : poses)
    jnodes.push_back({{"class_name", "PoseGraphNode"}, {"pose", pose_json(T)}, {"version_major", 1}, {"version_minor", 0}});
  doc["nodes"] = jnodes;
  json jedges = json::array();
  for (const PairEdge& e : edges) {
    check_edge(path, e, poses.size());
    json je;
    je["class_name"] = "PoseGraphEdge";
    je["source_node_id"] = e.j;  // T_ij maps j (source) into i (target)
    je["target_node_id"] = e.i;
    je["transformation"] = pose_json(e.T_ij);
    je["information"] = matrix6_json(e.information);
    // Open3D refuses a graph whose certain (odometry) edge has a confidence below 1.
    je["uncertain"] = !e.accepted || std::abs(e.i - e.j) != 1;
    je["confidence"] = e.accepted ? 1.0 : 0.0;
    je["pcl_fuser_score"] = e.score;
    je["pcl_fuser_fitness"] = e.fitness;
    je["pcl_fuser_rmse"] = e.rmse;
    je["version_major"] = 1;
    je["version_minor"] = 0;
    jedges.push_back(je);
  }
  doc["edges"] = jedges;
  if (!names.empty()) doc["pcl_fuser_names"] = names;
  io::write_file_atomic(path, doc.dump(1, '\t') + "\n");
}

// --- g2o -----------------------------------------------------------------------------------------
namespace {
// e_g2o = J d, d = [w, v] left perturbation of T_ij in frame i; e = P Ad_{T_ij^-1} d with
// P [w; v] = [v; w / 2].
Matrix6d g2o_jacobian(const Pose& T_ij) {
  Matrix6d P = Matrix6d::Zero();
  P.block<3, 3>(0, 3).setIdentity();
  P.block<3, 3>(3, 0) = 0.5 * Eigen::Matrix3d::Identity();
  return P * se3::adjoint(se3::inverse(T_ij));
}
}  // namespace

Matrix6d information_from_g2o(const Matrix6d& info_g2o, const Pose& T_ij) {
  const Matrix6d J = g2o_jacobian(T_ij);
  return J.transpose() * info_g2o * J;
}

Matrix6d information_to_g2o(const Matrix6d& info, const Pose& T_ij) {
  const Matrix6d Jinv = g2o_jacobian(T_ij).inverse();
  return Jinv.transpose() * info * Jinv;
}

PoseFileData read_g2o(const std::string& path) {
  std::map<long long, Pose> vertices;
  struct RawEdge { long long a, b; Pose Z; Matrix6d info; std::size_t line; };
  std::vector<RawEdge> raw;
  for_each_record(path, [&](std::size_t ln, const std::vector<std::string_view>& tok) {
    const std::string_view tag = tok[0];
    if (tag == "VERTEX_SE3:QUAT") {
      if (tok.size() != 9)
        throw FileError(path, at_line(ln) + "VERTEX_SE3:QUAT expects 9 columns (tag id x y z qx qy qz qw), got " +
                                  std::to_string(tok.size()));
      long long id;
      if (!io::parse_int(tok[1], id)) throw FileError(path, at_line(ln) + "vertex id '" + std::string(tok[1]) + "' is not an integer");
      double v[7];
      parse_numbers(path, ln, tok, 2, 7, v);
      if (!vertices.emplace(id, checked_pose_quat(path, at_line(ln), v)).second)
        throw FileError(path, at_line(ln) + "duplicate vertex id " + std::to_string(id));
    } else if (tag == "EDGE_SE3:QUAT") {
      if (tok.size() != 31)
        throw FileError(path, at_line(ln) + "EDGE_SE3:QUAT expects 31 columns (tag i j x y z qx qy qz qw + 21 information), got " +
                                  std::to_string(tok.size()));
      long long a, b;
      if (!io::parse_int(tok[1], a) || !io::parse_int(tok[2], b))
        throw FileError(path, at_line(ln) + "edge vertex ids are not integers");
      double v[28];
      parse_numbers(path, ln, tok, 3, 28, v);
      Matrix6d info;
      int q = 7;
      for (int r = 0; r < 6; ++r)
        for (int c = r; c < 6; ++c) info(r, c) = info(c, r) = v[q++];
      if (!info.allFinite()) throw FileError(path, at_line(ln) + "non-finite information entry");
      raw.push_back({a, b, checked_pose_quat(path, at_line(ln), v), info, ln});
    } else if (tag != "FIX") {
      throw FileError(path, at_line(ln) + "unsupported g2o record '" + std::string(tag) +
                                "' (supported: VERTEX_SE3:QUAT, EDGE_SE3:QUAT, FIX)");
    }
  });
  PoseFileData data;
  std::map<long long, int> index;
  for (const auto& [id, T] : vertices) {
    index[id] = static_cast<int>(data.poses.size());
    data.poses.push_back(T);
  }
  for (const RawEdge& e : raw) {
    auto ia = index.find(e.a), ib = index.find(e.b);
    if (ia == index.end() || ib == index.end())
      throw FileError(path, at_line(e.line) + "edge refers to an unknown vertex id");
    if (ia->second == ib->second) throw FileError(path, at_line(e.line) + "edge from a vertex to itself");
    if (!is_valid_pose(e.Z)) continue;
    const Matrix6d info = information_from_g2o(e.info, e.Z);
    PairEdge pe;
    if (ia->second < ib->second) {
      pe = make_edge(ia->second, ib->second, e.Z);
      pe.information = info;
    } else {
      pe = make_edge(ib->second, ia->second, se3::inverse(e.Z));
      pe.information = information_of_inverse(info, e.Z);
    }
    data.edges.push_back(pe);
  }
  return data;
}

void write_g2o(const std::string& path, const PoseList& poses, const std::vector<PairEdge>& edges) {
  std::string out;
  for (std::size_t k = 0; k < poses.size(); ++k) {
    out += "VERTEX_SE3:QUAT " + std::to_string(k);
    append_quat(out, poses[k]);
    out += "\n";
  }
  for (const PairEdge& e : edges) {
    check_edge(path, e, poses.size());
    out += "EDGE_SE3:QUAT " + std::to_string(e.i) + " " + std::to_string(e.j);
    append_quat(out, e.T_ij);
    const Matrix6d info = is_valid_pose(e.T_ij) ? information_to_g2o(e.information, e.T_ij) : e.information;
    for (int r = 0; r < 6; ++r)
      for (int c = r; c < 6; ++c) out += " " + io::format_double(info(r, c));
    out += "\n";
  }
  io::write_file_atomic(path, out);
}

}  // namespace pcl_fuser
