#include "srpose/datasets/sampler.h"

#include <algorithm>
#include <random>

#include "srpose/core/error.h"
#include "srpose/datasets/pair.h"

namespace srpose {

EpochSampler::EpochSampler(std::vector<std::pair<size_t, size_t>> subsets, int samples_per_subset,
                           uint64_t seed, bool shuffle)
    : subsets_(std::move(subsets)),
      samples_per_subset_(shuffle ? samples_per_subset : 0),
      seed_(seed),
      shuffle_(shuffle) {
  SRPOSE_CHECK(samples_per_subset_ >= 0, "sampler: samples per subset must be >= 0 (got ",
               samples_per_subset_, ")");
  for (size_t s = 0; s < subsets_.size(); ++s) {
    SRPOSE_CHECK(subsets_[s].first < subsets_[s].second, "sampler: subset ", s, " [",
                 subsets_[s].first, ", ", subsets_[s].second, ") is empty");
  }
}

EpochSampler::EpochSampler(const PairDataset& dataset, uint64_t seed)
    : EpochSampler(dataset.Subsets(), dataset.SamplesPerSubset(), seed) {}

size_t EpochSampler::EpochLength() const {
  if (samples_per_subset_ > 0) return subsets_.size() * static_cast<size_t>(samples_per_subset_);
  size_t n = 0;
  for (const auto& [begin, end] : subsets_) n += end - begin;
  return n;
}

std::vector<size_t> EpochSampler::Epoch(int64_t epoch) const {
  std::seed_seq seq{static_cast<uint32_t>(seed_), static_cast<uint32_t>(seed_ >> 32),
                    static_cast<uint32_t>(epoch), static_cast<uint32_t>(epoch >> 32)};
  std::mt19937_64 rng(seq);
  std::vector<size_t> indices;
  indices.reserve(EpochLength());
  for (const auto& [begin, end] : subsets_) {
    if (samples_per_subset_ == 0) {
      for (size_t i = begin; i < end; ++i) indices.push_back(i);
      continue;
    }
    std::uniform_int_distribution<size_t> draw(begin, end - 1);
    for (int k = 0; k < samples_per_subset_; ++k) indices.push_back(draw(rng));
  }
  if (shuffle_) std::shuffle(indices.begin(), indices.end(), rng);
  return indices;
}

std::vector<size_t> EpochSampler::Shard(int64_t epoch, int rank, int world_size) const {
  SRPOSE_CHECK(world_size >= 1 && rank >= 0 && rank < world_size, "sampler: rank ", rank,
               " is not in [0, world_size ", world_size, ")");
  const std::vector<size_t> all = Epoch(epoch);
  std::vector<size_t> shard;
  for (size_t i = static_cast<size_t>(rank); i < all.size(); i += world_size) {
    shard.push_back(all[i]);
  }
  return shard;
}

}  // namespace srpose
