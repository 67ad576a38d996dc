// The CUDA caching allocator's peak of allocated bytes on a device: what a GPU bench row
// uses (the process's resident size says nothing about GPU memory). Without CUDA compiled
// in, and for CPU devices, both do nothing / report 0.
#pragma once

#include <torch/types.h>

namespace srpose {

void ResetCudaPeak(const torch::Device& device);
double CudaPeakMb(const torch::Device& device);

}  // namespace srpose
