// The timing under every `srpose bench` kind (docs/PERFORMANCE.md): a timing loop with a
// peak-memory probe, random model inputs, and the regressor / sgemm / train-step drivers.
#pragma once

#include <torch/types.h>

#include <cstdint>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include "srpose/core/precision.h"
#include "srpose/model/options.h"
#include "srpose/model/srpose_model.h"

namespace srpose {

struct TimingOptions {
  int warmup = 1;
  int runs = 5;
  torch::Device device = torch::kCPU;      // CUDA work is synchronised around each run
  Precision precision = Precision::kFp32;  // regressor, train-step: the forward's autocast
};

struct Timing {
  std::vector<double> ms;  // one per timed run
  double median_ms = 0, min_ms = 0, max_ms = 0;
  // Process CPU time (all threads, user + system) per run, median: on a shared machine
  // wall time mostly measures the neighbours, this what the work itself costs.
  double cpu_median_ms = 0;
  // Resident memory: the process high-water mark over the timed runs (VmHWM, reset through
  // /proc/self/clear_refs before them) and its rise over the resident size just before.
  double peak_rss_mb = 0, peak_delta_mb = 0;
  bool peak_reset = false;  // false: clear_refs refused, peak_rss_mb is the process lifetime's
  double gpu_peak_mb = 0;   // CUDA devices: the caching allocator's peak over the timed runs
};

// Runs fn `warmup` times, then `runs` times, timing each run.
Timing TimeRuns(const std::function<void()>& fn, const TimingOptions& options);

// Fields of /proc/self/status in KiB ("VmHWM", "VmRSS"); -1 when unreadable.
int64_t ProcStatusKb(const std::string& field);
// Resets VmHWM to the current resident size; false when the kernel refuses.
bool ResetPeakRss();

// A random batch: keypoints uniform in a 640 x 480 image, L2-normalised Gaussian descriptors,
// pinhole K with f in [400, 600] and the principal point near the centre; no masks.
PoseInput RandomPoseInput(int64_t batch, int64_t m, int64_t n, int descriptor_dim,
                          torch::Generator& generator, torch::Device device = torch::kCPU);

struct BenchResult {
  std::string what;
  Timing timing;
  double flops = 0;        // per run (0 when not counted)
  double gflops = 0;       // flops / median
  double items_per_s = 0;  // pairs per second (train-step, regressor)
  // train-step on the CPU: the median ms of each part of the timed steps, in step order
  // (zero_grad, forward + loss, backward, optimizer).
  std::vector<std::pair<std::string, double>> phases_ms;
};

// Forward of a randomly initialised model (options, descriptor_dim) on random features,
// under NoGradGuard, in eval mode.
BenchResult BenchRegressor(const ModelOptions& options, int descriptor_dim, int64_t batch,
                           int64_t keypoints, const TimingOptions& timing, uint64_t seed = 0);

// size x size @ size x size float32 product through LibTorch (at::mm).
BenchResult BenchSgemm(int64_t size, const TimingOptions& timing, uint64_t seed = 0);
// C [m, n] = A [m, k] B [k, n] in `dtype` (float32 or bfloat16): the rate of one product
// shape, e.g. the regressor's per-head attention products (k or n = head dim).
BenchResult BenchGemm(int64_t m, int64_t k, int64_t n, torch::ScalarType dtype,
                      const TimingOptions& timing, uint64_t seed = 0);

// One optimisation step on cached features: zero_grad, forward, PoseLoss, backward, AdamW.
// Nothing else (no data loading, no logging, no host syncs beyond the loss) is on the path.
// recompute_layers / attention: SRPoseImpl::set_recompute_layers and set_attention
// (trainer.recompute_layers, trainer.attention).
BenchResult BenchTrainStep(const ModelOptions& options, int descriptor_dim, int64_t batch,
                           int64_t keypoints, const TimingOptions& timing, uint64_t seed = 0,
                           bool recompute_layers = false,
                           AttentionPath attention = AttentionPath::kAuto);

}  // namespace srpose
