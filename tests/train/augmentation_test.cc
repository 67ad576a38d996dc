// Training augmentation on a tiny Matterport fixture: a training pair's pixels change from
// epoch to epoch with data.augment on and stay the stored ones with it off, and a resumed
// run sees the pixels (so the features and losses) of the uninterrupted run.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "srpose/features/detector.h"
#include "srpose/features/options.h"
#include "srpose/train/feature_source.h"
#include "testing/dataset_fixtures.h"
#include "testing/testing.h"

namespace srpose {
namespace {

constexpr int kPairs = 4;

std::string WriteMatterport(const std::string& dir) {
  return testing::WriteMatterportPairs(dir, kPairs);
}

DataOptions Matterport(const std::string& root, bool augment) {
  DataOptions o;
  o.name = "matterport";
  o.root = root;
  o.augment = augment;
  return o;
}

bool SamePixels(const cv::Mat& a, const cv::Mat& b) {
  return a.size() == b.size() && a.type() == b.type() && cv::norm(a, b, cv::NORM_INF) == 0;
}

TEST(TrainingAugmentation, PixelsDependOnSeedEpochAndPairOnly) {
  const std::string root = WriteMatterport(testing::TempDir());
  const PairSample sample = MakeDataset(Matterport(root, true), "train")->Get(0);
  ASSERT_TRUE(sample.augment);
  const AugmentOptions options;
  const cv::Mat stored = LoadViewImage(sample.view0);
  const auto image = [&](int64_t epoch, int which) {
    return AugmentedViewImage(which == 0 ? sample.view0 : sample.view1, options, 7, epoch, 0,
                              which);
  };
  // Some transform fires for this (seed, pair) in epochs 0 and 1 (fixed draws).
  EXPECT_FALSE(SamePixels(image(0, 0), stored) &&
               SamePixels(image(0, 1), LoadViewImage(sample.view1)));
  EXPECT_FALSE(SamePixels(image(0, 0), image(1, 0)) && SamePixels(image(0, 1), image(1, 1)));
  EXPECT_TRUE(SamePixels(image(3, 0), image(3, 0)));  // what a resume recomputes
  EXPECT_TRUE(SamePixels(image(3, 1), image(3, 1)));
  EXPECT_TRUE(SamePixels(LoadViewImage(sample.view0), stored));  // the stored image is untouched
}

TEST(TrainingAugmentation, FeatureSourceDetectsEachEpochsPixelsOnlyWhenOn) {
  const std::string dir = testing::TempDir(), root = WriteMatterport(dir);
  DetectorOptions d;
  d.name = "sift";
  d.max_keypoints = 64;
  d.resize = "none";
  const auto detector = MakeDetector(d, {});
  for (const bool augment : {true, false}) {
    const auto source =
        MakeFeatureSource(Matterport(root, augment), "train", detector.get(), dir + "/cache");
    const PairFeatures before = source->Get(1);  // no epoch started: the stored pixels
    source->StartEpoch(0, 0);
    const PairFeatures epoch0 = source->Get(1);
    source->StartEpoch(0, 1);
    const PairFeatures epoch1 = source->Get(1);
    const auto same = [](const PairFeatures& a, const PairFeatures& b) {
      const auto equal = [](const torch::Tensor& x, const torch::Tensor& y) {
        return x.sizes() == y.sizes() && torch::equal(x, y);
      };
      return equal(a.keypoints0, b.keypoints0) && equal(a.keypoints1, b.keypoints1) &&
             equal(a.descriptors0, b.descriptors0) && equal(a.descriptors1, b.descriptors1);
    };
    EXPECT_EQ(same(epoch0, epoch1), !augment) << "augment " << augment;
    EXPECT_EQ(same(before, epoch0), !augment) << "augment " << augment;
    source->StartEpoch(0, 0);
    EXPECT_TRUE(same(source->Get(1), epoch0)) << "augment " << augment;
  }
}

// metrics.csv's train rows without pairs_per_s (a timing).
std::vector<std::string> TrainRows(const std::string& run) {
  std::ifstream in(run + "/metrics.csv");
  std::vector<std::string> rows;
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("train,", 0) != 0) continue;
    std::stringstream cells(line);
    std::string cell, row;
    for (int column = 0; std::getline(cells, cell, ','); ++column) {
      if (column != 12) row += cell + ",";
    }
    rows.push_back(row);
  }
  return rows;
}

TEST(TrainingAugmentation, ResumedRunSeesTheUninterruptedPixels) {
  const std::string dir = testing::TempDir(), root = WriteMatterport(dir);
  const std::string common =
      " --no-progress --threads 1 --set data.name=matterport data.root=" + root +
      " detector.name=sift detector.max_keypoints=64 detector.resize=none model.n_layers=1"
      " model.num_heads=2 model.d_model=16 trainer.batch_size=2 trainer.epochs=3"
      " trainer.log_every=1 trainer.workers=1 cache_dir=" +
      dir + "/cache";
  const auto train = [&](const std::string& where, const std::string& settings) {
    std::string out;
    EXPECT_EQ(
        testing::RunCommand(testing::SrposeBinary() + " train" + where + common + settings, &out),
        0)
        << out;
  };
  train(" --out " + dir + "/full", "");
  train(" --out " + dir + "/parts", " trainer.max_steps=3");  // stops inside epoch 1
  train(" --resume " + dir + "/parts", " trainer.max_steps=0");
  train(" --out " + dir + "/off", " data.augment=false");
  const auto full = TrainRows(dir + "/full");
  ASSERT_EQ(full.size(), 6u);
  EXPECT_EQ(TrainRows(dir + "/parts"), full);
  EXPECT_NE(TrainRows(dir + "/off"), full);  // the augmented pixels reached training
}

}  // namespace
}  // namespace srpose
