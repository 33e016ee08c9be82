#pragma once
// A one-line progress bar for long runs (classical graphs), redrawn in place on a terminal.
#include <chrono>
#include <mutex>
#include <ostream>
#include <string>

namespace pcl_fuser {

class ProgressBar {
 public:
  ProgressBar(std::ostream& out, bool enabled) : out_(out), enabled_(enabled) {}
  /// Thread-safe; redraws at most every 100 ms (and always at fraction 1).
  void update(const std::string& stage, double fraction) {
    if (!enabled_) return;
    std::lock_guard<std::mutex> lock(mutex_);
    const auto now = std::chrono::steady_clock::now();
    if (fraction < 1.0 && stage == stage_ && now - last_ < std::chrono::milliseconds(100)) return;
    last_ = now;
    stage_ = stage;
    const int width = 30;
    const int filled = static_cast<int>(width * std::min(1.0, std::max(0.0, fraction)));
    out_ << "\r" << stage << " [" << std::string(filled, '#') << std::string(width - filled, '.') << "] "
         << static_cast<int>(100 * fraction) << "%   " << std::flush;
    drawn_ = true;
  }
  void finish() {
    if (enabled_ && drawn_) out_ << "\n" << std::flush;
    drawn_ = false;
  }

 private:
  std::ostream& out_;
  bool enabled_;
  bool drawn_ = false;
  std::mutex mutex_;
  std::string stage_;
  std::chrono::steady_clock::time_point last_{};
};

}  // namespace pcl_fuser
