#include "server/logging.h"

#include <chrono>
#include <sys/stat.h>

#include <cstdio>

namespace socnav::server {

namespace {
double MonotonicSeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}
}  // namespace

std::string RateLimiter::Filter(const std::string& key, const std::string& message) {
  const double now = MonotonicSeconds();
  std::lock_guard lock(mutex_);
  Entry& e = entries_[key];
  if (now - e.last < period_s_) {
    ++e.held;
    return "";
  }
  std::string out = message;
  if (e.held > 0) {
    out += " (" + std::to_string(e.held) + " more like it in the last " +
           std::to_string(static_cast<int>(now - e.last)) + " s)";
  }
  e.last = now;
  e.held = 0;
  if (entries_.size() > 1000) entries_.clear();  // keys are few; never grow without bound
  return out;
}

RotatingLog::RotatingLog(std::string path, int64_t max_bytes) : path_(std::move(path)), max_bytes_(max_bytes) {
  Open();
}

RotatingLog::~RotatingLog() {
  if (file_) std::fclose(file_);
}

void RotatingLog::Open() {
  file_ = std::fopen(path_.c_str(), "ae");  // close-on-exec: workers write their own logs
  size_ = 0;
  if (file_) {
    std::fseek(file_, 0, SEEK_END);
    size_ = std::ftell(file_);
  }
}

void RotatingLog::Write(const std::string& line) {
  std::lock_guard lock(mutex_);
  if (!file_ || size_ >= max_bytes_) {
    if (file_) std::fclose(file_);
    file_ = nullptr;
    if (size_ >= max_bytes_) std::rename(path_.c_str(), (path_ + ".1").c_str());
    Open();
    if (!file_) return;
  }
  if (std::fwrite(line.data(), 1, line.size(), file_) == line.size() && std::fputc('\n', file_) != EOF) {
    size_ += static_cast<int64_t>(line.size()) + 1;
  }
  std::fflush(file_);
}

namespace {
std::mutex& JobLogMutex() {
  static std::mutex m;
  return m;
}
}  // namespace

void AppendJobLog(const std::string& path, const std::string& text, int64_t max_bytes) {
  std::lock_guard lock(JobLogMutex());
  struct stat st {};
  if (stat(path.c_str(), &st) == 0 && st.st_size > 0 && st.st_size + static_cast<int64_t>(text.size()) > max_bytes) {
    std::rename(path.c_str(), (path + ".1").c_str());
  }
  std::FILE* f = std::fopen(path.c_str(), "ae");
  if (!f) return;
  std::fwrite(text.data(), 1, text.size(), f);
  std::fclose(f);
}

std::string ReadJobLog(const std::string& path) {
  std::string out;
  for (const std::string& p : {path + ".1", path}) {
    std::FILE* f = std::fopen(p.c_str(), "rbe");
    if (!f) continue;
    char buf[65536];
    size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) out.append(buf, n);
    std::fclose(f);
  }
  return out;
}

}  // namespace socnav::server
