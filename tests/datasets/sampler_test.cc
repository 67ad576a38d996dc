#include "srpose/datasets/sampler.h"

#include <gtest/gtest.h>

#include <algorithm>

#include "srpose/datasets/common.h"
#include "testing/dataset_fixtures.h"

namespace srpose {
namespace {

const std::vector<std::pair<size_t, size_t>> kSubsets = {{0, 3}, {3, 10}, {10, 11}};

TEST(EpochSampler, DrawsPerSubsetWithReplacement) {
  const EpochSampler sampler(kSubsets, 50, 7);
  const auto epoch = sampler.Epoch(0);
  ASSERT_EQ(epoch.size(), 150u);
  EXPECT_EQ(sampler.EpochLength(), 150u);
  std::vector<int> per_subset(3, 0);
  for (const size_t i : epoch) {
    ASSERT_LT(i, 11u);
    per_subset[i < 3 ? 0 : (i < 10 ? 1 : 2)]++;
  }
  EXPECT_EQ(per_subset, (std::vector<int>{50, 50, 50}));
  // With replacement: the one-pair subset is drawn 50 times; the 3-pair subset repeats.
  EXPECT_EQ(std::count(epoch.begin(), epoch.end(), 10u), 50);
  // Shuffled: the draws of the three subsets are interleaved, not in concatenation order.
  EXPECT_FALSE(std::is_sorted(epoch.begin(), epoch.end()));
}

TEST(EpochSampler, DeterministicFromSeedAndEpoch) {
  const EpochSampler a(kSubsets, 20, 1), b(kSubsets, 20, 1), c(kSubsets, 20, 2);
  EXPECT_EQ(a.Epoch(3), b.Epoch(3));
  EXPECT_NE(a.Epoch(3), c.Epoch(3));
  EXPECT_NE(a.Epoch(3), a.Epoch(4));
}

TEST(EpochSampler, ZeroDrawsIsAShuffleOfEveryIndex) {
  const EpochSampler sampler(kSubsets, 0, 5);
  auto epoch = sampler.Epoch(0);
  ASSERT_EQ(epoch.size(), 11u);
  EXPECT_FALSE(std::is_sorted(epoch.begin(), epoch.end()));
  std::sort(epoch.begin(), epoch.end());
  for (size_t i = 0; i < epoch.size(); ++i) EXPECT_EQ(epoch[i], i);
}

TEST(EpochSampler, ShardsAreDisjointAndCover) {
  const EpochSampler sampler(kSubsets, 0, 9);  // 11 distinct indices: 11 = 4 + 4 + 3
  const auto all = sampler.Epoch(2);
  std::vector<size_t> joined;
  size_t largest = 0, smallest = all.size();
  for (int rank = 0; rank < 3; ++rank) {
    const auto shard = sampler.Shard(2, rank, 3);
    largest = std::max(largest, shard.size());
    smallest = std::min(smallest, shard.size());
    joined.insert(joined.end(), shard.begin(), shard.end());
  }
  EXPECT_LE(largest - smallest, 1u);
  ASSERT_EQ(joined.size(), all.size());
  std::sort(joined.begin(), joined.end());
  EXPECT_EQ(std::adjacent_find(joined.begin(), joined.end()), joined.end()) << "overlap";
  auto sorted = all;
  std::sort(sorted.begin(), sorted.end());
  EXPECT_EQ(joined, sorted);
  EXPECT_EQ(sampler.Shard(2, 0, 1), all);
  EXPECT_THROW(sampler.Shard(2, 3, 3), Error);
}

TEST(EpochSampler, RefusesEmptySubsets) {
  EXPECT_THROW(EpochSampler({{0, 2}, {2, 2}}, 10, 0), Error);
}

TEST(EpochSampler, UsesTheDatasetSubsets) {
  std::vector<PairSample> samples(6);
  const data::VectorDataset dataset(samples, {{0, 2}, {2, 6}}, 7);
  const EpochSampler sampler(dataset, 0);
  EXPECT_EQ(sampler.Epoch(0).size(), 14u);
}

// trainer.shuffle false: every index once, in order, whatever the subsets' draws say.
TEST(EpochSampler, WithoutShuffleEveryEpochIsTheIndicesInOrder) {
  const EpochSampler sampler({{0, 3}, {3, 7}}, /*samples_per_subset=*/10, /*seed=*/5,
                             /*shuffle=*/false);
  EXPECT_EQ(sampler.EpochLength(), 7u);
  const std::vector<size_t> in_order = {0, 1, 2, 3, 4, 5, 6};
  EXPECT_EQ(sampler.Epoch(0), in_order);
  EXPECT_EQ(sampler.Epoch(3), in_order);
  EXPECT_EQ(sampler.Shard(1, 1, 2), (std::vector<size_t>{1, 3, 5}));
}

}  // namespace
}  // namespace srpose
