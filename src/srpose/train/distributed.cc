#include "srpose/train/distributed.h"

#include <netinet/in.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <torch/torch.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <csignal>
#include <cstdlib>
#include <thread>
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>

#ifdef USE_C10D_NCCL
#include <c10/cuda/CUDAFunctions.h>

#include <torch/csrc/distributed/c10d/ProcessGroupNCCL.hpp>
#endif

#include "srpose/core/error.h"

namespace srpose {

void DistributedOptions::Check() const {
  SRPOSE_CHECK(world_size >= 1, "--world-size ", world_size, ": must be >= 1");
  SRPOSE_CHECK(rank >= 0 && rank < world_size, "--rank ", rank, ": must be in [0, ", world_size,
               ")");
  SRPOSE_CHECK(local_rank >= -1 && local_rank < world_size, "--local-rank ", local_rank,
               ": must be in [0, ", world_size, ")");
  SRPOSE_CHECK(master_port > 0 && master_port < 65536, "--master-port ", master_port,
               ": not a port");
  SRPOSE_CHECK(timeout_s >= 1, "trainer.dist_timeout_s ", timeout_s, ": must be >= 1");
}

namespace {
// The integer value of environment variable `name`, or `fallback` when it is unset.
int EnvInt(const char* name, int fallback) {
  const char* value = std::getenv(name);
  if (!value) return fallback;
  const std::string v = value;
  try {
    size_t used = 0;
    const int n = std::stoi(v, &used);
    if (used == v.size()) return n;
  } catch (const std::exception&) {
  }
  SRPOSE_FAIL("environment ", name, "=", v, ": expected an integer");
}
}  // namespace

DistributedOptions DistributedFromEnvironment() {
  DistributedOptions d;
  if (!std::getenv("WORLD_SIZE")) return d;
  SRPOSE_CHECK(std::getenv("RANK"), "environment WORLD_SIZE is set (torchrun) but RANK is not");
  d.world_size = EnvInt("WORLD_SIZE", 1);
  d.rank = EnvInt("RANK", 0);
  d.local_rank = EnvInt("LOCAL_RANK", -1);
  if (const char* addr = std::getenv("MASTER_ADDR")) d.master_addr = addr;
  d.master_port = EnvInt("MASTER_PORT", d.master_port);
  d.Check();
  return d;
}

std::string RankDevice(const std::string& device, const DistributedOptions& options) {
  if (options.world_size == 1 || device.rfind("cuda", 0) != 0) return device;
  SRPOSE_CHECK(device == "cuda", "trainer.device ", device,
               ": with several processes each rank takes cuda:LOCAL_RANK; set trainer.device=cuda");
  return "cuda:" + std::to_string(options.local_rank >= 0 ? options.local_rank : options.rank);
}

Distributed::Distributed(const DistributedOptions& options, const torch::Device& device)
    : options_(options), device_(device) {
  options_.Check();
  if (options_.world_size == 1) return;
  c10d::TCPStoreOptions store_options;
  store_options.port = static_cast<uint16_t>(options_.master_port);
  store_options.isServer = options_.rank == 0;
  store_options.numWorkers = options_.world_size;
  store_options.timeout = std::chrono::seconds(options_.timeout_s);
  c10::intrusive_ptr<c10d::Store> store;
  try {
    store = c10::make_intrusive<c10d::TCPStore>(options_.master_addr, store_options);
  } catch (const std::exception& e) {
    SRPOSE_FAIL("distributed rendezvous at ", options_.master_addr, ":", options_.master_port,
                " failed (rank ", options_.rank, "): ", e.what());
  }
  if (device.is_cuda()) {
#ifdef USE_C10D_NCCL
    // NCCL works on the current device: this rank's own GPU.
    c10::cuda::set_device(device.index());
    auto nccl = c10d::ProcessGroupNCCL::Options::create();
    // The watchdog's timeout is a backstop behind Wait's own (which then names the rank).
    nccl->timeout = std::chrono::seconds(options_.timeout_s + 20);
    group_ = c10::make_intrusive<c10d::ProcessGroupNCCL>(store, options_.rank, options_.world_size,
                                                         nccl);
    backend_ = "nccl";
#else
    SRPOSE_FAIL("this LibTorch has no NCCL; use --device cpu for Gloo");
#endif
  } else {
    auto gloo = c10d::ProcessGroupGloo::Options::create();
    gloo->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname(
        options_.master_addr == "localhost" ? "127.0.0.1" : options_.master_addr));
    gloo->timeout = std::chrono::seconds(options_.timeout_s);
    group_ = c10::make_intrusive<c10d::ProcessGroupGloo>(store, options_.rank, options_.world_size,
                                                         gloo);
    backend_ = "gloo";
  }
  spdlog::info("rank {}/{} joined {} at {}:{}", options_.rank, options_.world_size, backend_,
               options_.master_addr, options_.master_port);
}

