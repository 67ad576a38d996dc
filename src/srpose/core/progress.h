// A terminal progress bar with rate and ETA, written to stderr, at most ~5 times a second.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>

namespace srpose {

class ProgressBar {
 public:
  // total <= 0 means unknown; unit names what is counted ("pairs", "steps").
  ProgressBar(std::string label, int64_t total, std::string unit, bool enabled = true);
  ~ProgressBar();
  // Advances by n and sets the trailing status text (e.g. "loss 0.41").
  void Update(int64_t n, const std::string& status = "");
  void Finish();
  double Rate() const;  // units per second since start

 private:
  void Draw(bool force);

  std::string label_, unit_, status_;
  int64_t total_, done_ = 0;
  bool enabled_, finished_ = false;
  std::chrono::steady_clock::time_point start_, last_draw_;
};

}  // namespace srpose
