// Logging that a fault cannot turn into a flood: a rate limiter for repeated messages and a log file that
// rotates at a size.
#pragma once

#include <cstdint>
#include <cstdio>
#include <map>
#include <mutex>
#include <string>

namespace socnav::server {

// Lets one message per key through every `period_s` seconds and counts the ones it held back; the next
// message let through says how many were. Thread-safe.
class RateLimiter {
 public:
  explicit RateLimiter(double period_s = 10.0) : period_s_(period_s) {}
  // Returns the line to print ("" to print nothing): `message`, with " (N more like it in the last S s)".
  std::string Filter(const std::string& key, const std::string& message);

 private:
  struct Entry {
    double last = -1e18;
    int64_t held = 0;
  };
  double period_s_;
  std::mutex mutex_;
  std::map<std::string, Entry> entries_;
};

// Appends lines to `path`; once it holds more than `max_bytes`, it becomes path.1 (the previous path.1 is
// dropped) and a new file starts. At most 2 x max_bytes on disk. A failed write is dropped (the disk may be
// full: logging must not fail the caller). Thread-safe.
class RotatingLog {
 public:
  RotatingLog(std::string path, int64_t max_bytes);
  ~RotatingLog();
  void Write(const std::string& line);

 private:
  void Open();
  std::string path_;
  int64_t max_bytes_;
  std::mutex mutex_;
  std::FILE* file_ = nullptr;
  int64_t size_ = 0;
};

// A job's log (DATA/logs/job-N.log): what the daemon and the worker's POST /log write to it goes through
// AppendJobLog, which first moves a log of more than `max_bytes` to path.1 (dropping the previous path.1), so a
// job keeps at most about 2 x max_bytes of log. (A local worker's own stdout and stderr, normally empty but
// for a crash message, go straight to the file that was current when its attempt started.) A failed write is
// dropped. Thread-safe.
constexpr int64_t kJobLogMaxBytes = 16 << 20;
void AppendJobLog(const std::string& path, const std::string& text, int64_t max_bytes = kJobLogMaxBytes);
// The job's log as served: path.1 (if any) followed by path.
std::string ReadJobLog(const std::string& path);

}  // namespace socnav::server
