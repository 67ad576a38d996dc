// train/job.h: which device a run's detector takes, and that a run detects its pairs only
// when a batch needs them (no up-front pass over the split before the rendezvous).
#include "srpose/train/job.h"

#include <gtest/gtest.h>

#include <filesystem>

#include "srpose/core/error.h"
#include "testing/dataset_fixtures.h"
#include "testing/testing.h"

namespace srpose {
namespace {

namespace fs = std::filesystem;

DistributedOptions Ranks(int world, int rank) {
  DistributedOptions d;
  d.world_size = world;
  d.rank = rank;
  d.local_rank = rank;
  return d;
}

TEST(RunDetectorOptions, UnsetFollowsTheTrainersDeviceAndCudaIsTheRanksGpu) {
  DetectorOptions detector;  // device unset
  EXPECT_EQ(RunDetectorOptions(detector, "cpu", Ranks(1, 0)).device, "cpu");
  EXPECT_EQ(RunDetectorOptions(detector, "cuda:1", Ranks(2, 1)).device, "cuda:1");
  detector.device = "cuda";
  EXPECT_EQ(RunDetectorOptions(detector, "cuda:1", Ranks(2, 1)).device, "cuda:1");
  detector.device = "cpu";  // a frozen detector may stay on the CPU: its features move
  EXPECT_EQ(RunDetectorOptions(detector, "cuda:1", Ranks(2, 1)).device, "cpu");
}

TEST(RunDetectorOptions, TrainableDetectorOnAnotherDeviceIsRefused) {
  DetectorOptions detector;
  detector.trainable = "descriptor_head";
  EXPECT_EQ(RunDetectorOptions(detector, "cuda", Ranks(1, 0)).device, "cuda");
  detector.device = "cuda:0";
  EXPECT_EQ(RunDetectorOptions(detector, "cuda", Ranks(1, 0)).device, "cuda:0");
  detector.device = "cpu";
  const std::string error =
      testing::ErrorOf([&] { RunDetectorOptions(detector, "cuda:1", Ranks(2, 1)); });
  EXPECT_NE(error.find("detector.device cpu differs from trainer.device cuda:1"), std::string::npos)
      << error;
}

size_t Files(const std::string& dir) {
  size_t n = 0;
  if (!fs::exists(dir)) return 0;
  for (const auto& entry : fs::recursive_directory_iterator(dir)) n += entry.is_regular_file();
  return n;
}

// One step of batch 1 (and the prefetched next batch) detects at most 2 pairs of the 8:
// the feature cache fills lazily.
TEST(RunTrainJob, DetectsOnlyThePairsItsBatchesNeed) {
  const std::string dir = testing::TempDir(), root = testing::WriteMatterportPairs(dir, 8);
  const std::string cache = dir + "/cache";
  std::string out;
  const int status = testing::RunCommand(
      testing::SrposeBinary() + " train --no-progress --threads 1 --out " + dir + "/run" +
          " --set data.name=matterport data.root=" + root +
          " data.augment=false detector.name=sift detector.max_keypoints=64 detector.resize=none"
          " model.n_layers=1 model.num_heads=2 model.d_model=16 trainer.batch_size=1"
          " trainer.epochs=1 trainer.max_steps=1 trainer.workers=1 cache_dir=" +
          cache,
      &out);
  ASSERT_EQ(status, 0) << out;
  EXPECT_GE(Files(cache), 2u) << out;
  EXPECT_LE(Files(cache), 4u) << out;  // 16 images in the split
}

}  // namespace
}  // namespace srpose
