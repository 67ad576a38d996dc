#include "srpose/bench/timing.h"

#include <time.h>
#include <torch/cuda.h>
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <fstream>
#include <sstream>

#include "srpose/core/cuda_memory.h"
#include "srpose/core/error.h"
#include "srpose/geometry/rotation.h"
#include "srpose/model/flops.h"
#include "srpose/model/loss.h"

namespace srpose {
namespace {

void Synchronize(const torch::Device& device) {
  if (device.is_cuda()) torch::cuda::synchronize(device.index());
}

double CpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e3 + ts.tv_nsec / 1e6;
}

double MedianOf(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

}  // namespace

int64_t ProcStatusKb(const std::string& field) {
  std::ifstream in("/proc/self/status");
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind(field + ":", 0) != 0) continue;
    std::istringstream value(line.substr(field.size() + 1));
    int64_t kb = -1;
    value >> kb;
    return kb;
  }
  return -1;
}

bool ResetPeakRss() {
  std::ofstream out("/proc/self/clear_refs");
  if (!out) return false;
  out << "5" << std::flush;
  return static_cast<bool>(out);
}

Timing TimeRuns(const std::function<void()>& fn, const TimingOptions& options) {
  SRPOSE_CHECK(options.runs >= 1, "bench: --runs must be >= 1, got ", options.runs);
  SRPOSE_CHECK(options.warmup >= 0, "bench: warm-up runs must be >= 0, got ", options.warmup);
  for (int i = 0; i < options.warmup; ++i) fn();
  Synchronize(options.device);
  Timing t;
  t.peak_reset = ResetPeakRss();
  ResetCudaPeak(options.device);
  const int64_t before_kb = ProcStatusKb("VmRSS");
  std::vector<double> cpu;
  for (int i = 0; i < options.runs; ++i) {
    const auto start = std::chrono::steady_clock::now();
    const double cpu_start = CpuMs();
    fn();
    Synchronize(options.device);
    cpu.push_back(CpuMs() - cpu_start);
    t.ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
            .count());
  }
  const int64_t peak_kb = ProcStatusKb("VmHWM");
  t.median_ms = MedianOf(t.ms);
  t.cpu_median_ms = MedianOf(cpu);
  t.min_ms = *std::min_element(t.ms.begin(), t.ms.end());
  t.max_ms = *std::max_element(t.ms.begin(), t.ms.end());
  t.peak_rss_mb = peak_kb / 1024.0;
  t.peak_delta_mb = std::max<int64_t>(0, peak_kb - before_kb) / 1024.0;
  t.gpu_peak_mb = CudaPeakMb(options.device);
  return t;
}

PoseInput RandomPoseInput(int64_t batch, int64_t m, int64_t n, int descriptor_dim,
                          torch::Generator& generator, torch::Device device) {
  const auto f32 = torch::TensorOptions().dtype(torch::kFloat32);
  auto keypoints = [&](int64_t k) {
    auto p = torch::rand({batch, k, 2}, generator, f32);
    return p * torch::tensor({640.0f, 480.0f});
  };
  auto descriptors = [&](int64_t k) {
    auto d = torch::randn({batch, k, descriptor_dim}, generator, f32);
    return d / d.norm(2, -1, true);
  };
  auto intrinsics = [&]() {
    const auto u = torch::rand({batch, 3}, generator, f32);
    auto K = torch::zeros({batch, 3, 3}, f32);
    K.select(1, 0).select(1, 0).copy_(400 + 200 * u.select(1, 0));
    K.select(1, 1).select(1, 1).copy_(400 + 200 * u.select(1, 0));
    K.select(1, 0).select(1, 2).copy_(310 + 20 * u.select(1, 1));
    K.select(1, 1).select(1, 2).copy_(230 + 20 * u.select(1, 2));
    K.select(1, 2).select(1, 2).fill_(1);
    return K;
  };
  PoseInput in;
  in.keypoints0 = keypoints(m).to(device);
  in.descriptors0 = descriptors(m).to(device);
  in.keypoints1 = keypoints(n).to(device);
  in.descriptors1 = descriptors(n).to(device);
  in.intrinsics0 = intrinsics().to(device);
  in.intrinsics1 = intrinsics().to(device);
  return in;
}

