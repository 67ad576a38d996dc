#include "srpose/core/worker_pool.h"

#if defined(__SSE__)
#include <xmmintrin.h>
#endif

#include <dlfcn.h>
#include <torch/torch.h>
#include <unistd.h>

#include <optional>

namespace srpose {
namespace {

using SetIntFn = void (*)(int);

// Subnormal floats as zero, in this thread (x86 MXCSR flush-to-zero and
// denormals-are-zero). Arithmetic on them goes through microcode assists: RootSIFT
// features made the fused regressor 1.6x slower at 2048 keypoints; as zeros they change
// no float32 sum they enter beyond its last bit.
void FlushSubnormals() {
#if defined(__SSE__)
  _mm_setcsr(_mm_getcsr() | 0x8040);
#endif
}

}  // namespace

WorkerPool::WorkerPool(int workers, bool serial_ops) : owner_(::getpid()) {
  for (int w = 0; w < workers; ++w)
    threads_.emplace_back([this, w, serial_ops] { Work(w, serial_ops); });
}

WorkerPool::~WorkerPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  wake_.notify_all();
  for (auto& t : threads_) t.join();
}

void WorkerPool::Run(int64_t tasks, const std::function<void(int64_t, int)>& fn) {
  if (tasks <= 0) return;
  std::unique_lock<std::mutex> run_lock(run_mutex_);  // one Run at a time
  std::unique_lock<std::mutex> lock(mutex_);
  fn_ = &fn;
  tasks_ = tasks;
  next_ = 0;
  busy_ = size();
  error_ = nullptr;
  ++generation_;
  wake_.notify_all();
  done_.wait(lock, [this] { return busy_ == 0; });
  fn_ = nullptr;
  if (error_) std::rethrow_exception(error_);
}

void WorkerPool::Work(int worker, bool serial_ops) {
  if (serial_ops) {
    // Ops inside a task stay on this thread: LibTorch (OpenMP) and oneDNN single-threaded.
    // ATen sets a thread's OpenMP count to the process's at its first parallel op in that
    // thread: that comes first, or it would undo the count of one.
    at::internal::lazy_init_num_threads();
    if (auto set = reinterpret_cast<SetIntFn>(dlsym(RTLD_DEFAULT, "omp_set_num_threads"))) set(1);
  }
  std::optional<torch::NoGradGuard> no_grad;
  // Below autograd too: a task's many views and in-place ops on its tiles (dozens per tile)
  // skip autograd's view and version bookkeeping, which nothing here is ever differentiated
  // through.
  std::optional<at::AutoDispatchBelowADInplaceOrView> below_autograd;
  if (serial_ops) {
    no_grad.emplace();
    below_autograd.emplace();
    FlushSubnormals();
  }
  uint64_t seen = 0;
  std::unique_lock<std::mutex> lock(mutex_);
  while (true) {
    wake_.wait(lock, [&] { return stop_ || generation_ != seen; });
    if (stop_) return;
    seen = generation_;
    const auto* fn = fn_;
    lock.unlock();
    std::exception_ptr error;
    for (int64_t task = next_++; task < tasks_; task = next_++) {
      try {
        (*fn)(task, worker);
      } catch (...) {
        if (!error) error = std::current_exception();
      }
    }
    lock.lock();
    if (error && !error_) error_ = error;
    if (--busy_ == 0) done_.notify_all();
  }
}

std::shared_ptr<WorkerPool> LazyWorkerPool::Get(int workers) {
  std::lock_guard<std::mutex> lock(mutex_);
  // Never destroyed in a forked child: its destructor would join threads that are not there.
  if (pool_ && pool_->owner() != ::getpid()) new std::shared_ptr<WorkerPool>(std::move(pool_));
  if (!pool_ || pool_->size() != workers) pool_ = std::make_shared<WorkerPool>(workers, true);
  return pool_;
}

void ParallelFor(WorkerPool* pool, size_t n, const std::function<void(size_t)>& fn) {
  if (!pool || pool->size() <= 1 || n <= 1) {
    for (size_t i = 0; i < n; ++i) fn(i);
    return;
  }
  pool->Run(static_cast<int64_t>(n), [&](int64_t i, int) { fn(static_cast<size_t>(i)); });
}

}  // namespace srpose
