// The one place where srpose differs between LibTorch versions: Debian's 1.13 (the default
// build) and PyPI's 2.x (scripts/setup.sh --cuda). Each switch says what changed and when.
#pragma once

#include <ATen/autocast_mode.h>
#include <torch/types.h>
#include <torch/version.h>

#include <string>

#define SRPOSE_TORCH_AT_LEAST(major, minor) \
  (TORCH_VERSION_MAJOR > (major) ||         \
   (TORCH_VERSION_MAJOR == (major) && TORCH_VERSION_MINOR >= (minor)))

namespace c10d {
class ProcessGroup;
class Backend;
class Work;
}  // namespace c10d

namespace srpose {

// ProcessGroupGloo / ProcessGroupNCCL derive from c10d::Backend since 2.0 (ProcessGroup
// became a dispatcher over backends); before, from c10d::ProcessGroup. Both bases carry the
// collectives srpose calls (allreduce, broadcast, barrier).
#if SRPOSE_TORCH_AT_LEAST(2, 0)
using C10dBackend = c10d::Backend;
#else
using C10dBackend = c10d::ProcessGroup;
#endif

// Optimizer::state() is keyed by the parameter's TensorImpl: by its address printed as a
// string up to 2.1 (c10::guts::to_string, which 2.2 removed), by the address itself since.
#if SRPOSE_TORCH_AT_LEAST(2, 2)
inline void* OptimizerStateKey(const torch::Tensor& param) { return param.unsafeGetTensorImpl(); }
#else
inline std::string OptimizerStateKey(const torch::Tensor& param) {
  return c10::guts::to_string(param.unsafeGetTensorImpl());
}
#endif

// Autocast is switched per device type through one family of calls since 2.4 (which
// deprecates the per-device is_cpu_enabled / set_autocast_cpu_dtype ones); 1.13 has only
// those, with CUDA's unnamed (is_enabled, set_autocast_gpu_dtype).
#if SRPOSE_TORCH_AT_LEAST(2, 4)
inline bool AutocastEnabled(at::DeviceType type) { return at::autocast::is_autocast_enabled(type); }
inline void SetAutocastEnabled(at::DeviceType type, bool on) {
  at::autocast::set_autocast_enabled(type, on);
}
inline at::ScalarType AutocastDtype(at::DeviceType type) {
  return at::autocast::get_autocast_dtype(type);
}
inline void SetAutocastDtype(at::DeviceType type, at::ScalarType dtype) {
  at::autocast::set_autocast_dtype(type, dtype);
}
#else
inline bool AutocastEnabled(at::DeviceType type) {
  return type == at::kCUDA ? at::autocast::is_enabled() : at::autocast::is_cpu_enabled();
}
inline void SetAutocastEnabled(at::DeviceType type, bool on) {
  type == at::kCUDA ? at::autocast::set_enabled(on) : at::autocast::set_cpu_enabled(on);
}
inline at::ScalarType AutocastDtype(at::DeviceType type) {
  return type == at::kCUDA ? at::autocast::get_autocast_gpu_dtype()
                           : at::autocast::get_autocast_cpu_dtype();
}
inline void SetAutocastDtype(at::DeviceType type, at::ScalarType dtype) {
  type == at::kCUDA ? at::autocast::set_autocast_gpu_dtype(dtype)
                    : at::autocast::set_autocast_cpu_dtype(dtype);
}
#endif

// at::scaled_dot_product_attention (fused attention kernels: flash / memory-efficient on
// CUDA, a blocked one on the CPU) takes an explicit `scale` since 2.1; 1.13 has no public one.
#define SRPOSE_HAS_SDPA SRPOSE_TORCH_AT_LEAST(2, 1)

}  // namespace srpose