BenchResult BenchRegressor(const ModelOptions& options, int descriptor_dim, int64_t batch,
                           int64_t keypoints, const TimingOptions& timing, uint64_t seed) {
  torch::manual_seed(seed);
  auto generator = torch::make_generator<torch::CPUGeneratorImpl>(seed);
  SRPose model(options, descriptor_dim);
  model->eval();
  model->to(timing.device);
  const PoseInput input =
      RandomPoseInput(batch, keypoints, keypoints, descriptor_dim, generator, timing.device);
  torch::NoGradGuard no_grad;
  BenchResult r;
  r.what = "regressor";
  r.timing = TimeRuns([&] { ForwardAt(*model, input, timing.precision); }, timing);
  r.flops = CountForwardFlops(options, descriptor_dim, batch, keypoints, keypoints).total();
  r.gflops = r.flops / (r.timing.median_ms * 1e6);
  r.items_per_s = batch / (r.timing.median_ms / 1e3);
  return r;
}

BenchResult BenchGemm(int64_t m, int64_t k, int64_t n, torch::ScalarType dtype,
                      const TimingOptions& timing, uint64_t seed) {
  SRPOSE_CHECK(m >= 1 && k >= 1 && n >= 1, "bench: gemm sizes must be >= 1, got ", m, "x", k, "x",
               n);
  auto generator = torch::make_generator<torch::CPUGeneratorImpl>(seed);
  const auto a = torch::randn({m, k}, generator).to(timing.device, dtype);
  const auto b = torch::randn({k, n}, generator).to(timing.device, dtype);
  auto c = torch::empty({m, n}, a.options());
  torch::NoGradGuard no_grad;
  BenchResult r;
  r.what = "gemm";
  r.timing = TimeRuns([&] { torch::mm_out(c, a, b); }, timing);
  r.flops = MatmulFlops(m, k, n);
  r.gflops = r.flops / (r.timing.median_ms * 1e6);
  return r;
}

BenchResult BenchSgemm(int64_t size, const TimingOptions& timing, uint64_t seed) {
  BenchResult r = BenchGemm(size, size, size, torch::kFloat32, timing, seed);
  r.what = "sgemm";
  return r;
}

BenchResult BenchTrainStep(const ModelOptions& options, int descriptor_dim, int64_t batch,
                           int64_t keypoints, const TimingOptions& timing, uint64_t seed,
                           bool recompute_layers, AttentionPath attention) {
  torch::manual_seed(seed);
  auto generator = torch::make_generator<torch::CPUGeneratorImpl>(seed);
  SRPose model(options, descriptor_dim);
  model->set_recompute_layers(recompute_layers);
  model->set_attention(attention);
  model->train();
  model->to(timing.device);
  torch::optim::AdamW optimizer(model->parameters(), torch::optim::AdamWOptions(1e-4));
  // Cached features and ground truth prepared once, off the timed path.
  const PoseInput input =
      RandomPoseInput(batch, keypoints, keypoints, descriptor_dim, generator, timing.device);
  const auto R_gt =
      geometry::Rotation6dToMatrix(torch::randn({batch, 6}, generator)).to(timing.device);
  const auto t_gt = torch::randn({batch, 3}, generator).to(timing.device);
  const LossOptions loss_options;
  BenchResult r;
  r.what = "train-step";
  const ScopedMatmulPrecision matmul_precision(timing.precision, timing.device);
  // On the CPU the step is timed in parts too (a CUDA step would need a sync per part).
  std::vector<std::vector<double>> parts(4);
  const bool split = timing.device.is_cpu();
  auto mark = std::chrono::steady_clock::now();
  const auto lap = [&](size_t part) {
    if (!split) return;
    const auto now = std::chrono::steady_clock::now();
    parts[part].push_back(std::chrono::duration<double, std::milli>(now - mark).count());
    mark = now;
  };
  r.timing = TimeRuns(
      [&] {
        mark = std::chrono::steady_clock::now();
        optimizer.zero_grad();
        lap(0);
        const PoseOutput out = ForwardAt(*model, input, timing.precision);
        const auto loss = PoseLoss(out.rotation, out.translation, R_gt, t_gt, loss_options).total;
        lap(1);
        loss.backward();
        lap(2);
        optimizer.step();
        lap(3);
      },
      timing);
  const char* names[] = {"zero_grad", "forward_loss", "backward", "optimizer"};
  for (size_t i = 0; split && i < parts.size(); ++i) {
    // The warm-up runs come first: the timed ones are the last `runs`.
    const std::vector<double> timed(parts[i].end() - timing.runs, parts[i].end());
    r.phases_ms.emplace_back(names[i], MedianOf(timed));
  }
  // Backward costs about two forwards (plus the rerun forward with recompute_layers, which
  // is not counted: flops are the step's useful work).
  r.flops = 3 * CountForwardFlops(options, descriptor_dim, batch, keypoints, keypoints).total();
  r.gflops = r.flops / (r.timing.median_ms * 1e6);
  r.items_per_s = batch / (r.timing.median_ms / 1e3);
  return r;
}

}  // namespace srpose
