#pragma once
// Error types. InvalidInput = the caller gave something unusable (CLI exit code 2);
// any other std::exception = internal error (exit code 1).
#include <stdexcept>
#include <string>

namespace pcl_fuser {

class InvalidInput : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// A file that cannot be read or parsed; the message names the file and the problem.
class FileError : public InvalidInput {
 public:
  FileError(const std::string& path, const std::string& problem)
      : InvalidInput(path + ": " + problem), path_(path) {}
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

}  // namespace pcl_fuser
