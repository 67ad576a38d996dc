// A checkpoint serves itself: trained a few steps from each synthetic ablation config, it
// works through `srpose infer --features`, `srpose infer --image0/--image1` and the C++
// PoseEstimator with no detector given (the checkpoint records the one of its run), and
// without intrinsic calibration the image sizes reach the model on every path.
#include "srpose/api/serving.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <nlohmann/json.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "srpose/core/npz.h"
#include "srpose/model/checkpoint.h"
#include "srpose/srpose.h"
#include "testing/testing.h"

namespace srpose {
namespace {

const char* kK = "300,300,160,120";

class AblationServing : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    dir_ = testing::TempDir();
    image0_ = dir_ + "/a.png";
    image1_ = dir_ + "/b.png";
    const cv::Mat a = cv::imread(testing::DataPath("superpoint_small_input.png"));
    cv::Mat b;
    const cv::Matx23d shift(1, 0, 6, 0, 1, 3);
    cv::warpAffine(a, b, shift, a.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
    ASSERT_TRUE(cv::imwrite(image0_, a) && cv::imwrite(image1_, b));
  }

  // Two training steps of the config, small; returns last.ckpt.
  std::string TrainTwoSteps() {
    const std::string out = dir_ + "/run";
    std::string log;
    const int status = testing::RunCommand(
        testing::SrposeBinary() + " train --no-progress --threads 1 --config " +
            testing::SourceDir() + "/configs/ablations/" + GetParam() +
            ".yaml --set trainer.max_steps=2 --set trainer.batch_size=2 --set "
            "data.keypoints.train_pairs=8 --set data.keypoints.val_pairs=2 --set "
            "trainer.workers=1 --out " +
            out,
        &log);
    EXPECT_EQ(status, 0) << log;
    return out + "/last.ckpt";
  }

  // keypoints / descriptors of both views with K and the image sizes.
  std::string WriteFeatures(int dim) {
    torch::manual_seed(1);
    const auto kp = torch::rand({40, 2}) * torch::tensor({320.0f, 240.0f});
    const auto desc = torch::nn::functional::normalize(
        torch::randn({40, dim}), torch::nn::functional::NormalizeFuncOptions().dim(1));
    const auto K =
        torch::tensor({300.0f, 0.0f, 160.0f, 0.0f, 300.0f, 120.0f, 0.0f, 0.0f, 1.0f}).view({3, 3});
    const auto size = torch::tensor({320.0f, 240.0f});
    const std::string path = dir_ + "/feats.npz";
    WriteNpz(path, {{"keypoints0", FromTensor(kp)},
                    {"keypoints1", FromTensor((kp + 2).contiguous())},
                    {"descriptors0", FromTensor(desc)},
                    {"descriptors1", FromTensor(desc)},
                    {"intrinsics0", FromTensor(K)},
                    {"intrinsics1", FromTensor(K)},
                    {"image_size0", FromTensor(size)},
                    {"image_size1", FromTensor(size)}});
    return path;
  }