Distributed::~Distributed() = default;

void Distributed::AllReduceMean(const std::vector<torch::Tensor>& tensors) {
  if (!group_ || tensors.empty()) return;
  std::vector<torch::Tensor> flat{torch::cat([&] {
    std::vector<torch::Tensor> parts;
    for (const auto& t : tensors) parts.push_back(t.reshape(-1));
    return parts;
  }())};
  Wait(group_->allreduce(flat), "all-reduce");
  flat[0].div_(options_.world_size);
  int64_t offset = 0;
  for (const auto& t : tensors) {
    t.copy_(flat[0].narrow(0, offset, t.numel()).view_as(t));
    offset += t.numel();
  }
}

void Distributed::Broadcast(const std::vector<torch::Tensor>& tensors) {
  if (!group_) return;
  for (const auto& t : tensors) {
    std::vector<torch::Tensor> one{t};
    Wait(group_->broadcast(one), "broadcast");
  }
}

void Distributed::Barrier() {
  if (group_) Wait(group_->barrier(), "barrier");
}

bool Distributed::AnyRank(bool value) {
  if (!group_) return value;
  std::vector<torch::Tensor> flag{torch::full({1}, value ? 1 : 0, torch::kInt32).to(device_)};
  Wait(group_->allreduce(flag), "all-reduce of the stop flag");
  return flag[0].item<int>() > 0;
}

// NCCL's wait() only orders the current CUDA stream after the collective: a dead peer then
// hangs the next host read (an .item()) until NCCL's watchdog kills the process, after its
// own timeout and without a line. So the work is polled (NCCL: isCompleted queries its CUDA
// event, and an error NCCL found is its exception; Gloo: its worker thread's flag) up to
// trainer.dist_timeout_s; past it, or on an error, the group is aborted (NCCL: its
// communicators, so the hung kernels end) and the rank fails with its line. NCCL's watchdog
// is given more time than that (the constructor), so this comes first; Gloo's own timeout
// is the same, and its error the same line.
void Distributed::Wait(const c10::intrusive_ptr<c10d::Work>& work, const char* what) {
  try {
    const auto deadline =
        std::chrono::steady_clock::now() + std::chrono::seconds(options_.timeout_s);
    auto pause = std::chrono::microseconds(20);
    while (!work->isCompleted()) {
      if (std::chrono::steady_clock::now() > deadline) {
        AbortGroup();
        throw std::runtime_error("no answer: the process group was aborted");
      }
      std::this_thread::sleep_for(pause);
      pause = std::min(pause * 2, std::chrono::microseconds(2000));
    }
    if (const auto error = work->exception()) {
      AbortGroup();
      std::rethrow_exception(error);
    }
    work->wait();  // done: only orders this rank's stream after it
  } catch (const std::exception& e) {
    const std::string message = e.what();
    SRPOSE_FAIL("rank ", options_.rank, ": ", what, " failed: another rank stopped or did not ",
                "answer within trainer.dist_timeout_s ", options_.timeout_s, " s (",
                message.substr(0, message.find('\n')), ")");
  }
}

void Distributed::AbortGroup() {
#if SRPOSE_TORCH_AT_LEAST(2, 6)
  if (group_) group_->abort();
#endif
}

