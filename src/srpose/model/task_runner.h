// The model's CPU passes split into tasks over serial workers (core/worker_pool.h): the
// training kernel (fused_attention.h) and the feed-forward network's row passes
// (feed_forward.h).
#pragma once

#include <ATen/core/ivalue.h>

#include <algorithm>
#include <cstdint>
#include <functional>
#include <memory>
#include <utility>

#include "srpose/core/runtime.h"
#include "srpose/core/worker_pool.h"

namespace srpose {

// Runs fn(task, worker) on a pool of serial workers (the tasks are the parallel split: their
// oneDNN products and ATen ops run single-threaded), or on this thread when there is one core.
// OpenBLAS's process-wide count stays as it is (core/runtime.h says why): only float64
// products or a LibTorch without dnnl_sgemm reach OpenBLAS from the workers.
class TaskRunner {
 public:
  // `workers`: a pool of Threads() serial workers, or null (then one is made when needed).
  explicit TaskRunner(std::shared_ptr<WorkerPool> workers) : workers_(std::max(1, Threads())) {
    if (workers_ == 1) return;
    pool_ = workers && workers->size() == workers_ ? std::move(workers)
                                                   : std::make_shared<WorkerPool>(workers_, true);
  }
  int workers() const { return workers_; }
  const std::shared_ptr<WorkerPool>& pool() const { return pool_; }
  void Run(int64_t tasks, const std::function<void(int64_t, int)>& fn) {
    if (pool_) {
      pool_->Run(tasks, fn);
      return;
    }
    for (int64_t i = 0; i < tasks; ++i) fn(i, 0);
  }

 private:
  int workers_;
  std::shared_ptr<WorkerPool> pool_;
};

// A forward's pool, kept for its backward (autograd's saved data holds only IValues).
struct PoolCapsule : torch::CustomClassHolder {
  explicit PoolCapsule(std::shared_ptr<WorkerPool> p) : pool(std::move(p)) {}
  std::shared_ptr<WorkerPool> pool;
};

inline c10::IValue SavePool(const std::shared_ptr<WorkerPool>& pool) {
  return c10::IValue::make_capsule(c10::make_intrusive<PoolCapsule>(pool));
}
inline std::shared_ptr<WorkerPool> SavedPool(const c10::IValue& saved) {
  const auto capsule = saved.toCapsule();
  return static_cast<PoolCapsule*>(capsule.get())->pool;
}

}  // namespace srpose
