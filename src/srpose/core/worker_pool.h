// The one worker pool of srpose: a fixed set of threads that wait passively (condition
// variable, no spinning) and run the tasks of one Run at a time, claiming them one by one
// while the caller waits. The fused CPU forward of the model and training's data loading
// both run on pools of this kind; each owner keeps its own.
#pragma once

#include <sys/types.h>

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <exception>
#include <functional>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

namespace srpose {

class WorkerPool {
 public:
  // serial_ops: each worker runs LibTorch (OpenMP) single-threaded, below autograd (no grad
  // mode, no view or version records) and with subnormal floats flushed to zero, for tasks
  // that are themselves the parallel split of one computation (the fused regressor, the
  // attention kernel, SuperPoint's bands).
  explicit WorkerPool(int workers, bool serial_ops = false);
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  int size() const { return static_cast<int>(threads_.size()); }
  // The process that started the threads (a forked child has the object, not the threads).
  pid_t owner() const { return owner_; }
  // fn(task, worker) for task in [0, tasks); rethrows the first exception of a task.
  void Run(int64_t tasks, const std::function<void(int64_t, int)>& fn);

 private:
  void Work(int worker, bool serial_ops);

  const pid_t owner_;
  std::vector<std::thread> threads_;
  std::mutex run_mutex_, mutex_;
  std::condition_variable wake_, done_;
  const std::function<void(int64_t, int)>* fn_ = nullptr;
  int64_t tasks_ = 0;
  std::atomic<int64_t> next_{0};
  int busy_ = 0;
  uint64_t generation_ = 0;
  bool stop_ = false;
  std::exception_ptr error_;
};

// A serial-ops pool (see above) made on first use and remade when the wanted size changes,
// for a module whose inference splits its work; thread-safe. Callers hold what Get returns
// while they use it: threads may want other sizes (each thread has its own OpenMP count),
// and a pool remade for one stays alive for the other. A forked child abandons its
// parent's pool (it has the object, not the threads).
class LazyWorkerPool {
 public:
  std::shared_ptr<WorkerPool> Get(int workers);

 private:
  std::mutex mutex_;
  std::shared_ptr<WorkerPool> pool_;
};

// fn(i) for i < n on the pool's workers, or on the calling thread when there is no pool or
// it has one worker; rethrows the first error.
void ParallelFor(WorkerPool* pool, size_t n, const std::function<void(size_t)>& fn);

}  // namespace srpose
