// SuperPoint: parity with the released implementation through `srpose detect`, the NMS and
// descriptor-sampling rules of docs/MODEL.md, the weight converters, and the trainable
// (end to end) detector's gradients.
#include "srpose/features/superpoint.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <opencv2/imgcodecs.hpp>

#include "srpose/core/config.h"
#include "srpose/core/error.h"
#include "srpose/core/npz.h"
#include "srpose/core/precision.h"
#include "srpose/features/conv_gemm.h"
#include "srpose/features/detector.h"
#include "srpose/features/trainable_superpoint.h"
#include "testing/testing.h"

namespace srpose {
namespace {

// One converted parity checkpoint per test binary (the converter takes a few seconds).
class SuperPointReference : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new std::string(testing::TempDir());
    std::string out;
    ASSERT_EQ(testing::ConvertParityCheckpoint(Checkpoint(), &out), 0) << out;
  }
  static std::string Checkpoint() { return *dir_ + "/parity.ckpt"; }
  static std::string* dir_;
};
std::string* SuperPointReference::dir_ = nullptr;

using KeypointKey = std::pair<int, int>;

std::map<KeypointKey, int64_t> IndexByPosition(const torch::Tensor& keypoints) {
  std::map<KeypointKey, int64_t> index;
  for (int64_t i = 0; i < keypoints.size(0); ++i) {
    const KeypointKey key(static_cast<int>(std::lround(keypoints[i][0].item<double>())),
                          static_cast<int>(std::lround(keypoints[i][1].item<double>())));
    EXPECT_TRUE(index.emplace(key, i).second)
        << "duplicate keypoint " << key.first << "," << key.second;
  }
  return index;
}

// Same keypoint set; scores and descriptors compared keypoint by keypoint.
void ExpectSameFeatures(const NpzArrays& got, const NpzArrays& want, double score_tol,
                        double desc_tol) {
  const auto kp = ToTensor(got.at("keypoints"), "keypoints");
  const auto ref_kp = ToTensor(want.at("keypoints"), "keypoints").to(torch::kFloat32);
  ASSERT_EQ(kp.sizes(), ref_kp.sizes());
  const auto index = IndexByPosition(ref_kp);
  const auto scores = ToTensor(got.at("scores"), "s"),
             ref_scores = ToTensor(want.at("scores"), "s");
  const auto desc = ToTensor(got.at("descriptors"), "d");
  const auto ref_desc = ToTensor(want.at("descriptors"), "d");
  double worst_score = 0, worst_desc = 0;
  for (int64_t i = 0; i < kp.size(0); ++i) {
    EXPECT_EQ(kp[i][0].item<float>(), std::round(kp[i][0].item<float>())) << "integer pixels";
    const KeypointKey key(std::lround(kp[i][0].item<double>()),
                          std::lround(kp[i][1].item<double>()));
    const auto it = index.find(key);
    ASSERT_NE(it, index.end()) << "keypoint " << key.first << "," << key.second
                               << " is not in the reference";
    worst_score = std::max(worst_score, testing::MaxAbsDiff(scores[i], ref_scores[it->second]));
    worst_desc = std::max(worst_desc, testing::MaxAbsDiff(desc[i], ref_desc[it->second]));
  }
  EXPECT_LT(worst_score, score_tol);
  EXPECT_LT(worst_desc, desc_tol);
  std::printf("parity: %lld keypoints, max score diff %.3g, max descriptor diff %.3g\n",
              static_cast<long long>(kp.size(0)), worst_score, worst_desc);
}

TEST_F(SuperPointReference, DetectCliReproducesTheReleasedDetector) {
  const std::string out_path = *dir_ + "/feats.npz";
  std::string out;
  ASSERT_EQ(testing::RunCommand(testing::SrposeBinary() + " detect --checkpoint " + Checkpoint() +
                                    " --image " + testing::DataPath("superpoint_small_input.png") +
                                    " --resize none --max-keypoints 512 --threshold 0 --threads 2"
                                    " --out " +
                                    out_path,
                                &out),
            0)
      << out;
  const NpzArrays got = ReadNpz(out_path);
  const NpzArrays want = ReadNpz(testing::DataPath("superpoint_small_io.npz"));
  ASSERT_EQ(got.size(), 3u);
  EXPECT_EQ(got.at("descriptors").shape, (std::vector<int64_t>{512, 256}));
  ExpectSameFeatures(got, want, 1e-5, 1e-4);
}

