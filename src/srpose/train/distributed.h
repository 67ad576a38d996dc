// Data-parallel training through LibTorch's c10d: a TCPStore rendezvous at
// master_addr:master_port (rank 0 hosts it), then Gloo on CPU or NCCL on CUDA. Gradients
// are averaged with one all-reduce of the flattened gradients per step.
#pragma once

#include <torch/types.h>

#include <memory>
#include <string>
#include <vector>

#include "srpose/core/torch_compat.h"

namespace srpose {

struct DistributedOptions {
  int world_size = 1;
  int rank = 0;
  int local_rank = -1;  // this process's GPU on its machine (cuda:local_rank); -1: the rank
  std::string master_addr = "127.0.0.1";
  int master_port = 29500;
  int timeout_s = 600;  // the rendezvous and every collective (the job: trainer.dist_timeout_s)
  void Check() const;
};

// torchrun's environment (RANK, WORLD_SIZE, LOCAL_RANK, MASTER_ADDR, MASTER_PORT; srpose's
// --nproc launcher sets the same); without WORLD_SIZE, one process. A malformed value
// throws with the variable named.
DistributedOptions DistributedFromEnvironment();

// The device of this rank: with several processes "cuda" means cuda:local_rank, one GPU per
// local rank; a fixed "cuda:N" is refused there, "cpu" stays.
std::string RankDevice(const std::string& device, const DistributedOptions& options);

class Distributed {
 public:
  // world_size 1 creates no process group (every call is then a no-op).
  Distributed(const DistributedOptions& options, const torch::Device& device);
  ~Distributed();
  int rank() const { return options_.rank; }
  int world_size() const { return options_.world_size; }
  bool is_main() const { return options_.rank == 0; }
  // Averages the tensors (in place) across ranks.
  void AllReduceMean(const std::vector<torch::Tensor>& tensors);
  // Copies rank 0's tensors to every rank (in place).
  void Broadcast(const std::vector<torch::Tensor>& tensors);
  void Barrier();
  // True on every rank when `value` is true on any: ranks act on a local event (SIGINT on
  // one of them) at the same step, so none waits in a collective the others skipped.
  bool AnyRank(bool value);
  std::string backend() const { return backend_; }

 private:
  // Waits for a collective; a failure (a dead peer, the timeout) throws naming this rank.
  void Wait(const c10::intrusive_ptr<c10d::Work>& work, const char* what);
  // Aborts the group's communicators (NCCL: the kernels waiting on a dead peer end).
  void AbortGroup();

  DistributedOptions options_;
  torch::Device device_;
  std::string backend_ = "none";
  c10::intrusive_ptr<C10dBackend> group_;
};

// Runs `argv` again (without --nproc) as `nproc` local processes with torchrun's
// environment (a free port is picked) and waits for all; returns 0 when all succeeded,
// else stops the others once the first fails and throws naming it.
int LaunchLocalProcesses(int nproc, int argc, char** argv);

}  // namespace srpose
