#include "srpose/core/runtime.h"

#include <link.h>
#include <spdlog/spdlog.h>
#include <torch/cuda.h>
#include <torch/utils.h>

#include <filesystem>
#include <mutex>
#include <thread>

#include "srpose/core/error.h"

namespace srpose {

void SetThreads(int threads) {
  const int n = threads > 0 ? threads : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  torch::set_num_threads(n);
}

int Threads() { return torch::get_num_threads(); }

torch::Device ParseDevice(const std::string& name) {
  if (name == "cpu") return torch::kCPU;
  if (name.rfind("cuda", 0) == 0) {
    SRPOSE_CHECK(torch::cuda::is_available(), "--device ", name,
                 ": CUDA is not available (this LibTorch has no CUDA or no GPU is visible)");
    return torch::Device(name);
  }
  throw UsageError("--device " + name + ": expected cpu, cuda or cuda:N");
}

namespace {
int FindBlas(dl_phdr_info* info, size_t, void* data) {
  const std::string name = info->dlpi_name ? info->dlpi_name : "";
  if (name.find("libblas") != std::string::npos || name.find("openblas") != std::string::npos ||
      name.find("libmkl") != std::string::npos) {
    *static_cast<std::string*>(data) = name;
    return 1;
  }
  return 0;
}
}  // namespace

std::string BlasLibrary() {
  std::string path;
  dl_iterate_phdr(FindBlas, &path);
  if (path.empty()) return "built-in";
  std::error_code ec;
  const auto resolved = std::filesystem::canonical(path, ec);
  return ec ? path : resolved.string();
}

void WarnIfReferenceBlas() {
  static std::once_flag once;
  std::call_once(once, [] {
    const std::string blas = BlasLibrary();
    if (blas.find("/blas/") != std::string::npos && blas.find("openblas") == std::string::npos) {
      spdlog::warn("LibTorch runs on the reference BLAS ({}); install libopenblas0-pthread for "
                   "~8x faster matrix products (scripts/setup.sh does)", blas);
    }
  });
}

}  // namespace srpose