TEST_F(SuperPointReference, FloatImageGivesTheSameFeaturesAsThePng) {
  // The fixture's `image` is png / 255 as float: the float path must agree with the 8-bit one.
  const NpzArrays ref = ReadNpz(testing::DataPath("superpoint_small_io.npz"));
  const auto image = ToTensor(ref.at("image"), "image").to(torch::kFloat32).contiguous();
  const int64_t H = image.size(-2), W = image.size(-1);
  cv::Mat as_float(H, W, CV_32F);
  std::memcpy(as_float.data, image.data_ptr<float>(), H * W * sizeof(float));
  DetectorOptions options;
  options.resize = "none";
  options.max_keypoints = 512;
  const auto detector = MakeDetector(options, LoadExtractorWeights(Checkpoint()));
  const Features f = detector->DetectOne(as_float);
  NpzArrays got = {{"keypoints", FromTensor(f.keypoints)},
                   {"scores", FromTensor(f.scores)},
                   {"descriptors", FromTensor(f.descriptors)}};
  ExpectSameFeatures(got, ref, 1e-5, 1e-4);
  EXPECT_EQ(f.width, W);
  EXPECT_EQ(f.height, H);
}

// Both float32 CPU convolution paths (detector.cpu_conv), whichever auto picks on this CPU.
TEST_F(SuperPointReference, BothCpuConvolutionPathsReproduceTheReleasedDetector) {
  const NpzArrays ref = ReadNpz(testing::DataPath("superpoint_small_io.npz"));
  const cv::Mat png =
      cv::imread(testing::DataPath("superpoint_small_input.png"), cv::IMREAD_UNCHANGED);
  for (const char* conv : {"gemm", "libtorch"}) {
    if (std::string(conv) == "gemm" && !features::HasGemmConvolutions()) continue;  // LibTorch 2.11
    SCOPED_TRACE(conv);
    DetectorOptions options;
    options.resize = "none";
    options.max_keypoints = 512;
    options.cpu_conv = conv;
    const Features f = MakeDetector(options, LoadExtractorWeights(Checkpoint()))->DetectOne(png);
    const NpzArrays got = {{"keypoints", FromTensor(f.keypoints)},
                           {"scores", FromTensor(f.scores)},
                           {"descriptors", FromTensor(f.descriptors)}};
    ExpectSameFeatures(got, ref, 1e-5, 1e-4);
  }
}

// detector.precision bf16 against the released fp32 keypoints: the share of bf16 keypoints
// within 1 px of a released one, and the cosine of their descriptors, printed; the bounds
// sit below what this fixture measured (see the printed line).
TEST_F(SuperPointReference, Bf16KeepsMostKeypointsAndTheirDescriptors) {
  const NpzArrays ref = ReadNpz(testing::DataPath("superpoint_small_io.npz"));
  const cv::Mat png =
      cv::imread(testing::DataPath("superpoint_small_input.png"), cv::IMREAD_UNCHANGED);
  DetectorOptions options;
  options.resize = "none";
  options.max_keypoints = 512;
  options.precision = "bf16";
  SRPOSE_BF16_OR_SKIP(MakeDetector(options, LoadExtractorWeights(Checkpoint())));
  const Features f = MakeDetector(options, LoadExtractorWeights(Checkpoint()))->DetectOne(png);
  const auto want_k = ToTensor(ref.at("keypoints"), "keypoints").to(torch::kFloat32);
  const auto want_d = ToTensor(ref.at("descriptors"), "descriptors").to(torch::kFloat32);
  const auto distance = torch::cdist(f.keypoints, want_k);  // [N, M] pixels
  const auto [nearest, index] = distance.min(1);
  const auto matched = nearest <= 1.0;
  const double share = matched.to(torch::kFloat64).mean().item<double>();
  const auto cosine = (f.descriptors * want_d.index_select(0, index)).sum(1).masked_select(matched);
  const double mean_cos = cosine.mean().item<double>();
  std::printf(
      "bf16 SuperPoint: %lld of %lld keypoints within 1 px of fp32 (%.1f%%), descriptor "
      "cosine mean %.4f, min %.4f\n",
      static_cast<long long>(matched.sum().item<int64_t>()),
      static_cast<long long>(f.keypoints.size(0)), 100 * share, mean_cos,
      cosine.min().item<double>());
  EXPECT_EQ(f.keypoints.size(0), want_k.size(0));
  EXPECT_GT(share, 0.9);
  EXPECT_GT(mean_cos, 0.99);
}

