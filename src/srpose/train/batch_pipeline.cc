#include "srpose/train/batch_pipeline.h"

#include "srpose/model/pose_input.h"
#include "srpose/model/srpose_model.h"

namespace srpose {
namespace {

std::vector<torch::Tensor*> BatchTensors(PairBatch& batch) {
  std::vector<torch::Tensor*> tensors = PoseInputTensors(batch.input);
  tensors.push_back(&batch.rotation);
  tensors.push_back(&batch.translation);
  return tensors;
}

// A batch whose copies ran on another stream, made ready for this thread's stream.
PairBatch Ready(PairBatch batch, const StreamFence& fence) {
  std::vector<torch::Tensor> tensors;
  for (torch::Tensor* t : BatchTensors(batch)) tensors.push_back(*t);
  fence.WaitOnCurrentStream(tensors);
  return batch;
}

}  // namespace

BatchChecks BatchChecks::For(const ModelOptions& model, int descriptor_dim) {
  return {descriptor_dim, model.object_task(), !model.intrinsic_calibration};
}

PairBatch CheckedOnDevice(std::vector<PairFeatures> pairs, const BatchChecks& checks,
                          const torch::Device& device) {
  PairBatch batch = Collate(std::move(pairs));
  // On the host the checks cost no wait for the device; a batch a trainable detector made
  // on the device is left to forward's checks.
  if (batch.input.keypoints0.defined() && batch.input.keypoints0.device().is_cpu()) {
    CheckPoseInput(batch.input, checks.descriptor_dim, checks.object_task, checks.need_image_size);
    batch.input.checked = true;
  }
  for (torch::Tensor* t : BatchTensors(batch)) *t = CopyToDevice(*t, device);
  return batch;
}

BatchPipeline::BatchPipeline(const FeatureSource& source, WorkerPool* loader,
                             const torch::Device& device, const BatchChecks& checks,
                             int64_t batch_size, bool shuffle, bool prefetch)
    : source_(source),
      loader_(loader),
      device_(device),
      checks_(checks),
      batch_size_(batch_size),
      shuffle_(shuffle),
      prefetch_(prefetch) {}

BatchPipeline::~BatchPipeline() {
  if (pending_.valid()) pending_.wait();
}

BatchPipeline::Loaded BatchPipeline::Load(const std::vector<size_t>& shard,
                                          int64_t in_epoch) const {
  std::vector<size_t> indices;
  for (int64_t k = 0; k < batch_size_; ++k) {
    const auto at = static_cast<size_t>(in_epoch * batch_size_ + k);
    if (!shuffle_ && at >= shard.size()) break;  // the epoch's short last batch
    indices.push_back(shard[at % shard.size()]);
  }
  FeatureSource::Prepared prepared = source_.Prepare(indices, loader_, device_.is_cuda());
  if (prepared.finish) return {PairBatch{}, std::move(prepared.finish), {}};
  const SideStream copies(device_);  // not queued behind the running step's kernels
  PairBatch batch = CheckedOnDevice(std::move(prepared.features), checks_, device_);
  return {std::move(batch), {}, copies.Fence()};
}

PairBatch BatchPipeline::Next(const Shard& shard, int64_t in_epoch, int64_t steps_per_epoch) {
  Loaded loaded =
      pending_.valid() && pending_step_ == in_epoch ? pending_.get() : Load(*shard, in_epoch);
  if (prefetch_ && in_epoch + 1 < steps_per_epoch) {
    pending_step_ = in_epoch + 1;
    pending_ = std::async(std::launch::async,
                          [this, shard, in_epoch] { return Load(*shard, in_epoch + 1); });
  }
  if (!loaded.finish) return Ready(std::move(loaded.batch), loaded.copied);
  return CheckedOnDevice(loaded.finish(), checks_, device_);
}

}  // namespace srpose
