#pragma once
// Command-line parsing shared by the fuser_* tools, and their exit-code convention.
//
// Syntax: `--name VALUE`, `--name=VALUE`, switches `--name`, positionals; `--` ends the options
// (everything after it is positional); `-h` / `--help` prints the usage and exits 0. A lone `-`
// and negative numbers are positionals. Errors (unknown option, missing value, a value given to a
// switch, a bad number, wrong number of positionals) throw InvalidInput with one clear line.
//
// Exit codes (run_cli): 0 success, 2 bad input (InvalidInput / FileError: one line
// `fuser_xxx: error: <msg>` on stderr), 1 internal error (any other exception, same format).
//
// ---- The fuser_align contract -------------------------------------------------------------------
//   fuser_align [--method NAME] [--model FILE] [--surrogate FILE] [--out FILE] [--gt FILE]
//               [--reference K] [--threads N] [--merged FILE.ply] [--voxel M] [--quiet] INPUT...
//   INPUT...        one data folder (scan_*.ply, else every *.ply / *.pcd, sorted by name; see
//                   scan_io.hpp) or two or more cloud files (.ply / .pcd), in scan order.
//   --method NAME   fuser+icp (default), fuser, fuser-df, classical-full, classical-sparse
//                   (AlignOptions::method).
//   --model FILE    prior weights (.safetensors); default: the shipped model.
//   --surrogate FILE  FUSER-DF surrogate weights; default: the shipped one.
//   --out FILE      write the poses (gauge-fixed to --reference); format by extension
//                   (.txt .log .tum .json .g2o .kitti, pose_io.hpp); .json and .g2o also get the edges.
//                   Without --out the poses go to stdout in the .txt format.
//   --gt FILE       ground truth (any pose format); prints the metrics table (metrics.hpp).
//                   A data folder's poses.txt is not used unless given here.
//   --reference K   gauge: output poses satisfy T_K = I (default 0; 0 <= K < number of scans).
//   --threads N     worker threads, 0 = all cores (default 0).
//   --merged FILE.ply  write the merged cloud (all registered scans in the reference frame,
//                   binary PLY, one colour per scan).
//   --voxel M       front-end voxel leaf size in metres (default: the method's).
//   --quiet         no progress or table on stdout/stderr; errors are still printed.
//   Exit 0 when it ran (even if some scans could not be registered: they are NaN in the output
//   and a warning is printed), 2 on bad input (unknown method, unreadable file, K out of range,
//   fewer than two scans), 1 on an internal error.
// --------------------------------------------------------------------------------------------------
#include <functional>
#include <map>
#include <stdexcept>
#include <string>
#include <vector>

namespace pcl_fuser::cli {

/// Thrown by ArgParser::parse for -h / --help; run_cli prints text to stdout and returns 0.
class HelpRequested : public std::runtime_error {
 public:
  explicit HelpRequested(const std::string& text) : std::runtime_error(text) {}
};

class ArgParser {
 public:
  /// program: the tool's name (for usage); summary: one line of what it does.
  explicit ArgParser(std::string program, std::string summary = "");

  /// An option that takes a value. default_value "" with required = false means "no default".
  ArgParser& option(const std::string& name, const std::string& value_name, const std::string& help,
                    const std::string& default_value = "", bool required = false);
  /// A switch (no value).
  ArgParser& flag(const std::string& name, const std::string& help);
  /// Positionals: name for usage, and how many are accepted (max = -1: no limit).
  ArgParser& positionals(const std::string& name, const std::string& help, int min_count, int max_count = -1);

  /// Parses argv[1..argc); throws InvalidInput or HelpRequested.
  void parse(int argc, const char* const* argv);
  void parse(const std::vector<std::string>& args);

  /// Given on the command line (a switch that was set, an option with a value).
  bool has(const std::string& name) const;
  /// Value of an option (the last one given), else its default; InvalidInput if neither.
  std::string get(const std::string& name) const;
  std::string get_or(const std::string& name, const std::string& fallback) const;
  /// Every value given for a repeatable option, in order.
  std::vector<std::string> get_all(const std::string& name) const;
  double get_double(const std::string& name) const;
  double get_double_or(const std::string& name, double fallback) const;
  long long get_int(const std::string& name) const;
  long long get_int_or(const std::string& name, long long fallback) const;
  /// get_int for options stored as int: a value outside int's range is InvalidInput, not truncated.
  int get_int32(const std::string& name) const;
  int get_int32_or(const std::string& name, int fallback) const;
  const std::vector<std::string>& positional() const { return positional_; }

  std::string usage() const;

 private:
  struct Spec {
    std::string value_name;  // empty for switches
    std::string help;
    std::string default_value;
    bool takes_value = false;
    bool required = false;
  };
  const Spec& spec(const std::string& name) const;  // InvalidInput for unregistered names (a bug)

  std::string program_;
  std::string summary_;
  std::vector<std::string> order_;
  std::map<std::string, Spec> specs_;
  std::map<std::string, std::vector<std::string>> values_;
  std::string pos_name_ = "ARG";
  std::string pos_help_;
  int pos_min_ = 0;
  int pos_max_ = 0;
  std::vector<std::string> positional_;
};

/// Runs body and maps its outcome to an exit code (see above), printing `program: error: msg`.
int run_cli(const std::string& program, const std::function<int()>& body);

}  // namespace pcl_fuser::cli