TEST_F(SuperPointReference, ConvertSuperPointRoundTripsTheOriginalLayout) {
  // superpoint_v1.pth is a plain state dict without prefix: build one from the parity
  // weights, convert it, and get the same tensors back.
  const std::string pth = *dir_ + "/superpoint_v1.pth", out_path = *dir_ + "/sp.ckpt";
  std::string out;
  ASSERT_EQ(testing::RunCommand("/usr/bin/python3 -c \"import torch; torch.save(torch.load('" +
                                    Checkpoint() + "')['extractor'], '" + pth + "')\"",
                                &out),
            0)
      << out;
  ASSERT_EQ(testing::RunCommand("/usr/bin/python3 " + testing::SourceDir() +
                                    "/scripts/convert_superpoint.py " + pth + " " + out_path,
                                &out),
            0)
      << out;
  const TensorMap want = LoadExtractorWeights(Checkpoint());
  const TensorMap got = LoadExtractorWeights(out_path);
  ASSERT_EQ(got.size(), 24u);
  ASSERT_EQ(want.size(), 24u);
  for (const auto& [name, tensor] : want) {
    ASSERT_TRUE(got.count(name)) << name;
    EXPECT_TRUE(torch::equal(got.at(name), tensor)) << name;
  }
  EXPECT_EQ(features::HashTensors(got), features::HashTensors(want));
}

TEST_F(SuperPointReference, ConvertSuperPointRefusesAWrongShape) {
  const std::string pth = *dir_ + "/bad.pth";
  std::string out;
  ASSERT_EQ(
      testing::RunCommand("/usr/bin/python3 -c \"import torch; d = torch.load('" + Checkpoint() +
                              "')['extractor']; d['convPb.weight'] = "
                              "torch.zeros(64, 256, 1, 1); torch.save(d, '" +
                              pth + "')\"",
                          &out),
      0)
      << out;
  EXPECT_EQ(
      testing::RunCommand("/usr/bin/python3 " + testing::SourceDir() +
                              "/scripts/convert_superpoint.py " + pth + " " + *dir_ + "/x.ckpt",
                          &out),
      1);
  EXPECT_NE(out.find("convPb.weight has shape (64, 256, 1, 1), expected (65, 256, 1, 1)"),
            std::string::npos)
      << out;
}

