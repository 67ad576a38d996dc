// The logged values of the training steps since the last metrics.csv row, summed where the
// step computed them (the device): the host reads them once per row (trainer.log_every), so
// a CUDA step never waits for its own loss.
#pragma once

#include <torch/types.h>

#include <chrono>
#include <string>
#include <vector>

#include "srpose/core/error.h"
#include "srpose/model/loss.h"
#include "srpose/train/metrics_log.h"

namespace srpose {

// Thrown when the loss becomes NaN or infinite; the last good checkpoint is kept.
class DivergedError : public Error {
 public:
  using Error::Error;
};

class StepLog {
 public:
  // One step's terms, of `pairs` pairs (all ranks), step number `step`.
  void Add(const LossTerms& terms, int64_t pairs, int64_t step);
  int64_t steps() const { return steps_; }
  // Pairs per second since the log was (re)started.
  double PairsPerSecond() const;
  // Throws DivergedError unless every loss since the last row was finite (the last
  // checkpoint predates them: this is called before every save). One wait for the device.
  void CheckFinite(const std::string& out_dir) const;
  // The means as a train row of metrics.csv, after CheckFinite; the log then starts over.
  MetricsRow TakeRow(int64_t epoch, int64_t step, double lr, const std::string& out_dir);

 private:
  // `not_finite`: the summed flag, as read from the device.
  void ThrowIfNotFinite(double not_finite, const std::string& out_dir) const;
  // Per step, each in float64 as the host would sum them: loss, the loss terms, the mean
  // rotation and translation-angle errors (degrees), the mean translation error and
  // whether the loss was not finite.
  torch::Tensor sums_;
  int64_t steps_ = 0, pairs_ = 0, first_step_ = 0;
  std::chrono::steady_clock::time_point since_ = std::chrono::steady_clock::now();
};

}  // namespace srpose
