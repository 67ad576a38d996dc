// Where training and validation features come from: per-pair keypoints and descriptors
// (already detected, usually through the feature cache) with K, sizes and ground truth.
#pragma once

#include <atomic>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <utility>
#include <vector>

#include "srpose/core/worker_pool.h"
#include "srpose/train/collate.h"
#include "srpose/train/synthetic_keypoints.h"

namespace srpose {

class FeatureSource {
 public:
  virtual ~FeatureSource() = default;
  virtual size_t Size() const = 0;
  // Thread-safe; the same index always yields the same features.
  virtual PairFeatures Get(size_t index) const = 0;
  virtual std::vector<std::pair<size_t, size_t>> Subsets() const { return {{0, Size()}}; }
  // Draws per subset per epoch (docs/DATA.md 1.4); 0 = one shuffle of every pair.
  virtual int SamplesPerSubset() const { return 0; }
  virtual int descriptor_dim() const = 0;
  // Pairs `indices` in order, fetched on `workers` (default: Get per pair; null: inline).
  virtual std::vector<PairFeatures> GetBatch(const std::vector<size_t>& indices,
                                             WorkerPool* workers) const;
  // GetBatch in two halves, so that a trainer can run the first ahead of the step: the
  // loading half does all that does not depend on trained weights (`pin`: its tensors in
  // pinned memory, for asynchronous copies to a GPU); `finish`, when set, is the rest
  // (detection by a detector the step trains). Default: everything in the loading half.
  struct Prepared {
    std::vector<PairFeatures> features;
    std::function<std::vector<PairFeatures>()> finish;
  };
  virtual Prepared Prepare(const std::vector<size_t>& indices, WorkerPool* workers,
                           bool /*pin*/) const {
    return {GetBatch(indices, workers), {}};
  }
  // Called by the trainer before each epoch: pairs marked for augmentation get that epoch's
  // pixels from then on (sources of images; the others have nothing to augment).
  virtual void StartEpoch(uint64_t /*seed*/, int64_t /*epoch*/) const {}
};

class SyntheticKeypointSource : public FeatureSource {
 public:
  SyntheticKeypointSource(SyntheticKeypointOptions options, std::string split);
  size_t Size() const override;
  PairFeatures Get(size_t index) const override;
  int descriptor_dim() const override { return options_.descriptor_dim; }

 private:
  SyntheticKeypointOptions options_;
  std::string split_;
};

// Pairs that carry their own features (data.name features: PairView::keypoints and
// descriptors), read when asked for; no detector.
class GivenFeatureSource : public FeatureSource {
 public:
  explicit GivenFeatureSource(std::unique_ptr<PairDataset> dataset);
  size_t Size() const override { return dataset_->Size(); }
  PairFeatures Get(size_t index) const override;
  int descriptor_dim() const override { return descriptor_dim_; }

 private:
  std::unique_ptr<PairDataset> dataset_;
  int descriptor_dim_;
};

// Fetches pairs `indices` on `workers` (null: on the calling thread), in order.
std::vector<PairFeatures> FetchPairs(const FeatureSource& source,
                                     const std::vector<size_t>& indices, WorkerPool* workers);

}  // namespace srpose

#include "srpose/datasets/options.h"
#include "srpose/datasets/pair.h"
#include "srpose/features/cache.h"
#include "srpose/features/detector.h"
#include "srpose/features/trainable_superpoint.h"

namespace srpose {

// The pixels of view `which` (0, 1) of training pair `pair` in epoch `epoch` of a run
// seeded with `seed`: the image through AugmentImage, from a generator seeded by these four
// numbers alone, so that neither the loading thread, the batch nor a resume changes them.
cv::Mat AugmentedViewImage(const PairView& view, const AugmentOptions& options, uint64_t seed,
                           int64_t epoch, size_t pair, int which);

// The training augmentation of a source's pairs (PairSample::augment: Matterport and
// map-free training pairs, DataOptions::augment). No pair is augmented before the first
// Start(): validation sees the stored images (and their feature cache).
class EpochAugmentation {
 public:
  explicit EpochAugmentation(const AugmentOptions& options) : options_(options) {}
  void Start(uint64_t seed, int64_t epoch) {
    seed_ = seed;
    epoch_ = epoch;
  }
  bool Applies(const PairSample& sample) const { return sample.augment && epoch_ >= 0; }
  cv::Mat Image(const PairSample& sample, size_t pair, int which) const {
    return AugmentedViewImage(which == 0 ? sample.view0 : sample.view1, options_, seed_, epoch_,
                              pair, which);
  }