TEST(LoadExtractorWeights, RefusesFilesWithoutWeights) {
  const std::string dir = testing::TempDir();
  std::ofstream(dir + "/junk.ckpt") << "not a zip";
  try {
    LoadExtractorWeights(dir + "/junk.ckpt");
    FAIL() << "no error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("junk.ckpt: not a readable srpose checkpoint"),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW(LoadExtractorWeights(dir + "/missing.ckpt"), Error);
}

TEST(LoadExtractorWeights, RefusesAPickleThatWouldRunCodeNamingTheGlobal) {
  // torch.save of extractor weights one of which is subprocess.Popen(["touch", MARKER]).
  const std::string dir = testing::TempDir();
  std::string out;
  const std::string python =
      "import subprocess, torch\n"
      "class Evil:\n"
      "  def __reduce__(self): return (subprocess.Popen, (['touch', '" +
      dir +
      "/MARKER'],))\n"
      "torch.save({'format': 'srpose', 'extractor': {'conv1a.weight': "
      "torch.zeros(2), 'conv1a.bias': Evil()}}, '" +
      dir + "/evil.ckpt')";
  ASSERT_EQ(testing::RunCommand("/usr/bin/python3 -c \"" + python + "\"", &out), 0) << out;
  try {
    LoadExtractorWeights(dir + "/evil.ckpt");
    FAIL() << "accepted";
  } catch (const Error& e) {
    // Named as the file spells it: protocol 2 writes subprocess.Popen by its Python 2 name.
    EXPECT_EQ(std::string(e.what()), dir + "/evil.ckpt: refused pickle global commands.Popen");
  }
  EXPECT_FALSE(std::filesystem::exists(dir + "/MARKER"));
}

TEST(SuperPointNms, KeepsTheLargerOfTwoCloseMaximaAndBothOfTwoFarOnes) {
  auto close = torch::zeros({1, 32, 32});
  close[0][10][10] = 0.9;
  close[0][10][13] = 0.5;  // 3 pixels away: inside radius 4
  auto kept = superpoint::SimpleNms(close, 4);
  EXPECT_EQ(kept.gt(0).sum().item<int64_t>(), 1);
  EXPECT_FLOAT_EQ(kept[0][10][10].item<float>(), 0.9f);

  auto far = torch::zeros({1, 32, 32});
  far[0][10][10] = 0.9;
  far[0][10][20] = 0.5;  // 10 pixels away
  kept = superpoint::SimpleNms(far, 4);
  EXPECT_EQ(kept.gt(0).sum().item<int64_t>(), 2);
  EXPECT_FLOAT_EQ(kept[0][10][20].item<float>(), 0.5f);
}

// The CPU loops equal the tensor-operation form exactly, on plateaus and ties (scores in
// eighths), maps narrower than the window, continuous scores and a batch.
TEST(SuperPointNms, CpuLoopsEqualTheTensorOperations) {
  torch::manual_seed(3);
  const std::vector<std::vector<int64_t>> shapes = {{2, 37, 53}, {1, 3, 2}, {1, 1, 9}, {3, 64, 48}};
  for (const auto& shape : shapes) {
    for (int radius : {1, 2, 4}) {
      const auto ties = torch::randint(0, 8, shape).to(torch::kFloat32) / 8;
      const auto smooth = torch::rand(shape);
      for (const auto& s : {ties, smooth}) {
        const auto fast = superpoint::SimpleNms(s, radius);
        EXPECT_TRUE(torch::equal(fast, superpoint::SimpleNmsOps(s, radius)))
            << shape << " radius " << radius;
        EXPECT_GT(fast.gt(0).sum().item<int64_t>(), 0);
      }
    }
  }
}

TEST(SuperPointNms, NoKeptPointHasALargerKeptPointWithinTheRadius) {
  // Round 0 keeps window maxima; later rounds only add points outside the radius of kept
  // ones that are maxima of the remaining scores: so kept points never crowd a larger one.
  auto s = torch::rand({1, 40, 40});
  const auto kept = superpoint::SimpleNms(s, 2);
  EXPECT_GT(kept.gt(0).sum().item<int64_t>(), 0);
  // A kept point never has a larger kept point within the radius.
  const auto k = kept[0];
  for (int y = 0; y < 40; ++y) {
    for (int x = 0; x < 40; ++x) {
      const float v = k[y][x].item<float>();
      if (v == 0) continue;
      for (int dy = -2; dy <= 2; ++dy) {
        for (int dx = -2; dx <= 2; ++dx) {
          const int yy = y + dy, xx = x + dx;
          if ((dx || dy) && yy >= 0 && yy < 40 && xx >= 0 && xx < 40) {
            EXPECT_LT(k[yy][xx].item<float>(), v) << y << "," << x;
          }
        }
      }
    }
  }
}

TEST(SuperPointSampling, CellCornersSampleTheFirstAndLastCells) {
  // With the released normalisation (x - 4 + 0.5) / (8 w - 4 - 0.5), pixel 3.5 maps to
  // the first descriptor cell and pixel 8 w - 1 to the last one, exactly.
  const int64_t h = 5, w = 7;
  const auto map = torch::randn({256, h, w});
  const auto keypoints = torch::tensor({3.5f, 3.5f, 8.0f * w - 1, 8.0f * h - 1}).view({2, 2});
  const auto d = superpoint::SampleDescriptors(keypoints, map);
  ASSERT_EQ(d.sizes(), torch::IntArrayRef({2, 256}));
  const auto first = map.select(1, 0).select(1, 0), last = map.select(1, h - 1).select(1, w - 1);
  EXPECT_LT(testing::MaxAbsDiff(d[0], first / first.norm()), 1e-6);
  EXPECT_LT(testing::MaxAbsDiff(d[1], last / last.norm()), 1e-6);
}

TEST(SuperPointSelect, HonoursBorderThresholdAndTopK) {
  auto s = torch::rand({48, 64}) * 0.5;
  DetectorOptions options;
  options.border = 4;
  options.threshold = 0.25;
  options.max_keypoints = 20;
  const auto [kp, scores] = superpoint::SelectKeypoints(s, options);
  ASSERT_EQ(kp.size(0), 20);
  for (int64_t i = 0; i < kp.size(0); ++i) {
    const float x = kp[i][0].item<float>(), y = kp[i][1].item<float>();
    EXPECT_GE(x, 4);
    EXPECT_LT(x, 64 - 4);
    EXPECT_GE(y, 4);
    EXPECT_LT(y, 48 - 4);
    EXPECT_FLOAT_EQ(scores[i].item<float>(),
                    s[static_cast<int>(y)][static_cast<int>(x)].item<float>());
    if (i) {
      EXPECT_GE(scores[i - 1].item<float>(), scores[i].item<float>());
    }
  }
  // The 20 best of the interior, nothing better left out.
  const auto interior = s.narrow(0, 4, 40).narrow(1, 4, 56).flatten();
  EXPECT_FLOAT_EQ(scores[19].item<float>(), std::get<0>(interior.topk(20))[19].item<float>());
}

// Seeded default-initialised weights (the conv init of LibTorch), as the 24 named tensors.
TensorMap RandomSuperPointWeights() {
  SuperPointNet net;
  TensorMap weights;
  for (const auto& item : net->named_parameters(true)) weights[item.key()] = item.value().detach();
  return weights;
}

// A smooth random 64 x 48 gray image (bilinear upsampling of 8 x 6 noise), CV_32F in [0, 1].
cv::Mat TinyImage() {
  const auto small = torch::rand({1, 1, 6, 8});
  const auto image =
      torch::nn::functional::interpolate(small, torch::nn::functional::InterpolateFuncOptions()
                                                    .size(std::vector<int64_t>{48, 64})
                                                    .mode(torch::kBilinear)
                                                    .align_corners(false))
          .contiguous();
  cv::Mat out(48, 64, CV_32F);
  std::memcpy(out.data, image.data_ptr<float>(), 48 * 64 * sizeof(float));
  return out;
}

DetectorOptions TinyOptions(const std::string& trainable) {
  DetectorOptions o;
  o.resize = "none";
  o.max_keypoints = 24;
  o.trainable = trainable;
  return o;
}

// Backpropagates a random linear function of view 0's descriptors; returns the detector.
std::unique_ptr<TrainableSuperPoint> BackpropThroughDescriptors(const std::string& trainable) {
  const TensorMap weights = RandomSuperPointWeights();
  auto sp = std::make_unique<TrainableSuperPoint>(TinyOptions(trainable), weights);
  const cv::Mat a = TinyImage(), b = TinyImage();
  const auto f = sp->Detect({a, b}, {a.size(), b.size()});
  EXPECT_GT(f[0].size(), 0);
  EXPECT_EQ(f[0].descriptors.requires_grad(), trainable != "none");
  if (trainable != "none")
    (f[0].descriptors * torch::randn_like(f[0].descriptors)).sum().backward();
  return sp;
}

bool HasGradient(const torch::Tensor& p) {
  return p.grad().defined() && p.grad().abs().sum().item<double>() > 0;
}

TEST(TrainableSuperPoint, DescriptorHeadGradientsReachConvDaAndConvDbOnly) {
  const auto sp = BackpropThroughDescriptors("descriptor_head");
  int trained = 0;
  for (const auto& item : sp->net()->named_parameters(true)) {
    const bool head = item.key().rfind("convD", 0) == 0;
    EXPECT_EQ(item.value().requires_grad(), head) << item.key();
    EXPECT_EQ(HasGradient(item.value()), head) << item.key();
    trained += head;
  }
  EXPECT_EQ(trained, 4);
  EXPECT_EQ(sp->TrainableParameters().size(), 4u);
}

TEST(TrainableSuperPoint, AllTrainsTheEncoderTooButNotTheScoreHead) {
  const auto sp = BackpropThroughDescriptors("all");
  for (const auto& item : sp->net()->named_parameters(true)) {
    const bool scores = item.key().rfind("convP", 0) == 0;
    EXPECT_EQ(HasGradient(item.value()), !scores) << item.key();
  }
  EXPECT_EQ(sp->TrainableParameters().size(), 20u);
}

TEST(TrainableSuperPoint, NoneTrainsNothingAndMatchesTheFrozenDetector) {
  const auto sp = BackpropThroughDescriptors("none");
  EXPECT_TRUE(sp->TrainableParameters().empty());
  const auto frozen = MakeDetector(TinyOptions("none"), sp->Weights());
  const cv::Mat image = TinyImage();
  const Features want = frozen->DetectOne(image);
  const Features got = sp->Detect({image}, {image.size()}).front();
  ASSERT_GT(want.size(), 0);
  EXPECT_TRUE(torch::equal(got.keypoints, want.keypoints));
  EXPECT_TRUE(torch::equal(got.scores, want.scores));
  EXPECT_LT(testing::MaxAbsDiff(got.descriptors, want.descriptors), 1e-6);
}

TEST(TrainableSuperPoint, DescriptorGradientMatchesFiniteDifferencesInDoublePrecision) {
  TrainableSuperPoint sp(TinyOptions("descriptor_head"), RandomSuperPointWeights());
  sp.net()->to(torch::kFloat64);
  const cv::Mat gray = TinyImage();
  const auto image = torch::from_blob(gray.data, {1, 1, gray.rows, gray.cols}, torch::kFloat32)
                         .to(torch::kFloat64);
  const auto descriptors = [&] { return sp.DetectTensor(image).front().descriptors; };
  const auto weight = torch::randn_like(descriptors().detach());
  const auto loss = [&] { return (descriptors() * weight).sum(); };
  loss().backward();
  const double eps = 1e-6;
  for (const char* name : {"convDb.weight", "convDb.bias", "convDa.weight"}) {
    auto p = sp.net()->named_parameters(true)[name];
    const auto flat_grad = p.grad().view({-1});
    for (int k = 0; k < 5; ++k) {
      const int64_t i = torch::randint(p.numel(), {1}).item<int64_t>();
      torch::NoGradGuard no_grad;
      auto entry = p.view({-1})[i];
      entry += eps;
      const double up = loss().item<double>();
      entry -= 2 * eps;
      const double down = loss().item<double>();
      entry += eps;
      const double numeric = (up - down) / (2 * eps), analytic = flat_grad[i].item<double>();
      EXPECT_NEAR(analytic, numeric, 1e-6 * std::max(1.0, std::abs(numeric)))
          << name << "[" << i << "]";
    }
  }
}

TEST(TrainableSuperPoint, RefusesDetectorsWithoutWeights) {
  DetectorOptions o = TinyOptions("descriptor_head");
  o.name = "sift";
  try {
    o.Check();
    FAIL() << "sift with trainable accepted";
  } catch (const ConfigError& e) {
    EXPECT_EQ(e.key(), "trainable");
    EXPECT_NE(std::string(e.what()).find("needs detector.name superpoint"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace srpose
