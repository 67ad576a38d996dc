// Faults during training: SIGKILL in the middle of checkpoint writes (many seeded random
// moments) never leaves an unloadable checkpoint, --resume after a kill -9 continues from
// the last checkpoint, and a full disk stops the run with one line and keeps what was saved.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <thread>

#include "srpose/model/checkpoint.h"
#include "testing/testing.h"

namespace srpose {
namespace {

namespace fs = std::filesystem;

// A checkpoint of a few MB, so that a write takes long enough to be hit mid-way.
Checkpoint BigCheckpoint() {
  Checkpoint ck;
  ck.model.n_layers = 2;
  ck.model.num_heads = 4;
  ck.model.d_model = 128;
  ck.model.descriptor_dim = 128;
  ck.features = "sift";
  torch::manual_seed(0);
  SRPose model(ck.model, 128);
  ck.model_state = StateDict(*model);
  ck.train_values["step"] = 0;
  return ck;
}

bool HasTemporary(const std::string& dir) {
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().filename().string().find(".tmp.") != std::string::npos) return true;
  }
  return false;
}

void RemoveTemporaries(const std::string& dir) {
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().filename().string().find(".tmp.") != std::string::npos) fs::remove(entry);
  }
}

TEST(CrashSafety, KillDuringCheckpointWritesKeepsTheLastOneLoadable) {
  const std::string dir = testing::TempDir();
  const std::string path = dir + "/last.ckpt";
  Checkpoint ck = BigCheckpoint();
  // Kill delays span a few save times, measured here (machines differ by 10x).
  const auto start = std::chrono::steady_clock::now();
  SaveCheckpoint(ck, path);
  const auto save_us = std::chrono::duration_cast<std::chrono::microseconds>(
                           std::chrono::steady_clock::now() - start)
                           .count();
  std::mt19937_64 rng(testing::TestSeed());
  std::uniform_int_distribution<int64_t> delay_us(0, 3 * save_us);
  int64_t last_step = 0;
  int mid_write = 0;
  constexpr int kKills = 40;
  for (int kill = 0; kill < kKills; ++kill) {
    const pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      // The child rewrites the checkpoint with increasing steps until it is killed.
      for (int64_t step = last_step + 1;; ++step) {
        ck.train_values["step"] = step;
        SaveCheckpoint(ck, path);
      }
    }
    std::this_thread::sleep_for(std::chrono::microseconds(delay_us(rng)));
    ::kill(pid, SIGKILL);
    int status = 0;
    ::waitpid(pid, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status)) << "kill " << kill;
    mid_write += HasTemporary(dir);
    const Checkpoint loaded = LoadCheckpoint(path);  // throws if damaged
    const int64_t step = loaded.train_values.at("step");
    EXPECT_GE(step, last_step) << "kill " << kill;
    EXPECT_EQ(loaded.model_state.size(), ck.model_state.size());
    EXPECT_EQ(testing::MaxAbsDiff(loaded.model_state.at("posenc.weight"),
                                  ck.model_state.at("posenc.weight")),
              0);
    last_step = step;
    RemoveTemporaries(dir);
  }
  std::printf("save %lld us; %d kills, %d inside a write, %lld checkpoints completed\n",
              static_cast<long long>(save_us), kKills, mid_write,
              static_cast<long long>(last_step));
  // The kills really fell inside writes (a temporary was left) and between them (progress).
  EXPECT_GT(mid_write, 0);
  EXPECT_GT(last_step, 0);
}

const char* kTiny =
    " --no-progress --threads 1 --set data.name=synthetic_keypoints data.keypoints.num_keypoints=32"
    " data.keypoints.descriptor_dim=16 data.keypoints.num_points=60 data.keypoints.train_pairs=16"
    " data.keypoints.val_pairs=4 model.n_layers=1 model.num_heads=2 model.d_model=16"
    " trainer.workers=1 trainer.lr=1e-3 trainer.log_every=1 trainer.batch_size=2";

pid_t Start(const std::string& command, const std::string& log) {
  const pid_t pid = ::fork();
  if (pid == 0) {
    ::execl("/bin/sh", "sh", "-c", ("exec " + command + " > " + log + " 2>&1").c_str(), nullptr);
    ::_exit(127);
  }
  return pid;
}

