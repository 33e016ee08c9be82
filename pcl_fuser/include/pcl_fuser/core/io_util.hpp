#pragma once
// Small file and text helpers shared by the core readers/writers and the tools.
#include <functional>
#include <ostream>
#include <string>
#include <string_view>
#include <vector>

namespace pcl_fuser::io {

/// Whole file as bytes; FileError if it cannot be opened or read.
std::string read_file(const std::string& path);

/// Writes data to a temporary file beside path, then renames it over path (readers never see a
/// half-written file). FileError on any failure; the temporary is removed.
void write_file_atomic(const std::string& path, const std::string& data);
/// The same for content streamed by fill (large files that should not be copied into one string).
void write_file_atomic(const std::string& path, const std::function<void(std::ostream&)>& fill);

/// Lower-case extension including the dot (".ply"), "" if none.
std::string lower_extension(const std::string& path);

/// Whitespace-separated tokens of a line ('\r' counts as whitespace).
std::vector<std::string_view> split_ws(std::string_view line);

/// Strict number parsing: the whole token must be a number ("nan"/"inf" accepted, leading '+' ok).
bool parse_double(std::string_view token, double& out);
bool parse_int(std::string_view token, long long& out);

/// Shortest text that reads back to exactly the same double ("nan" for NaN).
std::string format_double(double v);

/// Splits text into lines (handles \n and \r\n); line numbers are index + 1.
std::vector<std::string_view> split_lines(std::string_view text);

/// Line without a trailing '#' comment and surrounding whitespace.
std::string_view strip_comment(std::string_view line);

}  // namespace pcl_fuser::io
