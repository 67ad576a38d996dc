// The one place where srpose differs between LibTorch versions: Debian's 1.13 (the default
// build) and PyPI's 2.x (scripts/setup.sh --cuda). Each switch says what changed and when.
#pragma once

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

}  // namespace srpose
