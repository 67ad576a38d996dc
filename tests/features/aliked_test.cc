// ALIKED: parity with LightGlue's aliked.py (tests/data/detectors), torchvision's
// deform_conv2d semantics, the parameter names of every variant, and refused weights.
#include "srpose/features/aliked.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "features/detector_fixtures.h"
#include "srpose/core/config.h"
#include "srpose/core/error.h"

namespace srpose {
namespace {

struct AlikedCase {
  std::string file, model, weights;
};
void PrintTo(const AlikedCase& c, std::ostream* os) { *os << c.file; }

class AlikedReference : public ::testing::TestWithParam<AlikedCase> {
 protected:
};

TEST_P(AlikedReference, MatchesTheReleasedImplementation) {
  const auto& param = GetParam();
  const auto c = testing::LoadDetectorCase(param.file);
  const Features f = testing::RunCase(c, "aliked", param.model, param.weights);
  // keypoints_forward: ALIKED.forward's pixels, what SRPose's model reads; `keypoints` went
  // through extract()'s (k + 0.5) - 0.5 as well (an ulp apart).
  for (const char* key : {"keypoints", "keypoints_forward"}) {
    testing::ExpectParity(
        param.file + " " + key,
        testing::CompareWithReference(f, c.Get(key), c.Get("scores"), c.Get("descriptors")));
  }
}

INSTANTIATE_TEST_SUITE_P(
    Fixtures, AlikedReference,
    ::testing::Values(
        // the shared gray 320x240 cases
        AlikedCase{"aliked_n16_io.npz", "aliked-n16", "aliked_n16.ckpt"},
        AlikedCase{"aliked_t16_io.npz", "aliked-t16", "aliked_t16.ckpt"},
        // colour, odd sizes (uneven replicate padding), SRPose's size
        AlikedCase{"aliked_n16_colour_203x157.npz", "aliked-n16", "aliked_n16.ckpt"},
        AlikedCase{"aliked_n32_colour_250x190.npz", "aliked-n32", "aliked_n32.ckpt"},
        AlikedCase{"aliked_t16_colour_640x480.npz", "aliked-t16", "aliked_t16.ckpt"},
        // 512 asked, fewer maxima: topk fills up with zero-score pixels
        AlikedCase{"aliked_n16_fewer_64x48.npz", "aliked-n16", "aliked_n16.ckpt"}),
    [](const auto& info) { return info.param.file.substr(0, info.param.file.find('.')); });

TEST(AlikedBf16, IsRefusedWithItsReason) {
  DetectorOptions options;
  options.name = "aliked";
  options.precision = "bf16";
  try {
    options.Check();
    ADD_FAILURE() << "aliked in bf16 was accepted";
  } catch (const ConfigError& e) {
    EXPECT_NE(std::string(e.what()).find("bf16 is for superpoint and disk"), std::string::npos)
        << e.what();
  }
}

TEST(AlikedCli, DetectWritesTheReleasedKeypointsScoresAndDescriptors) {
  const auto c = testing::LoadDetectorCase("aliked_n16_io.npz");
  const auto z = testing::DetectCli("--detector aliked --aliked-model aliked-n16 --checkpoint " +
                                        testing::DetectorData("aliked_n16.ckpt"),
                                    "gray_320x240.png", 512);
  ASSERT_FALSE(z.empty());
  Features f;
  f.keypoints = ToTensor(z.at("keypoints"), "keypoints");
  f.scores = ToTensor(z.at("scores"), "scores");
  f.descriptors = ToTensor(z.at("descriptors"), "descriptors");
  EXPECT_EQ(f.keypoints.sizes(), torch::IntArrayRef({512, 2}));
  EXPECT_EQ(f.descriptors.sizes(), torch::IntArrayRef({512, 128}));
  testing::ExpectParity(
      "srpose detect --detector aliked",
      testing::CompareWithReference(f, c.Get("keypoints"), c.Get("scores"), c.Get("descriptors")));
}

TEST(DeformConv, ZeroOffsetsAreTheRegularConvolution) {
  const auto x = torch::randn({2, 5, 7, 9}), w = torch::randn({4, 5, 3, 3});
  const auto want = torch::conv2d(x, w, {}, 1, 1);
  EXPECT_LT(testing::MaxAbsDiff(aliked::DeformConv3x3(x, torch::zeros({2, 18, 7, 9}), w), want),
            1e-4);
}

TEST(DeformConv, AnIntegerOffsetShiftsTheTapAndReadsZeroOutside) {
  // One channel, a 1 at the centre tap only: output(y, x) = input at (y + dy, x + dx).
  auto x = torch::arange(20, torch::kFloat32).view({1, 1, 4, 5});
  auto w = torch::zeros({1, 1, 3, 3});
  w[0][0][1][1] = 1;
  auto offset = torch::zeros({1, 18, 4, 5});
  offset[0][8].fill_(1.0f);   // tap 4 (centre): dy = channel 8
  offset[0][9].fill_(-2.5f);  // dx = channel 9: halfway between two columns
  const auto y = aliked::DeformConv3x3(x, offset, w)[0][0];
  // (0, 3) reads row 1 at column 0.5: (5 + 6) / 2; at (0, 1) both columns are outside.
  EXPECT_FLOAT_EQ(y[0][3].item<float>(), 5.5f);
  EXPECT_FLOAT_EQ(y[0][2].item<float>(), 0.5f * 5);  // column -0.5: half of column 0
  EXPECT_FLOAT_EQ(y[0][1].item<float>(), 0.0f);
  EXPECT_FLOAT_EQ(y[3][4].item<float>(), 0.0f);  // row 4 is outside
}

TEST(AlikedNet, ParameterNamesAndShapesAreTheReleasedStateDicts) {
  for (const auto& [model, agg] :
       std::vector<std::pair<std::string, std::vector<int64_t>>>{{"aliked-t16", {16, 64, 64}},
                                                                 {"aliked-n16", {16, 128, 128}},
                                                                 {"aliked-n16rot", {16, 128, 128}},
                                                                 {"aliked-n32", {32, 128, 128}}}) {
    AlikedNet net(model);
    const auto params = net->named_parameters();
    const auto buffers = net->named_buffers();
    EXPECT_EQ(params.size() + buffers.size(), 76u) << model;
    EXPECT_EQ(params["desc_head.agg_weights"].sizes(), torch::IntArrayRef(agg)) << model;
    EXPECT_TRUE(params.contains("block3.conv1.offset_conv.weight")) << model;
    EXPECT_TRUE(params.contains("block2.conv1.weight")) << model;
    EXPECT_TRUE(params.contains("score_head.6.weight")) << model;
    EXPECT_TRUE(buffers.contains("block4.bn2.num_batches_tracked")) << model;
  }
}

// The maps as the released code forms them from Maps()'s inputs: the levels' 1x1 convs
// upsampled (corners aligned) and concatenated at full size, the score head on all of it,
// the concatenation L2-normalised; both cropped. -> {feature map [dim, H, W], scores [H, W]}.
std::pair<torch::Tensor, torch::Tensor> DenseReference(AlikedNet& net, const AlikedMaps& maps,
                                                       int64_t H, int64_t W) {
  namespace F = torch::nn::functional;
  const auto p = net->named_parameters();
  const auto nchw = [](const torch::Tensor& t) { return t.permute({0, 3, 1, 2}).contiguous(); };
  const int64_t PH = maps.x1.size(1), PW = maps.x1.size(2);
  std::vector<torch::Tensor> parts = {torch::selu(F::conv2d(nchw(maps.x1), p["conv1.weight"]))};
  for (const auto& level : maps.levels) {
    parts.push_back(F::interpolate(nchw(level), F::InterpolateFuncOptions()
                                                    .size(std::vector<int64_t>{PH, PW})
                                                    .mode(torch::kBilinear)
                                                    .align_corners(true)));
  }
  const auto x = torch::cat(parts, 1);
  auto s = torch::selu(F::conv2d(x, p["score_head.0.weight"]));
  for (const char* conv : {"score_head.2.weight", "score_head.4.weight"}) {
    s = torch::selu(F::conv2d(s, p[conv], F::Conv2dFuncOptions().padding(1)));
  }
  s = torch::sigmoid(F::conv2d(s, p["score_head.6.weight"], F::Conv2dFuncOptions().padding(1)));
  const auto crop = [&](const torch::Tensor& t) {
    return t[0].narrow(1, maps.top, H).narrow(2, maps.left, W);
  };
  const auto normalized = F::normalize(x, F::NormalizeFuncOptions().p(2).dim(1));
  return {crop(normalized), crop(s)[0]};
}

// Maps() never forms the dim-channel map: its score map and the map FeaturesAt reads at
// single pixels (repeated ones included) equal the dense formulation everywhere.
TEST(AlikedNet, SparseMapsEqualTheDenseFormulation) {
  torch::NoGradGuard no_grad;
  torch::manual_seed(0);
  AlikedNet net("aliked-n16");
  net->eval();
  const int64_t H = 75, W = 101;  // padded to 96 x 128, unevenly
  const auto images = torch::rand({2, 3, H, W});
  const AlikedMaps maps = net->Maps(images);
  ASSERT_EQ(maps.scores.sizes(), torch::IntArrayRef({2, H, W}));
  EXPECT_EQ(maps.top, 10);
  EXPECT_EQ(maps.left, 13);
  for (int64_t b = 0; b < 2; ++b) {
    AlikedMaps one = maps;
    one.x1 = maps.x1.narrow(0, b, 1);
    for (auto& level : one.levels) level = level.narrow(0, b, 1);
    const auto [features, scores] = DenseReference(net, one, H, W);
    EXPECT_LT(testing::MaxAbsDiff(maps.scores[b], scores), 1e-5) << b;
    const auto y = torch::arange(H).repeat_interleave(W), x = torch::arange(W).repeat({H});
    const auto at = net->FeaturesAt(maps, b, y, x);  // every pixel, in row order
    EXPECT_LT(testing::MaxAbsDiff(at, features.reshape({-1, H * W}).t()), 1e-5) << b;
    // A few pixels, repeated and out of order.
    const auto py = torch::tensor({74, 0, 74, 37}, torch::kLong),
               px = torch::tensor({100, 0, 100, 50}, torch::kLong);
    const auto some = net->FeaturesAt(maps, b, py, px);
    for (int i = 0; i < 4; ++i) {
      const auto want = features.select(1, py[i].item<int64_t>()).select(1, px[i].item<int64_t>());
      EXPECT_LT(testing::MaxAbsDiff(some[i], want), 1e-5) << b << " " << i;
    }
  }
}

TEST(AlikedFlops, EqualTheReleasedModulesConvolutionsCountedByHooks) {
  // Forward hooks on every Conv2d of LightGlue's ALIKED at 640x480 (2 FLOPs per
  // multiply-add), plus the deformable products and SDDH's agg_weights for 2048 keypoints.
  EXPECT_NEAR(aliked::ForwardFlops("aliked-n16", 640, 480, 2048), 8.452432896e9, 1e3);
  EXPECT_NEAR(aliked::ForwardFlops("aliked-t16", 640, 480, 2048), 2.635289088e9, 1e3);
}

TEST(AlikedDetector, RefusesWeightsOfAnotherVariantNamingTheTensor) {
  DetectorOptions options;
  options.name = "aliked";
  options.aliked_model = "aliked-n16";
  try {
    MakeDetector(options, LoadExtractorWeights(testing::DetectorData("aliked_t16.ckpt")));
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("aliked-n16 weights: tensor 'block1."), std::string::npos)
        << e.what();
  }
  DetectorOptions bad = options;
  bad.aliked_model = "aliked-x";
  EXPECT_THROW(bad.Check(), Error);
}

}  // namespace
}  // namespace srpose
