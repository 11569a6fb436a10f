#include "worker/progress.h"

#include <algorithm>
#include <cmath>

namespace socnav::worker {

ProgressDisplay::ProgressDisplay(std::FILE* out, bool tty, double line_interval_s)
    : out_(out), tty_(tty), line_interval_s_(line_interval_s) {}

std::string ProgressDisplay::FormatDuration(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  const long t = std::lround(s);
  char buf[32];
  if (t >= 3600) {
    std::snprintf(buf, sizeof buf, "%ldh%02ldm", t / 3600, (t / 60) % 60);
  } else if (t >= 60) {
    std::snprintf(buf, sizeof buf, "%ldm%02lds", t / 60, t % 60);
  } else {
    std::snprintf(buf, sizeof buf, "%lds", t);
  }
  return buf;
}

std::optional<double> ProgressDisplay::Eta() const {
  if (!first_at_) return std::nullopt;
  const double elapsed = std::chrono::duration<double>(Clock::now() - *first_at_).count();
  const double done = fraction_ - first_fraction_;
  if (done <= 1e-6 || elapsed < 0.5) return std::nullopt;
  return elapsed / done * (1.0 - fraction_);
}

void ProgressDisplay::Update(double fraction, const std::string& message) {
  std::lock_guard lock(mutex_);
  fraction_ = std::clamp(std::isfinite(fraction) ? fraction : 0.0, 0.0, 1.0);
  message_ = message;
  if (!first_at_) {
    first_at_ = Clock::now();
    first_fraction_ = fraction_;
  }
  const auto now = Clock::now();
  if (tty_) {
    if (now - last_draw_ < std::chrono::milliseconds(100) && fraction_ < 1.0) return;
  } else {
    const bool due = std::chrono::duration<double>(now - last_draw_).count() >= line_interval_s_;
    if (!(due || (fraction_ >= 1.0 && last_line_fraction_ < 1.0))) return;
    last_line_fraction_ = fraction_;
  }
  last_draw_ = now;
  Draw();
}

void ProgressDisplay::Draw() {
  const auto eta = Eta();
  const std::string eta_text = eta ? FormatDuration(*eta) : "?";
  if (tty_) {
    constexpr int kWidth = 30;
    const int filled = static_cast<int>(fraction_ * kWidth + 0.5);
    std::string bar(static_cast<size_t>(filled), '#');
    bar += std::string(static_cast<size_t>(kWidth - filled), '.');
    std::string msg = message_;
    if (msg.size() > 60) msg = msg.substr(0, 57) + "...";
    std::fprintf(out_, "\r\033[K[%s] %5.1f%%  ETA %s  %s", bar.c_str(), fraction_ * 100.0, eta_text.c_str(),
                 msg.c_str());
    bar_visible_ = true;
  } else {
    std::fprintf(out_, "progress %.1f%% eta %s: %s\n", fraction_ * 100.0, eta_text.c_str(), message_.c_str());
  }
  std::fflush(out_);
}

void ProgressDisplay::Line(const std::string& line) {
  std::lock_guard lock(mutex_);
  if (tty_ && bar_visible_) std::fprintf(out_, "\r\033[K");
  std::fprintf(out_, "%s\n", line.c_str());
  if (tty_ && bar_visible_) Draw();
  std::fflush(out_);
}

void ProgressDisplay::Finish() {
  std::lock_guard lock(mutex_);
  if (tty_ && bar_visible_) {
    Draw();
    std::fprintf(out_, "\n");
    bar_visible_ = false;
  }
  std::fflush(out_);
}

}  // namespace socnav::worker
