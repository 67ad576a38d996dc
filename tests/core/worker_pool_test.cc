// The worker pool: every task once, errors rethrown, serial workers, and the lazily made
// pool that a caller keeps while another thread asks for another size.
#include "srpose/core/worker_pool.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <algorithm>
#include <atomic>
#include <stdexcept>
#include <vector>

namespace srpose {
namespace {

TEST(WorkerPool, RunsEveryTaskOnceAndRethrowsTheFirstError) {
  WorkerPool pool(2);
  std::vector<std::atomic<int>> runs(100);
  pool.Run(100, [&](int64_t task, int worker) {
    EXPECT_GE(worker, 0);
    EXPECT_LT(worker, 2);
    ++runs[task];
  });
  for (const auto& r : runs) EXPECT_EQ(r.load(), 1);
  EXPECT_THROW(pool.Run(10,
                        [](int64_t task, int) {
                          if (task == 3) throw std::runtime_error("task 3");
                        }),
               std::runtime_error);
  int inline_runs = 0;
  ParallelFor(nullptr, 5, [&](size_t) { ++inline_runs; });  // no pool: the calling thread
  EXPECT_EQ(inline_runs, 5);
}

// One thread per worker also after ATen's first parallel op in that thread, which sets the
// thread's OpenMP count to the process's (here 2) unless the pool came first. Below autograd
// entirely: a view made in a task carries no autograd view record (a plain pool's does).
TEST(WorkerPool, SerialWorkersRunWithoutAutogradOnOneThread) {
  const int process_threads = at::get_num_threads();
  at::set_num_threads(2);
  WorkerPool pool(2, true), plain(2);
  std::atomic<int> grad{0}, threads{0}, views{0}, plain_views{0};
  const auto large = torch::ones({1 << 20});
  const auto weights = torch::ones({4, 8}).requires_grad_();
  plain.Run(4, [&](int64_t task, int) { plain_views += weights[task].is_view() ? 1 : 0; });
  EXPECT_EQ(plain_views.load(), 4);
  pool.Run(4, [&](int64_t task, int) {
    grad += torch::GradMode::is_enabled() ? 1 : 0;
    views += weights[task].is_view() ? 1 : 0;
    threads = std::max(threads.load(), at::get_num_threads());
    EXPECT_EQ(large.sum().item<float>(), 1 << 20);  // above ATen's parallel grain
    threads = std::max(threads.load(), at::get_num_threads());
  });
  at::set_num_threads(process_threads);
  EXPECT_EQ(grad.load(), 0);
  EXPECT_EQ(views.load(), 0);
  EXPECT_EQ(threads.load(), 1);
}

TEST(LazyWorkerPool, KeepsItsPoolForTheSameSizeAndAHeldOneAliveForAnother) {
  LazyWorkerPool lazy;
  const auto two = lazy.Get(2);
  EXPECT_EQ(two->size(), 2);
  EXPECT_EQ(lazy.Get(2), two);
  const auto one = lazy.Get(1);  // another thread's count: a new pool
  EXPECT_EQ(one->size(), 1);
  std::atomic<int> done{0};
  two->Run(8, [&](int64_t, int) { ++done; });  // the held one still works
  EXPECT_EQ(done.load(), 8);
  EXPECT_EQ(lazy.Get(1), one);
}

}  // namespace
}  // namespace srpose