 private:
  AugmentOptions options_;
  std::atomic<uint64_t> seed_{0};
  std::atomic<int64_t> epoch_{-1};
};

// Pairs of a PairDataset run through a frozen detector. Images on disk go through the
// on-disk FeatureCache (cache_dir); rendered pairs (no path) are detected once and kept in
// memory, so later epochs neither render nor detect. Pairs are detected when first asked
// for (the trainer's loading threads), never up front. Augmented training pairs are
// detected afresh in every epoch, on that epoch's pixels.
class DetectedFeatureSource : public FeatureSource {
 public:
  DetectedFeatureSource(std::unique_ptr<PairDataset> dataset, const Detector& detector,
                        const std::string& cache_dir, int samples_per_subset,
                        const AugmentOptions& augmentation);
  size_t Size() const override { return dataset_->Size(); }
  PairFeatures Get(size_t index) const override;
  std::vector<std::pair<size_t, size_t>> Subsets() const override { return dataset_->Subsets(); }
  int SamplesPerSubset() const override { return samples_per_subset_; }
  int descriptor_dim() const override { return detector_.descriptor_dim(); }
  const PairDataset& dataset() const { return *dataset_; }
  void StartEpoch(uint64_t seed, int64_t epoch) const override { augmentation_.Start(seed, epoch); }

 private:
  Features ViewFeatures(const PairSample& sample, size_t index, int which) const;

  std::unique_ptr<PairDataset> dataset_;
  const Detector& detector_;
  mutable FeatureCache cache_;
  int samples_per_subset_;
  mutable std::mutex memo_mutex_;
  mutable std::map<size_t, PairFeatures> memo_;  // rendered pairs (no file to cache)
  mutable EpochAugmentation augmentation_;
};

// Pairs of a PairDataset detected inside the training step by a TrainableSuperPoint
// (detector.trainable): no feature cache; a batch's images are read (or rendered) and go
// through SuperPoint in one forward per image size, so the descriptors carry gradients to
// the trained weights while grad mode is on (validation's NoGradGuard turns them off).
class EndToEndFeatureSource : public FeatureSource {
 public:
  EndToEndFeatureSource(std::unique_ptr<PairDataset> dataset, const TrainableSuperPoint& detector,
                        int samples_per_subset, const AugmentOptions& augmentation);
  size_t Size() const override { return dataset_->Size(); }
  PairFeatures Get(size_t index) const override { return GetBatch({index}, nullptr).front(); }
  std::vector<PairFeatures> GetBatch(const std::vector<size_t>& indices,
                                     WorkerPool* workers) const override {
    return Prepare(indices, workers, /*pin=*/false).finish();
  }
  // Loading: each pair's images read (or rendered, augmented), checked, resized to the
  // detection frame and stacked per size; finish: SuperPoint on the stacks.
  Prepared Prepare(const std::vector<size_t>& indices, WorkerPool* workers,
                   bool pin) const override;
  std::vector<std::pair<size_t, size_t>> Subsets() const override { return dataset_->Subsets(); }
  int SamplesPerSubset() const override { return samples_per_subset_; }
  int descriptor_dim() const override { return superpoint::kDescriptorDim; }
  void StartEpoch(uint64_t seed, int64_t epoch) const override { augmentation_.Start(seed, epoch); }

 private:
  struct LoadedPair {
    PairSample sample;  // images dropped once converted
    cv::Mat gray[2];    // detection frame, CV_32F
    cv::Size original[2];
  };
  LoadedPair Load(size_t index) const;
  // A batch's images stacked per detection size; slot = 2 * pair + view.
  struct LoadedBatch {
    std::vector<PairSample> samples;
    std::vector<TrainableSuperPoint::Stack> stacks;
    std::vector<std::vector<size_t>> slots;  // of each stack's images
  };
  std::vector<PairFeatures> Detect(const LoadedBatch& batch) const;

  std::unique_ptr<PairDataset> dataset_;
  const TrainableSuperPoint& detector_;
  int samples_per_subset_;
  mutable EpochAugmentation augmentation_;
};

// The feature source `data` describes for a split: synthetic_keypoints and features
// directly, every other dataset through `detector` (which must then be non-null).
std::unique_ptr<FeatureSource> MakeFeatureSource(const DataOptions& data, const std::string& split,
                                                 const Detector* detector,
                                                 const std::string& cache_dir);
// The end-to-end source of a split (any dataset with images: DataOptions::HasImages).
std::unique_ptr<FeatureSource> MakeEndToEndSource(const DataOptions& data, const std::string& split,
                                                  const TrainableSuperPoint& detector);

}  // namespace srpose
