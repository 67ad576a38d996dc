// `srpose train` end to end on keypoint-level synthetic pairs: two data-parallel processes
// equal one process on the concatenated batch; SIGINT saves a checkpoint that resumes. And
// on rendered images with a trainable SuperPoint: the loss falls, and `srpose infer` uses
// the fine-tuned detector of the checkpoint.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <torch/torch.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <sstream>
#include <thread>
#include <tuple>

#include "srpose/datasets/options.h"
#include "srpose/datasets/pair.h"
#include "srpose/features/detector.h"
#include "srpose/features/superpoint.h"
#include "srpose/model/checkpoint.h"
#include "srpose/srpose.h"
#include "testing/testing.h"

namespace srpose {
namespace {

namespace fs = std::filesystem;

const char* kTiny =
    " --set data.name=synthetic_keypoints data.keypoints.num_keypoints=32 "
    "data.keypoints.descriptor_dim=16"
    " data.keypoints.num_points=60 data.keypoints.train_pairs=16 data.keypoints.val_pairs=4"
    " model.n_layers=1 model.num_heads=2 model.d_model=16 trainer.workers=1 trainer.lr=1e-3"
    " trainer.log_every=1";

std::string Train(const std::string& extra, int* status) {
  std::string out;
  *status = testing::RunCommand(
      testing::SrposeBinary() + " train --no-progress --threads 1" + kTiny + " " + extra, &out);
  return out;
}

// Two ranks started the way torchrun starts them: its environment, no rank flags.
std::string TrainAsTorchrun(const std::string& extra, int* status) {
  const std::string env =
      "WORLD_SIZE=2 MASTER_ADDR=127.0.0.1 MASTER_PORT=" + std::to_string(testing::FreePort());
  const std::string train =
      testing::SrposeBinary() + " train --no-progress --threads 1" + kTiny + " " + extra;
  std::string out;
  *status = testing::RunCommand("sh -c '" + env + " RANK=1 LOCAL_RANK=1 " + train + " & one=$!; " +
                                    env + " RANK=0 LOCAL_RANK=0 " + train +
                                    "; zero=$?; wait $one; exit $((zero + $?))'",
                                &out);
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
  out = TrainAsTorchrun(common + "trainer.batch_size=2 --out " + dir + "/torchrun", &status);
  ASSERT_EQ(status, 0) << out;
  EXPECT_NE(out.find("rank 1: max parameter difference to rank 0: 0"), std::string::npos) << out;
  out = Train(common + "trainer.batch_size=4 --out " + dir + "/single", &status);
  ASSERT_EQ(status, 0) << out;
  const Checkpoint single = LoadCheckpoint(dir + "/single/last.ckpt");
  EXPECT_EQ(single.train_values.at("step"), 8);
  for (const std::string run : {"ddp", "torchrun"}) {
    const Checkpoint ddp = LoadCheckpoint(dir + "/" + run + "/last.ckpt");
    EXPECT_EQ(ddp.train_values.at("step"), 8) << run;
    for (const auto& [key, tensor] : single.model_state) {
      EXPECT_LT(testing::MaxAbsDiff(tensor, ddp.model_state.at(key)), 1e-5) << run << " " << key;
    }
  }
}

TEST(TrainCli, SigintSavesALoadableCheckpointThatResumes) {
  const std::string dir = testing::TempDir() + "/run";
  const std::string command = testing::SrposeBinary() + " train --no-progress --threads 1" + kTiny +
                              " trainer.batch_size=2 trainer.epochs=100000 --out " + dir;
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    ::execl("/bin/sh", "sh", "-c", ("exec " + command + " > " + dir + ".log 2>&1").c_str(),
            nullptr);
    ::_exit(127);
  }
  // Wait until training has logged a few steps, then interrupt.
  for (int i = 0; i < 600 && !fs::exists(dir + "/metrics.csv"); ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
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

// Rendered pairs of small images, SuperPoint at 64 x 48 with seeded random weights.
const char* kTinyImages =
    " --set data.name=synthetic data.synthetic.train_pairs=4 data.synthetic.val_pairs=2"
    " data.synthetic.pairs_per_scene=4 'data.synthetic.width_range=[96,128]'"
    " data.synthetic.texture_bank=4 data.synthetic.texture_size=64 detector.resize=64x48"
    " detector.max_keypoints=24";

std::string WriteSuperPointWeights(const std::string& path) {
  torch::manual_seed(11);
  SuperPointNet net;
  Checkpoint ck;  // an extractor-only file: the detector reads nothing else
  ck.extractor_state = StateDict(*net);
  SaveCheckpoint(ck, path);
  return path;
}

std::vector<double> TrainLosses(const std::string& csv_path) {
  std::ifstream in(csv_path);
  std::string line;
  std::vector<double> out;
  while (std::getline(in, line)) {
    if (line.rfind("train,", 0) != 0) continue;
    std::stringstream ss(line);
    std::string cell;
    for (int c = 0; c <= 4; ++c) std::getline(ss, cell, ',');
    out.push_back(std::stod(cell));
  }
  return out;
}

struct InferPair {
  std::string image0, image1, K0, K1;
  cv::Matx33d K0m, K1m;
};

// Val pair 0 of the tiny renderer written as PNGs, with its intrinsics as flags.
InferPair WritePair(const std::string& dir) {
  DataOptions data;
  data.synthetic.val_pairs = 2;
  data.synthetic.pairs_per_scene = 4;
  data.synthetic.width_range = {96, 128};
  data.synthetic.texture_bank = 4;
  data.synthetic.texture_size = 64;
  const PairSample sample = MakeDataset(data, "val")->Get(0);
  InferPair p{dir + "/a.png", dir + "/b.png", "", "", {}, {}};
  cv::imwrite(p.image0, sample.view0.image);
  cv::imwrite(p.image1, sample.view1.image);
  const auto flag = [](const Eigen::Matrix3d& K) {
    std::ostringstream s;
    s.precision(17);
    s << K(0, 0) << "," << K(1, 1) << "," << K(0, 2) << "," << K(1, 2);
    return s.str();
  };
  p.K0 = flag(sample.view0.camera.K);
  p.K1 = flag(sample.view1.camera.K);
  p.K0m = MakeK(sample.view0.camera.K(0, 0), sample.view0.camera.K(1, 1),
                sample.view0.camera.K(0, 2), sample.view0.camera.K(1, 2));
  p.K1m = MakeK(sample.view1.camera.K(0, 0), sample.view1.camera.K(1, 1),
                sample.view1.camera.K(0, 2), sample.view1.camera.K(1, 2));
  return p;
}

double MaxRotationDiff(const nlohmann::json& rotation, const cv::Matx33d& R) {
  double diff = 0;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j)
      diff = std::max(diff, std::abs(rotation[i][j].get<double>() - R(i, j)));
  }
  return diff;
}

TEST(TrainCli, DescriptorHeadRunLowersTheLossAndInferUsesTheFineTunedDetector) {
  const std::string dir = testing::TempDir();
  const std::string weights = WriteSuperPointWeights(dir + "/superpoint.ckpt");
  int status = 0;
  std::string out;
  status = testing::RunCommand(
      testing::SrposeBinary() + " train --no-progress --threads 1" + kTinyImages +
          " detector.weights=" + weights +
          " detector.trainable=descriptor_head model.n_layers=1 model.num_heads=2"
          " model.d_model=32 trainer.batch_size=4 trainer.epochs=30 trainer.lr=3e-3"
          " trainer.detector_lr_scale=1 trainer.log_every=5 trainer.workers=1 --out " +
          dir + "/run",
      &out);
  ASSERT_EQ(status, 0) << out;
  EXPECT_NE(out.find("the feature cache is bypassed"), std::string::npos) << out;
  const auto loss = TrainLosses(dir + "/run/metrics.csv");
  ASSERT_GE(loss.size(), 5u);
  EXPECT_LT(loss.back(), loss.front()) << "first " << loss.front() << " last " << loss.back();

  const std::string ckpt = dir + "/run/last.ckpt";
  const Checkpoint ck = LoadCheckpoint(ckpt);
  const TensorMap original = LoadExtractorWeights(weights);
  EXPECT_EQ(ck.extractor_trainable, "descriptor_head");
  EXPECT_TRUE(torch::equal(ck.extractor_state.at("conv1a.weight"), original.at("conv1a.weight")));
  EXPECT_GT(
      testing::MaxAbsDiff(ck.extractor_state.at("convDb.weight"), original.at("convDb.weight")), 0);

  // infer is given the original weights too: the checkpoint's fine-tuned ones must win.
  const InferPair pair = WritePair(dir);
  status = testing::RunCommand(testing::SrposeBinary() + " infer --json --threads 1 --checkpoint " +
                                   ckpt + " --image0 " + pair.image0 + " --image1 " + pair.image1 +
                                   " --K0 " + pair.K0 + " --K1 " + pair.K1 + kTinyImages +
                                   " detector.weights=" + weights,
                               &out);
  ASSERT_EQ(status, 0) << out;
  EXPECT_NE(out.find("using its fine-tuned SuperPoint weights"), std::string::npos) << out;
  const auto json = nlohmann::json::parse(out.substr(out.rfind("\n{") + 1));
  const auto rotation = json["poses"][0]["rotation"];

  DetectorOptions detector;
  detector.resize = "64x48";
  detector.max_keypoints = 24;
  const cv::Mat image0 = ReadImage(pair.image0), image1 = ReadImage(pair.image1);
  const PoseResult tuned =
      PoseEstimator(ckpt, detector).Estimate(image0, pair.K0m, image1, pair.K1m);
  Checkpoint frozen = ck;  // the same model with the original detector
  frozen.extractor_state = original;
  frozen.extractor_trainable = "none";
  SaveCheckpoint(frozen, dir + "/frozen.ckpt");
  const PoseResult before =
      PoseEstimator(dir + "/frozen.ckpt", detector).Estimate(image0, pair.K0m, image1, pair.K1m);
  ASSERT_TRUE(tuned.valid && before.valid);
  const double to_tuned = MaxRotationDiff(rotation, tuned.R_0to1);
  const double to_before = MaxRotationDiff(rotation, before.R_0to1);
  std::printf("loss %.4f -> %.4f; infer vs fine-tuned detector %.3g, vs original %.3g\n",
              loss.front(), loss.back(), to_tuned, to_before);
  EXPECT_LT(to_tuned, 1e-5);
  EXPECT_GT(to_before, 1e-4);
}

// DISK and ALIKED (the fixtures' weights) train a model of their descriptor width, the
// checkpoint records the detector and keeps its weights, and infer serves it with them.
TEST(TrainCli, DiskAndAlikedRunsRecordTheirDetectorAndInferServesThem) {
  const std::string dir = testing::TempDir();
  const InferPair pair = WritePair(dir);
  const std::string data = testing::SourceDir() + "/tests/data/detectors/";
  for (const auto& [name, extra, dim] : std::vector<std::tuple<std::string, std::string, int>>{
           {"disk", " detector.weights=" + data + "disk.ckpt", 128},
           {"aliked",
            " detector.aliked_model=aliked-t16 detector.weights=" + data + "aliked_t16.ckpt",
            64}}) {
    const std::string run = dir + "/" + name;
    int status = 0;
    const std::string out = Train(std::string(kTinyImages).substr(6) + " detector.name=" + name +
                                      extra + " trainer.batch_size=2 trainer.epochs=1 --out " + run,
                                  &status);
    ASSERT_EQ(status, 0) << out;
    const Checkpoint ck = LoadCheckpoint(run + "/last.ckpt");
    EXPECT_EQ(ck.features, name);
    EXPECT_EQ(ck.model.descriptor_dim, dim);
    EXPECT_FALSE(ck.extractor_state.empty());
    std::string inferred;
    status = testing::RunCommand(
        testing::SrposeBinary() + " infer --json --threads 1 --checkpoint " + run +
            "/last.ckpt --image0 " + pair.image0 + " --image1 " + pair.image1 + " --K0 " + pair.K0 +
            " --K1 " + pair.K1 + kTinyImages + " detector.name=" + name + extra,
        &inferred);
    EXPECT_EQ(status, 0) << inferred;
    EXPECT_NE(inferred.find("\"rotation\""), std::string::npos) << inferred;
  }
}

TEST(TrainCli, TrainableDetectorNeedsSuperPointAndImages) {
  const std::string dir = testing::TempDir();
  int status = 0;
  std::string out = Train("detector.trainable=all --out " + dir + "/a", &status);
  EXPECT_EQ(status, 1) << out;
  EXPECT_NE(out.find("detector.trainable: needs images"), std::string::npos) << out;
  status = testing::RunCommand(testing::SrposeBinary() + " train --no-progress" + kTinyImages +
                                   " detector.name=sift detector.trainable=descriptor_head --out " +
                                   dir + "/b",
                               &out);
  EXPECT_EQ(status, 1) << out;
  EXPECT_NE(out.find("detector.trainable: needs detector.name superpoint (sift has no weights"),
            std::string::npos)
      << out;
}

// A model pretrained on keypoint-level pairs has no detector of its own: `srpose eval` on
// rendered images runs the config's detector when its descriptors are as wide, and names
// the mismatch otherwise.
TEST(TrainCli, KeypointPretrainedModelIsEvaluatedWithTheConfigsDetector) {
  const std::string dir = testing::TempDir();
  int status = 0;
  std::string out =
      Train("data.keypoints.descriptor_dim=128 trainer.epochs=1 trainer.batch_size=8 --out " + dir +
                "/run",
            &status);
  ASSERT_EQ(status, 0) << out;
  const std::string eval = testing::SrposeBinary() +
                           " eval --no-progress --threads 1 --checkpoint " + dir +
                           "/run/last.ckpt --method srpose --set data.name=synthetic " +
                           "data.synthetic.test_pairs=2 eval.max_keypoints=64 ";
  ASSERT_EQ(testing::RunCommand(eval + "detector.name=sift --out " + dir + "/sift", &out), 0)
      << out;
  std::ifstream results(dir + "/sift/results.jsonl");
  int rows = 0;
  for (std::string line; std::getline(results, line); ++rows) {
    const auto row = nlohmann::json::parse(line);
    EXPECT_EQ(row.at("method"), "srpose");
    EXPECT_FALSE(row.at("failed").get<bool>()) << line;
    EXPECT_GT(row.at("keypoints0").get<int>(), 0) << line;
    EXPECT_LE(row.at("keypoints0").get<int>(), 64) << line;
  }
  EXPECT_EQ(rows, 2);
  EXPECT_EQ(testing::RunCommand(eval + "detector.name=orb --out " + dir + "/orb", &out), 1) << out;
  EXPECT_NE(out.find("expects 128-d descriptors, the orb detector gives 256"), std::string::npos)
      << out;
  EXPECT_FALSE(fs::exists(dir + "/orb/results.jsonl"));
}

}  // namespace
}  // namespace srpose
