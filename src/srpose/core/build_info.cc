#include "srpose/core/build_info.h"

#include <ATen/Version.h>
#include <torch/cuda.h>
#include <torch/version.h>

#include <cstdio>

#ifdef SRPOSE_WITH_CUDA
#include <ATen/cuda/CUDAContext.h>
#endif

namespace srpose {

std::string BuildSetting(const std::string& key) {
  static const std::string config = at::show_config();
  const std::string line_start = "Build settings: ";
  const size_t line = config.find(line_start);
  if (line == std::string::npos) return "";
  const size_t end = config.find('\n', line);
  const std::string settings =
      ", " + config.substr(line + line_start.size(), end - line - line_start.size());
  const size_t at = settings.find(", " + key + "=");
  if (at == std::string::npos) return "";
  const size_t value = at + key.size() + 3;
  return settings.substr(value, settings.find(',', value) - value);
}

BuildInfo ReadBuildInfo() {
  BuildInfo info;
  info.srpose_version = SRPOSE_VERSION;
  info.libtorch_version = TORCH_VERSION;
  info.cuda_compiled = BuildSetting("USE_CUDA") == "ON";
  if (info.cuda_compiled) info.cuda_version = BuildSetting("CUDA_VERSION");
  info.blas = BuildSetting("BLAS_INFO");
  return info;
}

std::vector<std::string> VisibleGpus() {
  std::vector<std::string> gpus;
#ifdef SRPOSE_WITH_CUDA
  const int count = static_cast<int>(torch::cuda::device_count());
  for (int i = 0; i < count; ++i) {
    const cudaDeviceProp* p = at::cuda::getDeviceProperties(static_cast<c10::DeviceIndex>(i));
    char memory[64];
    std::snprintf(memory, sizeof(memory), ", %.1f GiB, sm_%d%d",
                  static_cast<double>(p->totalGlobalMem) / (1 << 30), p->major, p->minor);
    gpus.push_back("cuda:" + std::to_string(i) + " " + p->name + memory);
  }
#endif
  return gpus;
}

std::string FormatBuildInfo(const BuildInfo& info, const std::vector<std::string>& gpus,
                            const std::string& blas_library, const std::string& malloc_library) {
  std::string out = "srpose " + info.srpose_version + "\n";
  out += "libtorch " + info.libtorch_version + "\n";
  out += "cuda: " +
         (info.cuda_compiled ? "compiled in (CUDA " + info.cuda_version + ")"
                             : std::string("not compiled in")) +
         "\n";
  out +=
      "gpus: " + (gpus.empty() ? std::string("none visible") : std::to_string(gpus.size())) + "\n";
  for (const std::string& gpu : gpus) out += "  " + gpu + "\n";
  out += "blas: " + (info.blas.empty() ? std::string("unknown") : info.blas) + " (sgemm_ from " +
         blas_library + ")\n";
  out += "malloc: " + malloc_library + "\n";
  return out;
}

}  // namespace srpose
