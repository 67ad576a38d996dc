// The training epoch sampler of docs/DATA.md 1.4.
//
// With samples_per_subset N > 0: for every subset [begin, end) in concatenation order, N
// indices are drawn uniformly WITH replacement from that range; all draws are concatenated
// and shuffled once. Epoch length = subsets x N. With N = 0 the epoch is one shuffle of
// every index (Matterport, custom data). Draws come from std::mt19937_64 seeded with
// (seed, epoch), so an epoch is reproducible on its own (resuming needs no stream state).
//
// With shuffle off (trainer.shuffle: false) the epoch is every index in order, each once,
// whatever samples_per_subset says: the released training's order for a fixed dataset.
//
// Distributed training: rank r of W takes positions r, r + W, r + 2W, ... of the shuffled
// epoch, so the shards are disjoint and together cover the epoch; their sizes differ by at
// most one.
#pragma once

#include <cstddef>
#include <cstdint>
#include <utility>
#include <vector>

namespace srpose {

class PairDataset;

class EpochSampler {
 public:
  EpochSampler(std::vector<std::pair<size_t, size_t>> subsets, int samples_per_subset,
               uint64_t seed, bool shuffle = true);
  // The dataset's own subsets and draws per subset.
  EpochSampler(const PairDataset& dataset, uint64_t seed);

  // The whole epoch (all ranks), then this rank's shard of it.
  std::vector<size_t> Epoch(int64_t epoch) const;
  std::vector<size_t> Shard(int64_t epoch, int rank, int world_size) const;
  size_t EpochLength() const;

 private:
  std::vector<std::pair<size_t, size_t>> subsets_;
  int samples_per_subset_;
  uint64_t seed_;
  bool shuffle_;
};

}  // namespace srpose
