#include "srpose/core/runtime.h"

#include <dlfcn.h>
#include <link.h>
#include <malloc.h>
#include <spdlog/spdlog.h>
#include <torch/cuda.h>
#include <torch/utils.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <mutex>
#include <thread>

#include "srpose/core/error.h"

namespace srpose {

void SetThreads(int threads) {
  const int n = threads > 0 ? threads : DefaultThreads(1);
  torch::set_num_threads(n);
  SetBlasThreads(n);
}

int Threads() { return torch::get_num_threads(); }

int DefaultThreads(int processes) {
  return std::max(1,
                  static_cast<int>(std::thread::hardware_concurrency()) / std::max(1, processes));
}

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
using GetThreadsFn = int (*)();
using SetThreadsFn = void (*)(int);
}  // namespace

int BlasThreads() {
  const auto get = reinterpret_cast<GetThreadsFn>(dlsym(RTLD_DEFAULT, "openblas_get_num_threads"));
  return get ? get() : 0;
}

int SetBlasThreads(int threads) {
  const auto set = reinterpret_cast<SetThreadsFn>(dlsym(RTLD_DEFAULT, "openblas_set_num_threads"));
  const int previous = BlasThreads();
  if (set && threads > 0 && threads != previous) set(threads);
  return previous;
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

// path resolved through links such as Debian's alternatives (as given where it cannot be).
std::string Canonical(const std::string& path) {
  std::error_code ec;
  const auto resolved = std::filesystem::canonical(path, ec);
  return ec ? path : resolved.string();
}

// The file of the loaded object that defines `symbol`, or "" when there is none.
std::string ObjectDefining(void* symbol) {
  Dl_info info{};
  if (!symbol || !dladdr(symbol, &info) || !info.dli_fname) return "";
  return Canonical(info.dli_fname);
}
}  // namespace

std::string BlasLibrary() {
  // The library whose sgemm_ a lookup from the global scope finds is the one LibTorch calls
  // (libtorch_cpu also loads libopenblas.so.0 directly, even when libblas.so.3 is the
  // reference BLAS, so "an OpenBLAS is loaded" proves nothing).
  if (std::string path = ObjectDefining(dlsym(RTLD_DEFAULT, "sgemm_")); !path.empty()) return path;
  std::string path;
  dl_iterate_phdr(FindBlas, &path);
  return path.empty() ? "built-in" : Canonical(path);
}

void WarnIfReferenceBlas() {
  static std::once_flag once;
  std::call_once(once, [] {
    const std::string blas = BlasLibrary();
    if (blas.find("/blas/") != std::string::npos && blas.find("openblas") == std::string::npos) {
      spdlog::warn(
          "LibTorch runs on the reference BLAS ({}); install libopenblas0-pthread for "
          "~8x faster matrix products (scripts/setup.sh does)",
          blas);
    }
  });
}

std::string MallocLibrary() {
  // tcmalloc says whether it owns a block malloc returned: exact, preloaded or linked. Else
  // the next object after this code's defining malloc (a non-PIE program such as Debian's
  // python3 answers a global lookup of malloc with its own PLT entry).
  using Ownership = int (*)(const void*);
  const auto owns =
      reinterpret_cast<Ownership>(dlsym(RTLD_DEFAULT, "MallocExtension_GetOwnership"));
  void* block = std::malloc(64);
  const bool tcmalloc = owns && owns(block) == 1;  // MallocExtension_kOwned
  std::free(block);
  const std::string path =
      ObjectDefining(tcmalloc ? reinterpret_cast<void*>(owns) : dlsym(RTLD_NEXT, "malloc"));
  return path.empty() ? "unknown" : path;
}

std::vector<std::pair<std::string, std::string>> LibraryEnvironment() {
  // Passive: OpenMP workers sleep between parallel regions; a short OpenBLAS timeout: its
  // workers stop spinning soon after a product.
  return {{"OMP_WAIT_POLICY", "PASSIVE"},
          {"OPENBLAS_THREAD_TIMEOUT", "4"},
          {"TCMALLOC_LARGE_ALLOC_REPORT_THRESHOLD", "1099511627776"}};
}

void TuneAllocator() {
  mallopt(M_MMAP_THRESHOLD, 32 << 20);
  mallopt(M_TRIM_THRESHOLD, 1 << 30);
}

}  // namespace srpose
