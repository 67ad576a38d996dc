#include "srpose/core/progress.h"

#include <unistd.h>

#include <cstdio>

namespace srpose {

ProgressBar::ProgressBar(std::string label, int64_t total, std::string unit, bool enabled)
    : label_(std::move(label)), unit_(std::move(unit)), total_(total), enabled_(enabled),
      start_(std::chrono::steady_clock::now()), last_draw_(start_) {}

ProgressBar::~ProgressBar() { Finish(); }

double ProgressBar::Rate() const {
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  return s > 0 ? done_ / s : 0.0;
}

void ProgressBar::Update(int64_t n, const std::string& status) {
  done_ += n;
  status_ = status;
  Draw(false);
}

void ProgressBar::Finish() {
  if (finished_) return;
  finished_ = true;
  Draw(true);
  if (enabled_) std::fputc('\n', stderr);
}

void ProgressBar::Draw(bool force) {
  if (!enabled_) return;
  const auto now = std::chrono::steady_clock::now();
  if (!force && now - last_draw_ < std::chrono::milliseconds(200)) return;
  last_draw_ = now;
  const double rate = Rate();
  char eta[32] = "--:--";
  if (total_ > 0 && rate > 0) {
    const int64_t left = static_cast<int64_t>((total_ - done_) / rate);
    std::snprintf(eta, sizeof(eta), "%02lld:%02lld", static_cast<long long>(left / 60),
                  static_cast<long long>(left % 60));
  }
  std::string bar;
  if (total_ > 0) {
    const int width = 24;
    const int filled = static_cast<int>(width * std::min<double>(1.0, double(done_) / total_));
    bar = "[" + std::string(filled, '#') + std::string(width - filled, '.') + "] ";
  }
  const char* end = isatty(STDERR_FILENO) ? "\r" : "\n";
  if (total_ > 0) {
    std::fprintf(stderr, "%s %s%lld/%lld %s | %.1f %s/s | ETA %s | %s   %s", label_.c_str(),
                 bar.c_str(), static_cast<long long>(done_), static_cast<long long>(total_),
                 unit_.c_str(), rate, unit_.c_str(), eta, status_.c_str(), force ? "" : end);
  } else {
    std::fprintf(stderr, "%s %lld %s | %.1f %s/s | %s   %s", label_.c_str(),
                 static_cast<long long>(done_), unit_.c_str(), rate, unit_.c_str(),
                 status_.c_str(), force ? "" : end);
  }
  std::fflush(stderr);
}

}  // namespace srpose