namespace {
int FreePort() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  socklen_t len = sizeof(addr);
  SRPOSE_CHECK(fd >= 0 && ::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) == 0 &&
                   ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len) == 0,
               "--nproc: cannot find a free local port");
  const int port = ntohs(addr.sin_port);
  ::close(fd);
  return port;
}
// This process's environment with torchrun's variables for `rank` of `nproc` local ones.
std::vector<std::string> RankEnvironment(int rank, int nproc, const std::string& port) {
  const std::vector<std::string> set = {"RANK=" + std::to_string(rank),
                                        "LOCAL_RANK=" + std::to_string(rank),
                                        "WORLD_SIZE=" + std::to_string(nproc),
                                        "LOCAL_WORLD_SIZE=" + std::to_string(nproc),
                                        "MASTER_ADDR=127.0.0.1",
                                        "MASTER_PORT=" + port};
  std::vector<std::string> env = set;
  for (char** e = environ; *e; ++e) {
    const std::string entry = *e;
    const std::string name = entry.substr(0, entry.find('=') + 1);
    const bool replaced = std::any_of(set.begin(), set.end(),
                                      [&](const std::string& s) { return s.rfind(name, 0) == 0; });
    if (!replaced) env.push_back(entry);
  }
  return env;
}
std::string DescribeExit(int status) {
  if (WIFSIGNALED(status)) return "killed by signal " + std::to_string(WTERMSIG(status));
  return "exit status " + std::to_string(WEXITSTATUS(status));
}

// Waits for every rank; the first that fails stops the others (SIGTERM, then SIGKILL after
// kStopGraceS), so none is left waiting on a dead peer, and is named in the error. Of ranks
// seen ending together, one killed by a signal is the cause: the others fail on it.
int WaitForRanks(const std::vector<pid_t>& ranks) {
  constexpr int kStopGraceS = 10;
  std::vector<int> status(ranks.size(), -1);  // -1: running
  int failed = -1;
  auto deadline = std::chrono::steady_clock::time_point::max();
  while (std::count(status.begin(), status.end(), -1) > 0) {
    for (size_t r = 0; r < ranks.size(); ++r) {
      int s = 0;
      if (status[r] != -1 || ::waitpid(ranks[r], &s, WNOHANG) != ranks[r]) continue;
      status[r] = s;
      if (WIFEXITED(s) && WEXITSTATUS(s) == 0) continue;
      const bool first_pass = deadline == std::chrono::steady_clock::time_point::max();
      if (failed < 0 || (first_pass && !WIFSIGNALED(status[failed]) && WIFSIGNALED(s)))
        failed = static_cast<int>(r);
    }
    if (failed >= 0 && deadline == std::chrono::steady_clock::time_point::max()) {
      for (size_t r = 0; r < ranks.size(); ++r)
        if (status[r] == -1) ::kill(ranks[r], SIGTERM);
      deadline = std::chrono::steady_clock::now() + std::chrono::seconds(kStopGraceS);
    }
    if (std::chrono::steady_clock::now() > deadline) {
      for (size_t r = 0; r < ranks.size(); ++r)
        if (status[r] == -1) ::kill(ranks[r], SIGKILL);
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  SRPOSE_CHECK(failed < 0, "rank ", failed, " of ", ranks.size(), " failed first (",
               DescribeExit(status[failed]), "); the other ranks were stopped");
  return 0;
}
}  // namespace

int LaunchLocalProcesses(int nproc, int argc, char** argv) {
  SRPOSE_CHECK(nproc >= 1 && nproc <= 64, "--nproc ", nproc, ": must be in [1, 64]");
  const std::string port = std::to_string(FreePort());
  std::vector<std::string> args;
  for (int i = 0; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--nproc") {
      ++i;  // drop "--nproc N"
      continue;
    }
    if (a.rfind("--nproc=", 0) == 0) continue;
    args.push_back(a);
  }
  std::vector<char*> cargs;
  for (auto& a : args) cargs.push_back(a.data());
  cargs.push_back(nullptr);
  std::vector<pid_t> children;
  for (int rank = 0; rank < nproc; ++rank) {
    // Built before fork: the child only execs.
    std::vector<std::string> env = RankEnvironment(rank, nproc, port);
    std::vector<char*> cenv;
    for (auto& e : env) cenv.push_back(e.data());
    cenv.push_back(nullptr);
    const pid_t pid = ::fork();
    SRPOSE_CHECK(pid >= 0, "--nproc: fork failed");
    if (pid == 0) {
      ::execve("/proc/self/exe", cargs.data(), cenv.data());
      std::perror("srpose: exec failed");
      ::_exit(127);
    }
    children.push_back(pid);
  }
  return WaitForRanks(children);
}

}  // namespace srpose
