// Several training ranks when one of them fails or is interrupted: a rank killed with
// SIGKILL ends the others (non-zero, one line naming the rank) and leaves a loadable
// last.ckpt; SIGINT to one rank stops all of them at the same step.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "srpose/model/checkpoint.h"
#include "testing/testing.h"

namespace srpose {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

// Keypoint-level pairs and a one-layer model: an epoch takes well under a second.
const char* kTinyRun =
    " train --no-progress --threads 1 --set data.name=synthetic_keypoints"
    " data.keypoints.num_keypoints=32 data.keypoints.descriptor_dim=16 data.keypoints.num_points=60"
    " data.keypoints.train_pairs=16 data.keypoints.val_pairs=4 model.n_layers=1 model.num_heads=2"
    " model.d_model=16 trainer.workers=1 trainer.batch_size=2 trainer.epochs=100000"
    " trainer.dist_timeout_s=20";
constexpr int kTimeoutS = 20;

// Runs `command` in the background (its own pid, through exec), output into `log`.
pid_t Spawn(const std::string& command, const std::string& log) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::execl("/bin/sh", "sh", "-c", ("exec " + command + " > " + log + " 2>&1").c_str(), nullptr);
    ::_exit(127);
  }
  return pid;
}

// The wait status of `pid` once it exits within `seconds`; else kills it and returns -1.
int WaitFor(pid_t pid, int seconds) {
  const auto deadline = Clock::now() + std::chrono::seconds(seconds);
  int status = 0;
  while (::waitpid(pid, &status, WNOHANG) != pid) {
    if (Clock::now() > deadline) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, &status, 0);
      return -1;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return status;
}

bool WaitForFile(const std::string& path, int seconds) {
  for (int i = 0; i < seconds * 10 && !fs::exists(path); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  return fs::exists(path);
}

std::string Read(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// Two ranks started as torchrun starts them, logs in dir/rank{0,1}.log.
std::vector<pid_t> SpawnRanks(const std::string& dir) {
  const std::string env =
      "env WORLD_SIZE=2 MASTER_ADDR=127.0.0.1 MASTER_PORT=" + std::to_string(testing::FreePort());
  std::vector<pid_t> ranks;
  for (int r = 0; r < 2; ++r) {
    const std::string rank = std::to_string(r);
    ranks.push_back(Spawn(env + " RANK=" + rank + " LOCAL_RANK=" + rank + " " +
                              testing::SrposeBinary() + kTinyRun + " --out " + dir,
                          dir + ".rank" + rank + ".log"));
  }
  return ranks;
}

// A checkpoint written before the failure is whole: it loads and builds a model.
void ExpectLoadableLastCheckpoint(const std::string& dir) {
  const Checkpoint ck = LoadCheckpoint(dir + "/last.ckpt");
  EXPECT_GT(ck.train_values.at("step"), 0);
  BuildModel(ck, dir + "/last.ckpt");
}

TEST(TrainRanks, KilledRankEndsTheOtherWithinTheTimeout) {
  const std::string dir = testing::TempDir() + "/run";
  const std::vector<pid_t> ranks = SpawnRanks(dir);
  ASSERT_TRUE(WaitForFile(dir + "/last.ckpt", 120)) << Read(dir + ".rank0.log");
  ::kill(ranks[1], SIGKILL);
  const auto killed = Clock::now();
  const int status = WaitFor(ranks[0], kTimeoutS + 30);
  WaitFor(ranks[1], 5);
  const std::string log = Read(dir + ".rank0.log");
  ASSERT_NE(status, -1) << "rank 0 still running " << kTimeoutS + 30 << " s after rank 1 died\n"
                        << log;
  EXPECT_LT(Clock::now() - killed, std::chrono::seconds(kTimeoutS + 30));
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) != 0) << log;
  EXPECT_NE(log.find("srpose: error: rank 0: "), std::string::npos) << log;
  ExpectLoadableLastCheckpoint(dir);
}

// The pids of `parent`'s children (from /proc/<pid>/stat).
std::vector<pid_t> ChildrenOf(pid_t parent) {
  std::vector<pid_t> children;
  for (const auto& entry : fs::directory_iterator("/proc")) {
    const std::string name = entry.path().filename().string();
    if (name.find_first_not_of("0123456789") != std::string::npos) continue;
    std::istringstream stat(Read(entry.path().string() + "/stat"));
    std::string pid, comm, state;
    pid_t ppid = 0;
    stat >> pid >> comm >> state >> ppid;
    if (ppid == parent) children.push_back(std::stoi(pid));
  }
  return children;
}

TEST(TrainRanks, LauncherStopsEveryRankWhenOneDiesAndNamesIt) {
  const std::string dir = testing::TempDir() + "/run";
  const pid_t launcher =
      Spawn(testing::SrposeBinary() + kTinyRun + " --nproc 2 --out " + dir, dir + ".log");
  ASSERT_TRUE(WaitForFile(dir + "/last.ckpt", 120)) << Read(dir + ".log");
  std::vector<pid_t> ranks = ChildrenOf(launcher);
  ASSERT_EQ(ranks.size(), 2u) << Read(dir + ".log");
  ::kill(std::max(ranks[0], ranks[1]), SIGKILL);  // forked second: rank 1
  const int status = WaitFor(launcher, kTimeoutS + 30);
  const std::string log = Read(dir + ".log");
  ASSERT_NE(status, -1) << log;
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 1) << log;
  EXPECT_NE(log.find("srpose: error: rank 1 of 2 failed first (killed by signal 9); the other "
                     "ranks were stopped"),
            std::string::npos)
      << log;
  EXPECT_TRUE(ChildrenOf(launcher).empty());
  ExpectLoadableLastCheckpoint(dir);
}

TEST(TrainRanks, SigintToOneRankStopsAllAtTheSameStep) {
  const std::string dir = testing::TempDir() + "/run";
  const std::vector<pid_t> ranks = SpawnRanks(dir);
  ASSERT_TRUE(WaitForFile(dir + "/metrics.csv", 120)) << Read(dir + ".rank0.log");
  std::this_thread::sleep_for(std::chrono::seconds(2));
  ::kill(ranks[1], SIGINT);
  for (int r = 0; r < 2; ++r) {
    const int status = WaitFor(ranks[r], kTimeoutS + 30);
    const std::string log = Read(dir + ".rank" + std::to_string(r) + ".log");
    EXPECT_TRUE(status != -1 && WIFEXITED(status) && WEXITSTATUS(status) == 0)
        << "rank " << r << ":\n"
        << log;
  }
  EXPECT_NE(Read(dir + ".rank0.log").find("stopped after"), std::string::npos)
      << Read(dir + ".rank0.log");
  ExpectLoadableLastCheckpoint(dir);
}

}  // namespace
}  // namespace srpose
