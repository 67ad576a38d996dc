// CUDA streams for work that should overlap the main thread's (issue 30): a prefetching
// thread's host-to-device copies and the estimator's lookahead detection run on a stream of
// their own, and hand their tensors over with an event, so neither queues behind (or waits
// for) the other's kernels. Without CUDA compiled in, and for CPU devices, every call is a
// plain copy or nothing.
#pragma once

#include <torch/types.h>

#include <memory>
#include <vector>

namespace srpose {

// What a consumer waits on: the copies (or kernels) queued on a side stream up to the
// moment the fence was made. Empty on the CPU.
class StreamFence {
 public:
  StreamFence() = default;
  // Makes the calling thread's current stream of the fence's device wait for the fenced
  // work (no host wait), and tells the caching allocator that `tensors`, made on the side
  // stream, are now used on that stream too.
  void WaitOnCurrentStream(const std::vector<torch::Tensor>& tensors) const;

 private:
  friend class SideStream;
  std::shared_ptr<void> event_;
  int device_ = -1;
};

// For its lifetime, the calling thread's current CUDA stream on `device` is one of the
// pool's rather than the default stream (CPU devices: nothing changes).
class SideStream {
 public:
  explicit SideStream(const torch::Device& device);
  ~SideStream();
  SideStream(const SideStream&) = delete;
  SideStream& operator=(const SideStream&) = delete;
  // A fence after everything queued on the side stream so far.
  StreamFence Fence() const;

 private:
  std::shared_ptr<void> guard_;
  int device_ = -1;
};

// Waits (on the host) for the work queued on the calling thread's current stream of
// `device` only, not for the whole device's (CPU: nothing).
void SynchronizeCurrentStream(const torch::Device& device);

// Tells the caching allocator that `tensors` (made on another stream, whose work is done or
// fenced) are used on the calling thread's current stream too, so their memory is not
// handed back to the other stream while this one's kernels still read it (CPU: nothing).
void UsedOnCurrentStream(const std::vector<torch::Tensor>& tensors);

// `host` on `device` (CUDA: through pinned memory, asynchronous on the calling thread's
// current stream); as it is when it is there already.
torch::Tensor CopyToDevice(const torch::Tensor& host, const torch::Device& device);

}  // namespace srpose
