// FeatureCache: hits return what was stored, every staleness source invalidates, a damaged
// entry is recomputed, and the log shows what a hit saves.
#include "srpose/features/cache.h"

#include <gtest/gtest.h>
#include <torch/torch.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <thread>

#include "srpose/core/config.h"
#include "srpose/core/error.h"
#include "srpose/core/file_io.h"
#include "srpose/core/npz.h"
#include "srpose/features/superpoint.h"
#include "testing/testing.h"

namespace srpose {
namespace {

namespace fs = std::filesystem;

TensorMap RandomSuperPointWeights() {
  torch::manual_seed(11);
  SuperPointNet net;
  TensorMap weights;
  for (const auto& item : net->named_parameters()) weights[item.key()] = item.value().detach();
  return weights;
}

// Detection on the 320x240 fixture as it is (resize none), except where said.
std::unique_ptr<Detector> MakeSuperPoint(int max_keypoints = 256,
                                         const std::string& resize = "none") {
  DetectorOptions options;
  options.max_keypoints = max_keypoints;
  options.resize = resize;
  return MakeDetector(options, RandomSuperPointWeights());
}

bool SameFeatures(const Features& a, const Features& b) {
  return torch::equal(a.keypoints, b.keypoints) && torch::equal(a.scores, b.scores) &&
         torch::equal(a.descriptors, b.descriptors) && a.width == b.width && a.height == b.height;
}

class FeatureCacheTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = testing::TempDir();
    image_ = dir_ + "/image.png";
    fs::copy_file(testing::DataPath("superpoint_small_input.png"), image_);
  }
  // A loader that counts how often the cache had to decode the image.
  FeatureCache::ImageLoader CountingLoader() {
    return [this](const std::string& path) {
      ++loads_;
      return ReadImage(path);
    };
  }
  std::string dir_, image_;
  std::atomic<int> loads_{0};
};

TEST_F(FeatureCacheTest, AHitReturnsTheSameTensorsWithoutDetecting) {
  const auto detector = MakeSuperPoint();
  FeatureCache cache(dir_ + "/cache", *detector);
  const Features first = cache.GetOrCompute(image_, CountingLoader());
  const Features second = cache.GetOrCompute(image_, CountingLoader());
  EXPECT_EQ(loads_, 1);
  EXPECT_TRUE(SameFeatures(first, second));
  EXPECT_TRUE(SameFeatures(first, detector->DetectOne(ReadImage(image_))));
  EXPECT_EQ(cache.stats().hits, 1);
  EXPECT_EQ(cache.stats().misses, 1);
  // A second cache object on the same folder (a new process) hits too.
  FeatureCache again(dir_ + "/cache", *detector);
  EXPECT_TRUE(SameFeatures(first, again.GetOrCompute(image_, CountingLoader())));
  EXPECT_EQ(loads_, 1);
}

TEST_F(FeatureCacheTest, ChangingAnOptionOrTheWeightsMisses) {
  const auto a = MakeSuperPoint(256), b = MakeSuperPoint(128);
  FeatureCache cache_a(dir_ + "/cache", *a), cache_b(dir_ + "/cache", *b);
  EXPECT_NE(cache_a.EntryPath(image_), cache_b.EntryPath(image_));
  cache_a.GetOrCompute(image_, CountingLoader());
  const Features fb = cache_b.GetOrCompute(image_, CountingLoader());
  EXPECT_EQ(loads_, 2);
  EXPECT_EQ(fb.size(), 128);

  TensorMap other = RandomSuperPointWeights();
  other["convDb.bias"] = other["convDb.bias"] + 1e-3;
  DetectorOptions options;
  options.max_keypoints = 256;
  options.resize = "none";
  const auto c = MakeDetector(options, other);
  EXPECT_NE(FeatureCache(dir_ + "/cache", *c).EntryPath(image_), cache_a.EntryPath(image_));
}

