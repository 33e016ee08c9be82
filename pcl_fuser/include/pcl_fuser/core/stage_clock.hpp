#pragma once
// Wall time per stage of a run, from the progress callback: a stage lasts from its first report
// to the first report of the next one (what `fuser_align --timings` prints).
#include <chrono>
#include <cstdio>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

namespace pcl_fuser {

class StageClock {
 public:
  StageClock() : start_(Clock::now()) {}
  /// Thread-safe; a stage name seen again after another one starts a new entry.
  void mark(const std::string& stage) {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!stages_.empty() && stages_.back().first == stage) return;
    stages_.emplace_back(stage, seconds());
  }
  /// "load 0.41 s, fuser 1.92 s, ..." up to now.
  std::string summary() {
    std::lock_guard<std::mutex> lock(mutex_);
    const double end = seconds();
    std::string s;
    char buf[96];
    for (std::size_t k = 0; k < stages_.size(); ++k) {
      const double until = k + 1 < stages_.size() ? stages_[k + 1].second : end;
      std::snprintf(buf, sizeof(buf), "%s%s %.2f s", k ? ", " : "", stages_[k].first.c_str(), until - stages_[k].second);
      s += buf;
    }
    std::snprintf(buf, sizeof(buf), " (total %.2f s)", end);
    return s + buf;
  }

 private:
  using Clock = std::chrono::steady_clock;
  double seconds() const { return std::chrono::duration<double>(Clock::now() - start_).count(); }
  Clock::time_point start_;
  std::mutex mutex_;
  std::vector<std::pair<std::string, double>> stages_;
};

}  // namespace pcl_fuser
