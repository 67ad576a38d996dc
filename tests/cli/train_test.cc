// `srpose train` end to end on keypoint-level synthetic pairs: two data-parallel processes
// equal one process on the concatenated batch; SIGINT saves a checkpoint that resumes.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <torch/torch.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <thread>

#include "srpose/model/checkpoint.h"
#include "testing/testing.h"

namespace srpose {
namespace {

namespace fs = std::filesystem;

const char* kTiny =
    " --set data.name=synthetic_keypoints data.keypoints.num_keypoints=32 data.keypoints.descriptor_dim=16"
    " data.keypoints.num_points=60 data.keypoints.train_pairs=16 data.keypoints.val_pairs=4"
    " model.n_layers=1 model.num_heads=2 model.d_model=16 trainer.workers=1 trainer.lr=1e-3"
    " trainer.log_every=1";

std::string Train(const std::string& extra, int* status) {
  std::string out;
  *status = testing::RunCommand(testing::SrposeBinary() + " train --no-progress --threads 1" + kTiny + " " + extra, &out);
  return out;
}

TEST(TrainCli, TwoProcessesEqualOneProcessOnTheConcatenatedBatch) {
  const std::string dir = testing::TempDir();
  int status = 0;
  // The key bias of self attention has an exactly zero gradient (softmax ignores it), so
  // its gradient is rounding noise that Adam would scale up to +-lr; a larger eps keeps
  // such noise out of the comparison without changing real updates much.
  const std::string common = "trainer.eps=1e-4 trainer.epochs=2 ";
  std::string out = Train(common + "trainer.batch_size=2 --nproc 2 --out " + dir + "/ddp", &status);
  ASSERT_EQ(status, 0) << out;
  EXPECT_NE(out.find("rank 1: max parameter difference to rank 0: 0"), std::string::npos) << out;
  out = Train(common + "trainer.batch_size=4 --out " + dir + "/single", &status);
  ASSERT_EQ(status, 0) << out;
  const Checkpoint ddp = LoadCheckpoint(dir + "/ddp/last.ckpt");
  const Checkpoint single = LoadCheckpoint(dir + "/single/last.ckpt");
  EXPECT_EQ(ddp.train_values.at("step"), 8);
  EXPECT_EQ(single.train_values.at("step"), 8);
  for (const auto& [key, tensor] : single.model_state) {
    EXPECT_LT(testing::MaxAbsDiff(tensor, ddp.model_state.at(key)), 1e-5) << key;
  }
}

TEST(TrainCli, SigintSavesALoadableCheckpointThatResumes) {
  const std::string dir = testing::TempDir() + "/run";
  const std::string command = testing::SrposeBinary() + " train --no-progress --threads 1" + kTiny +
                              " trainer.batch_size=2 trainer.epochs=100000 --out " + dir;
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    ::execl("/bin/sh", "sh", "-c", ("exec " + command + " > " + dir + ".log 2>&1").c_str(), nullptr);
    ::_exit(127);
  }
  // Wait until training has logged a few steps, then interrupt.
  for (int i = 0; i < 600 && !fs::exists(dir + "/metrics.csv"); ++i) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  std::this_thread::sleep_for(std::chrono::seconds(2));
  ::kill(pid, SIGINT);
  int wstatus = 0;
  ::waitpid(pid, &wstatus, 0);
  ASSERT_TRUE(WIFEXITED(wstatus));
  EXPECT_EQ(WEXITSTATUS(wstatus), 0);
  const Checkpoint ck = LoadCheckpoint(dir + "/last.ckpt");
  const int64_t stopped_at = ck.train_values.at("step");
  EXPECT_GT(stopped_at, 0);
  BuildModel(ck, dir + "/last.ckpt");
  int status = 0;
  const std::string out = Train("trainer.batch_size=2 trainer.epochs=100000 trainer.max_steps=" +
                                    std::to_string(stopped_at + 3) + " --resume " + dir,
                                &status);
  ASSERT_EQ(status, 0) << out;
  EXPECT_EQ(LoadCheckpoint(dir + "/last.ckpt").train_values.at("step"), stopped_at + 3);
  // A fresh run refuses to overwrite the folder.
  const std::string refused = Train("trainer.batch_size=2 --out " + dir, &status);
  EXPECT_EQ(status, 1) << refused;
  EXPECT_NE(refused.find("already holds a run"), std::string::npos) << refused;
}

}  // namespace
}  // namespace srpose