TEST_F(FeatureCacheTest, TouchingOrReplacingTheImageRecomputes) {
  const auto detector = MakeSuperPoint();
  FeatureCache cache(dir_ + "/cache", *detector);
  const Features before = cache.GetOrCompute(image_, CountingLoader());
  fs::last_write_time(image_, fs::last_write_time(image_) + std::chrono::seconds(5));
  const Features touched = cache.GetOrCompute(image_, CountingLoader());
  EXPECT_EQ(loads_, 2);
  EXPECT_EQ(cache.stats().stale, 1);
  EXPECT_TRUE(SameFeatures(before, touched));  // same pixels, recomputed all the same

  cv::Mat flipped;
  cv::flip(ReadImage(image_), flipped, 1);
  cv::imwrite(image_, flipped);
  const Features after = cache.GetOrCompute(image_, CountingLoader());
  EXPECT_EQ(loads_, 3);
  EXPECT_TRUE(SameFeatures(after, detector->DetectOne(flipped)));
  EXPECT_FALSE(SameFeatures(after, before));
}

TEST_F(FeatureCacheTest, ATruncatedOrForgedEntryIsRecomputedNotTrusted) {
  const auto detector = MakeSuperPoint();
  FeatureCache cache(dir_ + "/cache", *detector);
  const Features want = cache.GetOrCompute(image_, CountingLoader());
  const std::string entry = cache.EntryPath(image_);
  const std::string bytes = ReadFile(entry);
  for (size_t cut : {size_t{0}, size_t{10}, bytes.size() / 2, bytes.size() - 1}) {
    WriteFileAtomic(entry, bytes.substr(0, cut));
    EXPECT_TRUE(SameFeatures(cache.GetOrCompute(image_, CountingLoader()), want)) << cut;
    EXPECT_EQ(ReadFile(entry), bytes) << "entry rewritten";
  }
  EXPECT_EQ(cache.stats().corrupt, 4);
  // A well-formed npz with the right key but wrong shapes is refused too.
  NpzArrays forged = ReadNpz(entry);
  forged["descriptors"] = FromTensor(torch::zeros({want.size(), 3}));
  WriteNpz(entry, forged);
  EXPECT_TRUE(SameFeatures(cache.GetOrCompute(image_, CountingLoader()), want));
  EXPECT_EQ(cache.stats().corrupt, 5);
  EXPECT_EQ(loads_, 6);
}

TEST_F(FeatureCacheTest, AMissingImageIsAnError) {
  const auto detector = MakeSuperPoint();
  FeatureCache cache(dir_ + "/cache", *detector);
  EXPECT_THROW(cache.GetOrCompute(dir_ + "/nope.png"), Error);
}

TEST_F(FeatureCacheTest, ConcurrentLookupsAgree) {
  const auto detector = MakeSuperPoint();
  FeatureCache cache(dir_ + "/cache", *detector);
  Features a, b;
  std::thread t1([&] { a = cache.GetOrCompute(image_); });
  std::thread t2([&] { b = cache.GetOrCompute(image_); });
  t1.join();
  t2.join();
  EXPECT_TRUE(SameFeatures(a, b));
  EXPECT_TRUE(SameFeatures(a, cache.GetOrCompute(image_)));
}

TEST_F(FeatureCacheTest, RepeatedLookupsAreHitsEqualToTheMiss) {
  // (What a hit saves is measured by `srpose bench --what cache`, not asserted here.)
  const auto detector = MakeSuperPoint(512, "none");
  FeatureCache cache(dir_ + "/cache", *detector);
  const Features miss = cache.GetOrCompute(image_);
  for (int i = 0; i < 3; ++i) EXPECT_TRUE(SameFeatures(cache.GetOrCompute(image_), miss));
  const FeatureCacheStats s = cache.stats();
  EXPECT_EQ(s.hits, 3);
  EXPECT_EQ(s.misses, 1);
}

}  // namespace
}  // namespace srpose
