// DISK: parity with kornia 0.7.1 behind LightGlue (tests/data/detectors), the detection
// rule's quirks, the U-Net's parameter names, and refused weights.
#include "srpose/features/disk.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "features/detector_fixtures.h"
#include "srpose/core/error.h"

namespace srpose {
namespace {

class DiskReference : public ::testing::TestWithParam<std::string> {
 protected:
};

TEST_P(DiskReference, MatchesTheReleasedImplementation) {
  const auto c = testing::LoadDetectorCase(GetParam());
  const Features f = testing::RunCase(c, "disk", "", "disk.ckpt");
  testing::ExpectParity(
      GetParam(),
      testing::CompareWithReference(f, c.Get("keypoints"), c.Get("scores"), c.Get("descriptors")));
  // kornia's order: raster (by y, then x), integer pixels.
  const auto key = f.keypoints.select(1, 1) * f.width + f.keypoints.select(1, 0);
  if (f.size() > 1) {
    EXPECT_TRUE((key.slice(0, 1) > key.slice(0, 0, -1)).all().item<bool>());
  }
  EXPECT_TRUE(torch::equal(f.keypoints, f.keypoints.round()));
}

TEST(DiskBf16, KeepsMostKeypointsAndTheirDescriptors) {
  const auto c = testing::LoadDetectorCase("disk_io.npz");
  SRPOSE_BF16_OR_SKIP(testing::RunCase(c, "disk", "", "disk.ckpt", "bf16"));
  testing::ExpectBf16Agreement("DISK", testing::RunCase(c, "disk", "", "disk.ckpt", "bf16"), c);
}

// The shared gray 320x240 case, a colour image of an odd size (padded to 208x160), and one
// with fewer candidates than asked (kornia then drops the weakest: 49 of 50).
INSTANTIATE_TEST_SUITE_P(Fixtures, DiskReference,
                         ::testing::Values("disk_io.npz", "disk_colour_203x157.npz",
                                           "disk_fewer_64x48.npz"),
                         [](const auto& info) {
                           return info.param.substr(0, info.param.find('.'));
                         });

TEST(DiskCli, DetectWritesTheReleasedKeypointsScoresAndDescriptors) {
  const auto c = testing::LoadDetectorCase("disk_io.npz");
  const auto z =
      testing::DetectCli("--detector disk --checkpoint " + testing::DetectorData("disk.ckpt"),
                         "gray_320x240.png", 512);
  ASSERT_FALSE(z.empty());
  Features f;
  f.keypoints = ToTensor(z.at("keypoints"), "keypoints");
  f.scores = ToTensor(z.at("scores"), "scores");
  f.descriptors = ToTensor(z.at("descriptors"), "descriptors");
  EXPECT_EQ(f.keypoints.sizes(), torch::IntArrayRef({512, 2}));
  EXPECT_EQ(f.descriptors.sizes(), torch::IntArrayRef({512, 128}));
  testing::ExpectParity(
      "srpose detect --detector disk",
      testing::CompareWithReference(f, c.Get("keypoints"), c.Get("scores"), c.Get("descriptors")));
}

TEST(DiskReferenceColour, SwappingRedAndBlueChangesTheKeypoints) {
  // The colour case catches a port that reads the channels in the wrong order.
  auto c = testing::LoadDetectorCase("disk_colour_203x157.npz");
  cv::cvtColor(c.image, c.image, cv::COLOR_BGR2RGB);
  const auto p =
      testing::CompareWithReference(testing::RunCase(c, "disk", "", "disk.ckpt"),
                                    c.Get("keypoints"), c.Get("scores"), c.Get("descriptors"));
  EXPECT_LT(p.matched, p.want * 9 / 10);
}

TEST(DiskSelect, KeepsWindowMaximaAboveTheThresholdInRasterOrder) {
  // 3 maxima (one on the border), a plateau (first in row-major order wins) and one
  // below the threshold.
  auto logits = torch::full({1, 12, 12}, -1.0f);
  logits[0][0][0] = 3;  // border pixel: kept (the window sees -inf outside)
  logits[0][6][6] = 2;
  logits[0][6][8] = 1;  // inside the 5x5 window of (6, 6): suppressed
  logits[0][10][3] = 5;
  logits[0][10][4] = 5;  // tie with (10, 3): the first in row-major order wins
  const auto kept = disk::SelectKeypoints(logits, 10, 0.0);
  // 3 candidates <= 10: kthvalue picks the smallest (2) as threshold and drops it, as kornia.
  ASSERT_EQ(kept[0].first.size(0), 2);
  EXPECT_TRUE(torch::equal(kept[0].first, torch::tensor({{0.0f, 0.0f}, {3.0f, 10.0f}})));
  EXPECT_TRUE(torch::equal(kept[0].second, torch::tensor({3.0f, 5.0f})));
  const auto top1 = disk::SelectKeypoints(logits, 1, 0.0);
  EXPECT_TRUE(torch::equal(top1[0].first, torch::tensor({{3.0f, 10.0f}})));
  EXPECT_EQ(disk::SelectKeypoints(logits, 10, 6.0)[0].first.size(0), 0);
}

TEST(DiskNet, ParameterNamesAreKorniasStateDictKeys) {
  DiskNet net;
  const auto params = net->named_parameters();
  EXPECT_EQ(params.size(), 26u);
  EXPECT_TRUE(params.contains("unet.path_down.0.1.3.weight"));
  EXPECT_TRUE(params.contains("unet.path_up.3.conv.1.weight"));
  EXPECT_EQ(params["unet.path_up.3.conv.3.weight"].sizes(), torch::IntArrayRef({129, 80, 5, 5}));
  EXPECT_EQ(params["unet.path_up.2.conv.1.weight"].sizes(), torch::IntArrayRef({96}));
}

TEST(DiskFlops, CountTheUNetsConvolutions) {
  // 5x5 convs at 640x480: down 3-16 (full), 16-32 (1/2), 32-64, 64-64, 64-64 (1/16);
  // up 128-64 (1/8), 128-64, 96-64, 80-129 (full); 2 FLOPs per multiply-add.
  EXPECT_NEAR(disk::ForwardFlops(640, 480), 197.8368e9, 1e3);
  EXPECT_EQ(disk::ForwardFlops(630, 470), disk::ForwardFlops(640, 480));  // padded to 16
}

TEST(DiskDetector, RefusesMissingAndMisShapedWeightsNamingThem) {
  DetectorOptions options;
  options.name = "disk";
  const auto error = [&](const TensorMap& weights) {
    try {
      MakeDetector(options, weights);
    } catch (const Error& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  EXPECT_NE(error({}).find("disk: no weights"), std::string::npos);
  TensorMap weights = LoadExtractorWeights(testing::DetectorData("disk.ckpt"));
  weights["unet.path_down.1.1.1.weight"] = torch::zeros({15});
  EXPECT_NE(error(weights).find("'unet.path_down.1.1.1.weight' has shape [15]"), std::string::npos);
  weights.erase("unet.path_down.1.1.1.weight");
  EXPECT_NE(error(weights).find("missing tensor 'unet.path_down.1.1.1.weight'"), std::string::npos);
  EXPECT_NE(
      error(LoadExtractorWeights(testing::DetectorData("aliked_t16.ckpt"))).find("disk weights"),
      std::string::npos);
}

}  // namespace
}  // namespace srpose
