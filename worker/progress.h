// Progress display for a job run from a terminal or a script.
//
// On a TTY: one redrawn line "[#######.....]  42.0%  ETA 1m20s  step 12000/200000 ...". Otherwise plain lines
// "progress 42.0% eta 80s: step ..." at most every `line_interval` seconds (and at 100%), for logs and CI.
#pragma once

#include <chrono>
#include <cstdio>
#include <mutex>
#include <optional>
#include <string>

namespace socnav::worker {

class ProgressDisplay {
 public:
  // `tty`: draw a bar (else plain lines) on `out`.
  ProgressDisplay(std::FILE* out, bool tty, double line_interval_s = 5.0);

  void Update(double fraction, const std::string& message);
  // Prints a log line without breaking the bar.
  void Line(const std::string& line);
  // Ends the bar's line.
  void Finish();

  // Seconds left, estimated from the rate since the first report (nullopt before it can tell).
  std::optional<double> Eta() const;
  static std::string FormatDuration(double seconds);

 private:
  using Clock = std::chrono::steady_clock;
  void Draw();

  std::FILE* out_;
  bool tty_;
  double line_interval_s_;
  std::mutex mutex_;
  double fraction_ = 0;
  std::string message_;
  std::optional<Clock::time_point> first_at_;
  double first_fraction_ = 0;
  Clock::time_point last_draw_{};
  double last_line_fraction_ = -1;
  bool bar_visible_ = false;
};

}  // namespace socnav::worker
