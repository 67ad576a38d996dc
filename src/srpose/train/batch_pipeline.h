// The trainer's batches, from a feature source to the device: the pairs of a step (the
// epoch's shard in order, a short last batch when not shuffled), collated, checked once on
// the host (PoseInput::checked), copied to the device on a side stream (CUDA) and, with
// prefetch, loaded on a background thread while the previous step runs.
#pragma once

#include <torch/types.h>

#include <functional>
#include <future>
#include <memory>
#include <vector>

#include "srpose/core/device_streams.h"
#include "srpose/core/worker_pool.h"
#include "srpose/model/options.h"
#include "srpose/train/collate.h"
#include "srpose/train/feature_source.h"

namespace srpose {

// What the model's input checks need (CheckPoseInput).
struct BatchChecks {
  int descriptor_dim = 0;
  bool object_task = false;
  bool need_image_size = false;
  static BatchChecks For(const ModelOptions& model, int descriptor_dim);
};

// Collated pairs on `device`: the CPU batch checked first, then copied (CUDA: through pinned
// memory, asynchronously on the calling thread's current stream).
PairBatch CheckedOnDevice(std::vector<PairFeatures> pairs, const BatchChecks& checks,
                          const torch::Device& device);

class BatchPipeline {
 public:
  using Shard = std::shared_ptr<const std::vector<size_t>>;
  // `source` and `loader` outlive the pipeline.
  BatchPipeline(const FeatureSource& source, WorkerPool* loader, const torch::Device& device,
                const BatchChecks& checks, int64_t batch_size, bool shuffle, bool prefetch);
  ~BatchPipeline();
  BatchPipeline(const BatchPipeline&) = delete;
  BatchPipeline& operator=(const BatchPipeline&) = delete;

  // Step `in_epoch`'s batch (loaded during the previous step when it could be), and, with
  // prefetch, the loading half of the next one of the epoch started on a background thread.
  // Sources give the same features for an index on any thread, and the half that runs
  // ahead never reads trained weights, so the batches are those of loading in line. With a
  // trainable detector the detection half runs here, in the caller (after its zero_grad).
  PairBatch Next(const Shard& shard, int64_t in_epoch, int64_t steps_per_epoch);

 private:
  // A batch as its loading half leaves it: collated and on the device, or (a detector the
  // step trains) the call that finishes it.
  struct Loaded {
    PairBatch batch;
    std::function<std::vector<PairFeatures>()> finish;
    StreamFence copied;  // the batch's copies to the device (CUDA: on a side stream)
  };
  Loaded Load(const std::vector<size_t>& shard, int64_t in_epoch) const;

  const FeatureSource& source_;
  WorkerPool* loader_;
  torch::Device device_;
  BatchChecks checks_;
  int64_t batch_size_;
  bool shuffle_, prefetch_;
  std::future<Loaded> pending_;  // the next batch, loading (joined before what it uses)
  int64_t pending_step_ = -1;
};

}  // namespace srpose
