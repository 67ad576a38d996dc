#include "train/distributed.h"

#include <netinet/in.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>
#include <torch/torch.h>
#include <unistd.h>

#ifdef USE_C10D_NCCL
#include <torch/csrc/distributed/c10d/ProcessGroupNCCL.hpp>
#endif

#include "srpose/core/error.h"

namespace srpose {

void DistributedOptions::Check() const {
  SRPOSE_CHECK(world_size >= 1, "--world-size ", world_size, ": must be >= 1");
  SRPOSE_CHECK(rank >= 0 && rank < world_size, "--rank ", rank, ": must be in [0, ", world_size, ")");
  SRPOSE_CHECK(master_port > 0 && master_port < 65536, "--master-port ", master_port, ": not a port");
}

Distributed::Distributed(const DistributedOptions& options, const torch::Device& device)
    : options_(options) {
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
    group_ = c10::make_intrusive<c10d::ProcessGroupNCCL>(store, options_.rank, options_.world_size);
    backend_ = "nccl";
#else
    SRPOSE_FAIL("this LibTorch has no NCCL; use --device cpu for Gloo");
#endif
  } else {
    auto gloo = c10d::ProcessGroupGloo::Options::create();
    gloo->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname(
        options_.master_addr == "localhost" ? "127.0.0.1" : options_.master_addr));
    gloo->timeout = std::chrono::seconds(options_.timeout_s);
    group_ = c10::make_intrusive<c10d::ProcessGroupGloo>(store, options_.rank, options_.world_size, gloo);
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
  group_->allreduce(flat)->wait();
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
    group_->broadcast(one)->wait();
  }
}

void Distributed::Barrier() {
  if (group_) group_->barrier()->wait();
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
}  // namespace

int LaunchLocalProcesses(int nproc, int argc, char** argv) {
  SRPOSE_CHECK(nproc >= 1 && nproc <= 64, "--nproc ", nproc, ": must be in [1, 64]");
  const std::string port = std::to_string(FreePort());
  std::vector<pid_t> children;
  for (int rank = 0; rank < nproc; ++rank) {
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
    for (const std::string& a : {std::string("--rank"), std::to_string(rank), std::string("--world-size"),
                                 std::to_string(nproc), std::string("--master-addr"), std::string("127.0.0.1"),
                                 std::string("--master-port"), port}) {
      args.push_back(a);
    }
    const pid_t pid = ::fork();
    SRPOSE_CHECK(pid >= 0, "--nproc: fork failed");
    if (pid == 0) {
      std::vector<char*> cargs;
      for (auto& a : args) cargs.push_back(a.data());
      cargs.push_back(nullptr);
      ::execv("/proc/self/exe", cargs.data());
      std::perror("srpose: exec failed");
      ::_exit(127);
    }
    children.push_back(pid);
  }
  int failures = 0;
  for (pid_t pid : children) {
    int status = 0;
    ::waitpid(pid, &status, 0);
    if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) ++failures;
  }
  if (failures) spdlog::error("{} of {} training processes failed", failures, nproc);
  return failures ? 1 : 0;
}

}  // namespace srpose