  std::string dir_, image0_, image1_;
};

bool FinitePose(const nlohmann::json& j) {
  for (const auto& row : j["poses"][0]["rotation"]) {
    for (const auto& v : row) {
      if (!std::isfinite(v.get<double>())) return false;
    }
  }
  return j["poses"][0]["translation"].size() == 3;
}

TEST_P(AblationServing, InferAndThePoseEstimatorUseTheRecordedDetector) {
  const std::string checkpoint = TrainTwoSteps();
  const Checkpoint ck = LoadCheckpoint(checkpoint);
  // The run's detector section (SIFT, RootSIFT) is recorded and serves the model.
  const DetectorOptions recorded = RecordedDetector(ck, checkpoint);
  EXPECT_EQ(recorded.name, "sift");
  EXPECT_TRUE(recorded.root_sift);
  EXPECT_EQ(recorded.DescriptorDim(), ck.model.descriptor_dim);

  std::string out;
  int status =
      testing::RunCommand(testing::SrposeBinary() + " infer --json --checkpoint " + checkpoint +
                              " --features " + WriteFeatures(ck.model.descriptor_dim),
                          &out);
  ASSERT_EQ(status, 0) << out;
  EXPECT_TRUE(FinitePose(nlohmann::json::parse(out))) << out;

  status = testing::RunCommand(testing::SrposeBinary() + " infer --json --checkpoint " +
                                   checkpoint + " --image0 " + image0_ + " --image1 " + image1_ +
                                   " --K0 " + kK + " --K1 " + kK,
                               &out);
  ASSERT_EQ(status, 0) << out;
  const auto j = nlohmann::json::parse(out);
  EXPECT_TRUE(j["valid"].get<bool>()) << out;
  EXPECT_TRUE(FinitePose(j)) << out;

  const PoseEstimator estimator(checkpoint);
  EXPECT_EQ(estimator.detector_options().name, "sift");
  const cv::Matx33d K = MakeK(300, 300, 160, 120);
  const PoseResult r = estimator.Estimate(cv::imread(image0_), K, cv::imread(image1_), K);
  EXPECT_TRUE(r.valid) << r.reason;
  // The CLI and the API serve the same detector and model: the same pose.
  const auto rotation = j["poses"][0]["rotation"];
  for (int a = 0; a < 3; ++a) {
    for (int b = 0; b < 3; ++b) EXPECT_NEAR(r.R_0to1(a, b), rotation[a][b].get<double>(), 1e-5);
  }

  // One option changed, the recorded detector kept: the API and the example program.
  const PoseEstimator fewer(checkpoint, DetectorOverrides().max_keypoints(30));
  EXPECT_EQ(fewer.detector_options().name, "sift");
  EXPECT_TRUE(fewer.detector_options().root_sift);
  EXPECT_EQ(fewer.detector_options().max_keypoints, 30);
  EXPECT_LE(fewer.Estimate(cv::imread(image0_), K, cv::imread(image1_), K).num_keypoints0, 30);
  status = testing::RunCommand(testing::BuildDir() + "/estimate_pose " + checkpoint + " " +
                                   image0_ + " " + image1_ + " 300 300 160 120 30",
                               &out);
  ASSERT_EQ(status, 0) << out;
  EXPECT_NE(out.find("R_0to1 row 0:"), std::string::npos) << out;
  int found0 = 0, found1 = 0;
  ASSERT_EQ(std::sscanf(out.substr(out.find("keypoints ")).c_str(), "keypoints %d / %d", &found0,
                        &found1),
            2)
      << out;
  EXPECT_GT(found0, 0);
  EXPECT_LE(found0, 30);
  EXPECT_LE(found1, 30);
}

TEST_P(AblationServing, FeaturesWithoutImageSizesAreRefusedOnlyWithoutCalibration) {
  const std::string checkpoint = TrainTwoSteps();
  const Checkpoint ck = LoadCheckpoint(checkpoint);
  const PoseEstimator estimator(checkpoint);
  ViewFeatures view;
  for (int i = 0; i < 20; ++i) view.keypoints.emplace_back(10.0f + 7 * i, 20.0f + 5 * i);
  view.descriptors = cv::Mat(20, ck.model.descriptor_dim, CV_32F);
  cv::randu(view.descriptors, -1, 1);
  const cv::Matx33d K = MakeK(300, 300, 160, 120);
  if (ck.model.intrinsic_calibration) {
    EXPECT_TRUE(estimator.EstimateFromFeatures(view, K, view, K).valid);
    return;
  }
  try {
    estimator.EstimateFromFeatures(view, K, view, K);
    ADD_FAILURE() << "no image sizes, no intrinsic calibration: expected a refusal";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("trained without intrinsic calibration"),
              std::string::npos)
        << e.what();
  }
  view.image_size = cv::Size(320, 240);
  EXPECT_TRUE(estimator.EstimateFromFeatures(view, K, view, K).valid);
}

INSTANTIATE_TEST_SUITE_P(SyntheticStudy, AblationServing,
                         ::testing::Values("synthetic_study_full",
                                           "synthetic_study_no_cross_attention",
                                           "synthetic_study_no_guidance",
                                           "synthetic_study_no_intrinsic_calibration",
                                           "synthetic_study_no_position_encoding"));

}  // namespace
}  // namespace srpose
