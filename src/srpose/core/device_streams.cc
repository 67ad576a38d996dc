#include "srpose/core/device_streams.h"

#ifdef SRPOSE_WITH_CUDA
#include <c10/cuda/CUDAEvent.h>
#include <c10/cuda/CUDAFunctions.h>
#include <c10/cuda/CUDAGuard.h>
#include <c10/cuda/CUDAStream.h>
#endif

namespace srpose {

torch::Tensor CopyToDevice(const torch::Tensor& host, const torch::Device& device) {
  if (!host.defined() || host.device() == device) return host;
  if (!device.is_cuda() || !host.device().is_cpu()) return host.to(device);
  return host.pin_memory().to(device, /*non_blocking=*/true);
}

#ifdef SRPOSE_WITH_CUDA
namespace {

int IndexOf(const torch::Device& device) {
  return device.has_index() ? device.index() : c10::cuda::current_device();
}

}  // namespace

void UsedOnCurrentStream(const std::vector<torch::Tensor>& tensors) {
  for (const auto& t : tensors) {
    if (t.defined() && t.is_cuda())
      t.record_stream(c10::cuda::getCurrentCUDAStream(t.device().index()));
  }
}

void SynchronizeCurrentStream(const torch::Device& device) {
  if (device.is_cuda())
    c10::cuda::getCurrentCUDAStream(static_cast<c10::DeviceIndex>(IndexOf(device))).synchronize();
}

void StreamFence::WaitOnCurrentStream(const std::vector<torch::Tensor>& tensors) const {
  if (!event_) return;
  const auto current = c10::cuda::getCurrentCUDAStream(static_cast<c10::DeviceIndex>(device_));
  static_cast<c10::cuda::CUDAEvent*>(event_.get())->block(current);
  UsedOnCurrentStream(tensors);
}

SideStream::SideStream(const torch::Device& device) {
  if (!device.is_cuda()) return;
  device_ = IndexOf(device);
  auto stream = c10::cuda::getStreamFromPool(false, static_cast<c10::DeviceIndex>(device_));
  guard_ = std::make_shared<c10::cuda::CUDAStreamGuard>(stream);
}

SideStream::~SideStream() = default;

StreamFence SideStream::Fence() const {
  StreamFence fence;
  if (!guard_) return fence;
  auto event = std::make_shared<c10::cuda::CUDAEvent>();
  event->record(c10::cuda::getCurrentCUDAStream(static_cast<c10::DeviceIndex>(device_)));
  fence.event_ = event;
  fence.device_ = device_;
  return fence;
}
#else
void UsedOnCurrentStream(const std::vector<torch::Tensor>&) {}
void SynchronizeCurrentStream(const torch::Device&) {}
void StreamFence::WaitOnCurrentStream(const std::vector<torch::Tensor>&) const {}
SideStream::SideStream(const torch::Device&) {}
SideStream::~SideStream() = default;
StreamFence SideStream::Fence() const { return {}; }
#endif

}  // namespace srpose
