// What this srpose was built against and runs on: `srpose --version` and `bench --json`.
#pragma once

#include <string>
#include <vector>

namespace srpose {

struct BuildInfo {
  std::string srpose_version;    // the CMake project's version
  std::string libtorch_version;  // TORCH_VERSION of the LibTorch headers srpose compiled with
  bool cuda_compiled = false;    // the loaded LibTorch was built with CUDA (its USE_CUDA)
  std::string cuda_version;      // its CUDA_VERSION; empty without CUDA
  std::string blas;              // its BLAS_INFO (e.g. mkl, generic: Debian's libblas.so.3)
};

BuildInfo ReadBuildInfo();

// One "cuda:I NAME, X GiB, sm_XY" per GPU this process sees; empty without CUDA or a GPU.
std::vector<std::string> VisibleGpus();

// One value of the "Build settings" line of at::show_config() ("" when absent), e.g.
// BuildSetting("USE_CUDA") is "ON" or "OFF".
std::string BuildSetting(const std::string& key);

// The lines `srpose --version` prints.
// blas_library and malloc_library: runtime.h's BlasLibrary() and MallocLibrary().
std::string FormatBuildInfo(const BuildInfo& info, const std::vector<std::string>& gpus,
                            const std::string& blas_library, const std::string& malloc_library);

}  // namespace srpose
