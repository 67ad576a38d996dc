#include "srpose/core/cuda_memory.h"

#ifdef SRPOSE_WITH_CUDA
#include <c10/cuda/CUDACachingAllocator.h>
#endif

namespace srpose {

#ifdef SRPOSE_WITH_CUDA
namespace allocator = c10::cuda::CUDACachingAllocator;

void ResetCudaPeak(const torch::Device& device) {
  if (device.is_cuda()) allocator::resetPeakStats(device.has_index() ? device.index() : 0);
}

double CudaPeakMb(const torch::Device& device) {
  if (!device.is_cuda()) return 0;
  const auto stats = allocator::getDeviceStats(device.has_index() ? device.index() : 0);
  return static_cast<double>(stats.allocated_bytes[0].peak) / (1024.0 * 1024.0);  // 0: all pools
}
#else
void ResetCudaPeak(const torch::Device&) {}
double CudaPeakMb(const torch::Device&) { return 0; }
#endif

}  // namespace srpose