// Polls for `path` for up to a minute; true once it exists.
bool WaitForFile(const std::string& path) {
  for (int i = 0; i < 1200 && !fs::exists(path); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return fs::exists(path);
}

int64_t StepOf(const std::string& path) { return LoadCheckpoint(path).train_values.at("step"); }

class TrainFaults : public ::testing::Test {
 protected:
  // A run killed with SIGKILL some time after its first checkpoint (once per suite).
  static void SetUpTestSuite() {
    run_ = new std::string(testing::TempDir() + "/run");
    const pid_t pid =
        Start(testing::SrposeBinary() + " train" + kTiny + " trainer.epochs=100000 --out " + *run_,
              *run_ + ".log");
    WaitForFile(*run_ + "/last.ckpt");
    std::mt19937_64 rng(7);
    std::this_thread::sleep_for(
        std::chrono::milliseconds(std::uniform_int_distribution<int>(500, 1500)(rng)));
    ::kill(pid, SIGKILL);
    int status = 0;
    ::waitpid(pid, &status, 0);
    killed_ = WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL;
  }
  static std::string* run_;
  static bool killed_;
};
std::string* TrainFaults::run_ = nullptr;
bool TrainFaults::killed_ = false;

TEST_F(TrainFaults, ResumeAfterKillContinuesFromTheLastCheckpoint) {
  ASSERT_TRUE(killed_);
  const int64_t saved = StepOf(*run_ + "/last.ckpt");
  ASSERT_GT(saved, 0);
  // What an interrupted write leaves behind; the resumed run clears it.
  std::ofstream(*run_ + "/last.ckpt.tmp.99999") << "half a checkpoint";
  std::string out;
  const int status = testing::RunCommand(testing::SrposeBinary() + " train" + kTiny +
                                             " trainer.epochs=100000 trainer.max_steps=" +
                                             std::to_string(saved + 3) + " --resume " + *run_,
                                         &out);
  ASSERT_EQ(status, 0) << out;
  EXPECT_NE(out.find("at step " + std::to_string(saved)), std::string::npos) << out;
  EXPECT_EQ(StepOf(*run_ + "/last.ckpt"), saved + 3);
  EXPECT_FALSE(HasTemporary(*run_));
}

// A full disk (here: a file size limit, SIGXFSZ ignored so writes fail with EFBIG) stops the
// run with one line naming the file; the checkpoint saved before stays as it was.
TEST_F(TrainFaults, FullDiskStopsWithOneLineAndKeepsTheLastCheckpoint) {
  ASSERT_TRUE(killed_);
  const std::string last = *run_ + "/last.ckpt";
  const int64_t saved = StepOf(last);
  const std::string err = *run_ + ".full.err";
  std::string out;
  const int status = testing::RunCommand(
      "sh -c \"ulimit -f 16; trap '' XFSZ; exec " + testing::SrposeBinary() + " train" + kTiny +
          " trainer.epochs=100000 --resume " + *run_ + " 2>" + err + " >/dev/null\"",
      &out);
  std::ifstream in(err);
  const std::string text(std::istreambuf_iterator<char>(in), {});
  EXPECT_EQ(status, 1) << text;
  EXPECT_EQ(std::count(text.begin(), text.end(), '\n'), 1) << text;
  EXPECT_NE(text.find("File too large"), std::string::npos) << text;
  EXPECT_NE(text.find(*run_), std::string::npos) << text;
  EXPECT_EQ(StepOf(last), saved);
  EXPECT_FALSE(HasTemporary(*run_));
}

// The run folder stops being a writable folder mid-run (moved away, a file in its place;
// as root, permission bits would not stop the writes): the next save fails, the run stops
// with one error line naming it, and what was saved before is intact (in the moved folder).
TEST(TrainFaultsMidRun, UnwritableRunFolderStopsWithOneLineAndKeepsWhatWasSaved) {
  const std::string run = testing::TempDir() + "/run";
  const pid_t pid =
      Start(testing::SrposeBinary() + " train" + kTiny + " trainer.epochs=100000 --out " + run,
            run + ".log");
  ASSERT_TRUE(WaitForFile(run + "/last.ckpt"));
  fs::rename(run, run + ".moved");
  std::ofstream(run) << "not a folder";
  int status = 0;
  bool ended = false;  // status stays 0 (which reads as "exited 0") until waitpid reaps
  for (int i = 0; i < 1200 && !(ended = ::waitpid(pid, &status, WNOHANG) == pid); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  if (!ended) {
    ::kill(pid, SIGKILL);
    ::waitpid(pid, &status, 0);
    FAIL() << "the run went on after its folder became unwritable";
  }
  std::ifstream in(run + ".log");  // stdout and stderr
  const std::string log(std::istreambuf_iterator<char>(in), {});
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 1) << log;
  const size_t error = log.find("srpose: error: ");
  ASSERT_NE(error, std::string::npos) << log;
  const std::string line = log.substr(error, log.find('\n', error) - error);
  EXPECT_NE(line.find(run), std::string::npos) << line;
  EXPECT_EQ(log.find("srpose: error: ", error + 1), std::string::npos) << log;
  EXPECT_EQ(log.find("terminate called"), std::string::npos) << log;
  // A write in flight at the move leaves its temporary in the moved folder; the last
  // complete checkpoint is there and loads.
  EXPECT_GT(StepOf(run + ".moved/last.ckpt"), 0);
}

}  // namespace
}  // namespace srpose
