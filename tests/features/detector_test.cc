// Detectors: resizing and the scale back to original pixels, image types, refusals,
// degenerate images, SIFT / ORB descriptors, batching, and timings per 640x480 image.
#include "srpose/features/detector.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <chrono>
#include <fstream>
#include <functional>
#include <opencv2/core/utility.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <set>

#include "srpose/core/config.h"
#include "srpose/core/error.h"
#include "srpose/core/precision.h"
#include "srpose/core/runtime.h"
#include "srpose/features/opencv_detectors.h"
#include "srpose/features/superpoint.h"
#include "testing/testing.h"

namespace srpose {
namespace {

// A 200x150 crop of the 320x240 fixture: enough texture, and cheap on two cores.
cv::Mat ReferenceImage() {
  return ReadImage(testing::DataPath("superpoint_small_input.png"))(cv::Rect(60, 45, 200, 150))
      .clone();
}

// SuperPoint with seeded random weights: the geometry rules do not depend on the values.
TensorMap RandomSuperPointWeights() {
  torch::manual_seed(7);
  SuperPointNet net;
  TensorMap weights;
  for (const auto& item : net->named_parameters()) weights[item.key()] = item.value().detach();
  return weights;
}

// The networks' weights: random SuperPoint, the parity fixtures' DISK and ALIKED ones.
TensorMap WeightsFor(const std::string& name) {
  if (name == "superpoint") return RandomSuperPointWeights();
  if (name == "disk" || name == "aliked") {
    return LoadExtractorWeights(testing::SourceDir() + "/tests/data/detectors/" +
                                (name == "disk" ? "disk.ckpt" : "aliked_n16.ckpt"));
  }
  return {};
}

std::unique_ptr<Detector> Make(const std::string& name, const std::string& resize,
                               int max_keypoints = 512) {
  DetectorOptions options;
  options.name = name;
  options.resize = resize;
  options.max_keypoints = max_keypoints;
  return MakeDetector(options, WeightsFor(name));
}

std::string ErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "(no error)";
}

class EveryDetector : public ::testing::TestWithParam<std::string> {
 protected:
};

TEST_P(EveryDetector, DetectingOnAResizedCopyEqualsResizingFirstThenScalingBack) {
  // resize 240x180 on a 200x150 image is cv::resize then detection, with keypoints * 5/6
  // (= 200 / 240 = 150 / 180): compare with detecting on that resized image as it is.
  const cv::Mat small = ReferenceImage();
  cv::Mat big;
  cv::resize(small, big, cv::Size(240, 180), 0, 0, cv::INTER_LINEAR);
  const Features a = Make(GetParam(), "240x180")->DetectOne(small);
  const Features b = Make(GetParam(), "none")->DetectOne(big);
  ASSERT_GT(a.size(), 20);
  ASSERT_EQ(a.size(), b.size());
  EXPECT_TRUE(torch::equal(a.keypoints, b.keypoints * (200.0f / 240.0f)));
  EXPECT_TRUE(torch::equal(a.descriptors, b.descriptors));
  EXPECT_EQ(a.width, 200);
  EXPECT_EQ(a.height, 150);
  EXPECT_EQ(b.width, 240);
}

TEST_P(EveryDetector, AnUpscaledImageGivesKeypointsTwiceAsFarFromTheOrigin) {
  // Detection at 200x150 on both the image and its 2x copy: the copy's keypoints are the
  // detection-frame ones times exactly 2, and most land near twice the original ones.
  const cv::Mat small = ReferenceImage();
  cv::Mat big;
  cv::resize(small, big, cv::Size(400, 300), 0, 0, cv::INTER_CUBIC);
  const auto detector = Make(GetParam(), "200x150", 200);
  const Features a = detector->DetectOne(small);
  const Features b = detector->DetectOne(big);
  ASSERT_GT(b.size(), 20);
  // SIFT, ORB and ALIKED are sub-pixel; SuperPoint and DISK detect on the pixel grid
  const double grid = GetParam() == "superpoint" || GetParam() == "disk" ? 0.0 : 1e-3;
  int near = 0;
  for (int64_t i = 0; i < b.size(); ++i) {
    const auto p = b.keypoints[i];
    if (grid == 0) {
      EXPECT_EQ(std::fmod(p[0].item<float>(), 2.0f), 0.0f) << "not a 2-pixel grid";
    }
    const auto d = (a.keypoints * 2 - p).norm(2, 1).min().item<double>();
    near += d <= 4.0;  // two detection pixels
  }
  EXPECT_GT(near, 0.5 * b.size()) << near << " of " << b.size();
  const double ratio =
      (b.keypoints.norm(2, 1).mean() / a.keypoints.norm(2, 1).mean()).item<double>();
  EXPECT_NEAR(ratio, 2.0, 0.1);
}

TEST_P(EveryDetector, AFlatImageHasNoKeypoints) {
  const auto detector = Make(GetParam(), "640x480");
  for (const cv::Mat& flat : {cv::Mat(300, 200, CV_8UC1, cv::Scalar(128)),
                              cv::Mat(100, 100, CV_16UC3, cv::Scalar(9000, 9000, 9000))}) {
    const Features f = detector->DetectOne(flat);
    EXPECT_EQ(f.size(), 0);
    EXPECT_EQ(f.keypoints.sizes(), torch::IntArrayRef({0, 2}));
    EXPECT_EQ(f.scores.sizes(), torch::IntArrayRef({0}));
    EXPECT_EQ(f.descriptors.sizes(), torch::IntArrayRef({0, detector->descriptor_dim()}));
    EXPECT_EQ(f.width, flat.cols);
  }
}

TEST_P(EveryDetector, RefusesEmptyTinyAndOddImagesWithOneMessage) {
  const auto detector = Make(GetParam(), "640x480");
  EXPECT_NE(ErrorOf([&] { detector->DetectOne(cv::Mat()); }).find("image 0: empty image"),
            std::string::npos);
  const cv::Mat tiny(7, 7, CV_8UC1, cv::Scalar(0));
  EXPECT_NE(
      ErrorOf([&] { detector->DetectOne(tiny); }).find("7x7; the detectors need at least 8x8"),
      std::string::npos);
  const cv::Mat one(1, 1, CV_8UC3, cv::Scalar(1, 2, 3));
  EXPECT_NE(ErrorOf([&] {
              detector->Detect({ReferenceImage(), one});
            }).find("image 1: image is 1x1"),
            std::string::npos);
  const cv::Mat two_channels(20, 20, CV_8UC2, cv::Scalar(0, 0));
  EXPECT_NE(ErrorOf([&] { detector->DetectOne(two_channels); }).find("2 channels"),
            std::string::npos);
  const cv::Mat doubles(20, 20, CV_64FC1, cv::Scalar(0));
  EXPECT_NE(ErrorOf([&] { detector->DetectOne(doubles); }).find("unsupported pixel depth"),
            std::string::npos);
}

// Keypoint positions as a set (scores tie, so the order may differ between equal runs).
std::set<std::pair<float, float>> PositionSet(const Features& f) {
  std::set<std::pair<float, float>> out;
  for (int64_t i = 0; i < f.size(); ++i) {
    out.emplace(f.keypoints[i][0].item<float>(), f.keypoints[i][1].item<float>());
  }
  return out;
}

// Fraction of b's distinct positions that a also has (SIFT repeats a position with
// several orientations, hence distinct).
double CommonPositions(const Features& a, const Features& b) {
  const auto sa = PositionSet(a), sb = PositionSet(b);
  int64_t n = 0;
  for (const auto& p : sb) n += sa.count(p);
  return sb.empty() ? 1.0 : static_cast<double>(n) / sb.size();
}

// Fraction of b's keypoints with one of a within `tolerance` px (exact distances).
double NearPositions(const Features& a, const Features& b, double tolerance) {
  if (b.size() == 0 || a.size() == 0) return b.size() == 0 ? 1.0 : 0.0;
  const auto distance = torch::cdist(b.keypoints.to(torch::kFloat64),
                                     a.keypoints.to(torch::kFloat64), 2.0, /*no matmul=*/2);
  return (std::get<0>(distance.min(1)) <= tolerance).to(torch::kFloat64).mean().item<double>();
}

TEST_P(EveryDetector, GrayBgrBgraAnd16BitAgree) {
  const cv::Mat gray = ReferenceImage();
  cv::Mat bgr, bgra, wide;
  cv::cvtColor(gray, bgr, cv::COLOR_GRAY2BGR);
  cv::cvtColor(gray, bgra, cv::COLOR_GRAY2BGRA);
  gray.convertTo(wide, CV_16U, 257);
  const auto detector = Make(GetParam(), "none", 300);
  const Features want = detector->DetectOne(gray);
  for (const cv::Mat& image : {bgr, bgra, wide}) {
    const Features got = detector->DetectOne(image);
    ASSERT_EQ(got.size(), want.size());
    // Grey from BGR is 0.299 g + 0.587 g + 0.114 g = g up to float rounding.
    EXPECT_GE(CommonPositions(got, want), 0.95) << "channels " << image.channels();
    EXPECT_LT(testing::MaxAbsDiff(got.scores, want.scores), 1e-4);
  }
}

TEST_P(EveryDetector, OutputIsInsideTheImageCappedAndInTheDetectorsOrder) {
  const auto detector = Make(GetParam(), "none", 100);
  const cv::Mat image = ReferenceImage();
  const Features f = detector->DetectOne(image);
  ASSERT_GT(f.size(), 0);
  EXPECT_LE(f.size(), 100);
  EXPECT_EQ(f.descriptors.size(1), detector->descriptor_dim());
  EXPECT_TRUE(torch::isfinite(f.descriptors).all().item<bool>());
  const auto x = f.keypoints.select(1, 0), y = f.keypoints.select(1, 1);
  EXPECT_TRUE((x >= 0).all().item<bool>() && (x <= image.cols - 1).all().item<bool>());
  EXPECT_TRUE((y >= 0).all().item<bool>() && (y <= image.rows - 1).all().item<bool>());
  if (f.size() < 2 || GetParam() == "aliked") return;  // ALIKED: by its integer maxima's scores
  if (GetParam() == "disk") {                          // kornia's raster order
    const auto key = y * image.cols + x;
    EXPECT_TRUE((key.slice(0, 1) > key.slice(0, 0, -1)).all().item<bool>());
  } else {
    EXPECT_TRUE((f.scores.slice(0, 0, -1) >= f.scores.slice(0, 1)).all().item<bool>());
  }
}

TEST_P(EveryDetector, ABatchEqualsOneImageAtATime) {
  const cv::Mat a = ReferenceImage();
  cv::Mat b;
  cv::flip(a, b, 1);
  const auto detector = Make(GetParam(), "none", 200);
  const auto batch = detector->Detect({a, b});
  ASSERT_EQ(batch.size(), 2u);
  for (int i = 0; i < 2; ++i) {
    const Features one = detector->DetectOne(i ? b : a);
    ASSERT_EQ(batch[i].size(), one.size());
    EXPECT_LT(testing::MaxAbsDiff(batch[i].scores, one.scores), 1e-5);
    // ALIKED's soft-argmax positions move by float rounding when convolved as a batch.
    EXPECT_GE(GetParam() == "aliked" ? NearPositions(batch[i], one, 1e-3)
                                     : CommonPositions(batch[i], one),
              0.98);
  }
}

TEST_P(EveryDetector, FingerprintFollowsTheOptions) {
  const auto a = Make(GetParam(), "640x480", 100), b = Make(GetParam(), "640x480", 101);
  EXPECT_EQ(a->fingerprint(), Make(GetParam(), "640x480", 100)->fingerprint());
  EXPECT_NE(a->fingerprint(), b->fingerprint());
}

INSTANTIATE_TEST_SUITE_P(Detectors, EveryDetector,
                         ::testing::Values("superpoint", "sift", "orb", "disk", "aliked"));

TEST(Sift, RootSiftRowsAreNonNegativeUnitVectors) {
  DetectorOptions options;
  options.name = "sift";
  options.root_sift = true;
  const Features f = MakeDetector(options, {})->DetectOne(ReferenceImage());
  ASSERT_GT(f.size(), 20);
  EXPECT_EQ(f.descriptors.size(1), 128);
  EXPECT_TRUE((f.descriptors >= 0).all().item<bool>());
  EXPECT_LT(testing::MaxAbsDiff(f.descriptors.norm(2, 1), torch::ones({f.size()})), 1e-5);
  options.root_sift = false;
  const Features raw = MakeDetector(options, {})->DetectOne(ReferenceImage());
  ASSERT_EQ(raw.size(), f.size());
  EXPECT_LT(testing::MaxAbsDiff(features::RootSift(raw.descriptors), f.descriptors), 1e-6);
}

// OpenCV searches the scale space in parallel and gathers per-thread keypoint lists, and
// the top k cut falls among tied responses: neither may change what is kept.
TEST(OpenCvDetectors, TwiceAndUnderOneAndTwoThreadsGiveIdenticalFeatures) {
  const cv::Mat image = ReadImage(testing::DataPath("superpoint_small_input.png"));
  const int threads = cv::getNumThreads();
  for (const char* name : {"sift", "orb"}) {
    SCOPED_TRACE(name);
    const auto detector = Make(name, "none", 150);
    cv::setNumThreads(1);
    const Features one = detector->DetectOne(image);
    cv::setNumThreads(2);
    for (int run = 0; run < 2; ++run) {
      const Features two = detector->DetectOne(image);
      ASSERT_GT(two.size(), 100);
      EXPECT_TRUE(torch::equal(one.keypoints, two.keypoints));
      EXPECT_TRUE(torch::equal(one.scores, two.scores));
      EXPECT_TRUE(torch::equal(one.descriptors, two.descriptors));
    }
  }
  cv::setNumThreads(threads);
}

// A patch repeated at integer offsets: its copies' keypoints have bit-identical responses.
cv::Mat TiledImage() {
  const cv::Mat patch = ReferenceImage()(cv::Rect(40, 30, 48, 48)).clone();
  cv::Mat image;
  cv::repeat(patch, 3, 4, image);
  return image;
}

// At tied responses the kept keypoints are the first by position, so a smaller top k is
// a prefix of a larger one (OpenCV's partial sort leaves the tied ones in any order).
TEST(Sift, TopKIsAPrefixOfALargerTopKAtTiedResponses) {
  const cv::Mat image = TiledImage();
  DetectorOptions options;
  options.name = "sift";
  options.resize = "none";
  options.border = 0;  // OpenCV's top k comes before the border rule: keep every keypoint
  options.max_keypoints = 4000;
  const Features all = MakeDetector(options, {})->DetectOne(image);
  ASSERT_GT(all.size(), 40);
  const auto score_at = all.scores.accessor<float, 1>();
  int tied = 0;
  for (int64_t k = 1; k < all.size(); ++k) {
    if (score_at[k] != score_at[k - 1]) continue;
    ++tied;
    options.max_keypoints = static_cast<int>(k);
    const Features top = MakeDetector(options, {})->DetectOne(image);
    ASSERT_EQ(top.size(), k);
    EXPECT_TRUE(torch::equal(top.keypoints, all.keypoints.slice(0, 0, k))) << "top " << k;
    EXPECT_TRUE(torch::equal(top.descriptors, all.descriptors.slice(0, 0, k))) << "top " << k;
    if (tied == 5) break;
  }
  EXPECT_EQ(tied, 5);
}

TEST(Orb, BitsUnpackLeastSignificantFirstToPlusMinusOneSixteenth) {
  auto bytes = torch::zeros({1, 32}, torch::kUInt8);
  bytes[0][0] = 5;     // bits 0 and 2
  bytes[0][31] = 128;  // bit 7 of the last byte
  const auto d = features::UnpackOrbBits(bytes);
  ASSERT_EQ(d.sizes(), torch::IntArrayRef({1, 256}));
  const float p = 1.0f / 16, m = -1.0f / 16;
  EXPECT_EQ(d[0][0].item<float>(), p);
  EXPECT_EQ(d[0][1].item<float>(), m);
  EXPECT_EQ(d[0][2].item<float>(), p);
  EXPECT_EQ(d[0][255].item<float>(), p);
  EXPECT_EQ(d[0][254].item<float>(), m);
  EXPECT_NEAR(d.norm().item<float>(), 1.0f, 1e-6);
}

TEST(DetectorOptions, RefusesBadValuesNamingTheKey) {
  DetectorOptions o;
  o.resize = "640x";
  EXPECT_NE(ErrorOf([&] { o.Check(); }).find("resize"), std::string::npos);
  o = DetectorOptions();
  o.max_keypoints = 0;
  EXPECT_NE(ErrorOf([&] { MakeDetector(o, RandomSuperPointWeights()); }).find("max_keypoints"),
            std::string::npos);
  EXPECT_NE(ErrorOf([&] { MakeDetector(DetectorOptions(), {}); }).find("superpoint: no weights"),
            std::string::npos);
  TensorMap wrong = RandomSuperPointWeights();
  wrong["convPb.bias"] = torch::zeros({64});
  EXPECT_NE(
      ErrorOf([&] { MakeDetector(DetectorOptions(), wrong); }).find("'convPb.bias' has shape"),
      std::string::npos);
}

TEST(ReadImage, RefusesMissingEmptyAndCorruptFiles) {
  const std::string dir = testing::TempDir();
  EXPECT_NE(ErrorOf([&] { ReadImage(dir + "/none.png"); }).find("none.png: no such image file"),
            std::string::npos);
  std::ofstream(dir + "/empty.png").close();
  EXPECT_NE(ErrorOf([&] { ReadImage(dir + "/empty.png"); }).find("empty image file"),
            std::string::npos);
  std::ofstream(dir + "/bad.png") << "\x89PNG\r\n garbage";
  EXPECT_NE(ErrorOf([&] { ReadImage(dir + "/bad.png"); }).find("cannot decode image"),
            std::string::npos);
}

// A feature cache filled by a CUDA detector under TF32 is not the one of an IEEE run: the
// precision in force is part of the fingerprint on CUDA, and only there.
TEST(DeviceFingerprint, RecordsTheCudaFloat32PrecisionOnCudaOnly) {
  const torch::Device cuda(torch::kCUDA, 0);
  std::string tf32, ieee, cpu_tf32;
  {
    const ScopedMatmulPrecision scope(Precision::kTf32, cuda);
    tf32 = DeviceFingerprint("superpoint\n", cuda);
    cpu_tf32 = DeviceFingerprint("superpoint\n", torch::kCPU);
  }
  {
    const ScopedMatmulPrecision scope(Precision::kFp32, cuda);
    ieee = DeviceFingerprint("superpoint\n", cuda);
  }
  EXPECT_EQ(tf32, "superpoint\ncuda_float32: matmul tf32, conv tf32\n");
  EXPECT_EQ(ieee, "superpoint\ncuda_float32: matmul ieee, conv ieee\n");
  EXPECT_EQ(cpu_tf32, "superpoint\n");
}

}  // namespace
}  // namespace srpose
