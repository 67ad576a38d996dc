#include "srpose/train/feature_source.h"

#include <array>
#include <map>
#include <memory>
#include <mutex>
#include <random>

#include "srpose/datasets/registry.h"

namespace srpose {

SyntheticKeypointSource::SyntheticKeypointSource(SyntheticKeypointOptions options,
                                                 std::string split)
    : options_(std::move(options)), split_(std::move(split)) {
  options_.Check();
  options_.PairsIn(split_);
}

size_t SyntheticKeypointSource::Size() const { return options_.PairsIn(split_); }

PairFeatures SyntheticKeypointSource::Get(size_t index) const {
  return MakeSyntheticKeypointPair(options_, split_, index);
}

GivenFeatureSource::GivenFeatureSource(std::unique_ptr<PairDataset> dataset)
    : dataset_(std::move(dataset)),
      descriptor_dim_(static_cast<int>(dataset_->Get(0).view0.descriptors.size(1))) {}

PairFeatures GivenFeatureSource::Get(size_t index) const {
  const PairSample sample = dataset_->Get(index);
  PairFeatures f = MakePairFeatures(sample, sample.view0.keypoints, sample.view0.descriptors,
                                    sample.view1.keypoints, sample.view1.descriptors);
  SRPOSE_CHECK(f.descriptors0.size(1) == descriptor_dim_, "pair ", sample.id, ": ",
               f.descriptors0.size(1), "-d descriptors, the split's first pair has ",
               descriptor_dim_, "-d");
  return f;
}

std::vector<PairFeatures> FetchPairs(const FeatureSource& source,
                                     const std::vector<size_t>& indices, WorkerPool* workers) {
  std::vector<PairFeatures> out(indices.size());
  ParallelFor(workers, indices.size(), [&](size_t i) { out[i] = source.Get(indices[i]); });
  return out;
}

std::vector<PairFeatures> FeatureSource::GetBatch(const std::vector<size_t>& indices,
                                                  WorkerPool* workers) const {
  return FetchPairs(*this, indices, workers);
}

namespace {

// The 32-bit halves of (seed, epoch, pair) and the view: std::seed_seq reads 32-bit words.
std::array<uint32_t, 7> SeedWords(uint64_t seed, uint64_t epoch, uint64_t pair, int which) {
  const auto lo = [](uint64_t v) { return static_cast<uint32_t>(v); };
  const auto hi = [](uint64_t v) { return static_cast<uint32_t>(v >> 32); };
  return {
      lo(seed), hi(seed), lo(epoch), hi(epoch), lo(pair), hi(pair), static_cast<uint32_t>(which)};
}

}  // namespace

cv::Mat AugmentedViewImage(const PairView& view, const AugmentOptions& options, uint64_t seed,
                           int64_t epoch, size_t pair, int which) {
  cv::Mat image = LoadViewImage(view).clone();
  const auto words = SeedWords(seed, static_cast<uint64_t>(epoch), pair, which);
  std::seed_seq seq(words.begin(), words.end());
  std::mt19937_64 rng(seq);
  AugmentImage(&image, &rng, options);
  return image;
}

DetectedFeatureSource::DetectedFeatureSource(std::unique_ptr<PairDataset> dataset,
                                             const Detector& detector, const std::string& cache_dir,
                                             int samples_per_subset,
                                             const AugmentOptions& augmentation)
    : dataset_(std::move(dataset)),
      detector_(detector),
      cache_(cache_dir, detector),
      samples_per_subset_(samples_per_subset),
      augmentation_(augmentation) {}

Features DetectedFeatureSource::ViewFeatures(const PairSample& sample, size_t index,
                                             int which) const {
  if (augmentation_.Applies(sample)) {
    return detector_.DetectOne(augmentation_.Image(sample, index, which));
  }
  const PairView& view = which == 0 ? sample.view0 : sample.view1;
  if (!view.image_path.empty() && view.image.empty()) return cache_.GetOrCompute(view.image_path);
  SRPOSE_CHECK(!view.image.empty(), "pair ", index, ": view ", which,
               " has neither an image nor a path");
  return detector_.DetectOne(view.image);
}

PairFeatures DetectedFeatureSource::Get(size_t index) const {
  {
    std::lock_guard<std::mutex> lock(memo_mutex_);
    auto it = memo_.find(index);
    if (it != memo_.end()) return it->second;
  }
  const PairSample sample = dataset_->Get(index);
  const Features f0 = ViewFeatures(sample, index, 0);
  const Features f1 = ViewFeatures(sample, index, 1);
  SRPOSE_CHECK(f0.keypoints.size(0) > 0 && f1.keypoints.size(0) > 0, "pair ", sample.id,
               ": the detector found no keypoints in view ", f0.keypoints.size(0) == 0 ? 0 : 1);
  PairFeatures pair =
      MakePairFeatures(sample, f0.keypoints, f0.descriptors, f1.keypoints, f1.descriptors);
  // Rendered pairs have no file to cache on disk: keep them (and skip re-rendering).
  if (sample.view0.image_path.empty() || sample.view1.image_path.empty()) {
    std::lock_guard<std::mutex> lock(memo_mutex_);
    memo_[index] = pair;
  }
  return pair;
}

EndToEndFeatureSource::EndToEndFeatureSource(std::unique_ptr<PairDataset> dataset,
                                             const TrainableSuperPoint& detector,
                                             int samples_per_subset,
                                             const AugmentOptions& augmentation)
    : dataset_(std::move(dataset)),
      detector_(detector),
      samples_per_subset_(samples_per_subset),
      augmentation_(augmentation) {}

EndToEndFeatureSource::LoadedPair EndToEndFeatureSource::Load(size_t index) const {
  LoadedPair pair;
  pair.sample = dataset_->Get(index);
  PairView* views[2] = {&pair.sample.view0, &pair.sample.view1};
  for (int v = 0; v < 2; ++v) {
    PairView& view = *views[v];
    SRPOSE_CHECK(!view.image.empty() || !view.image_path.empty(), "pair ", index, ": view ", v,
                 " has neither an image nor a path");
    const cv::Mat image = augmentation_.Applies(pair.sample)
                              ? augmentation_.Image(pair.sample, index, v)
                          : view.image.empty() ? ReadImage(view.image_path)
                                               : view.image;
    features::CheckImage(image, view.image_path.empty()
                                    ? "pair " + std::to_string(index) + " view " + std::to_string(v)
                                    : view.image_path);
    pair.gray[v] = features::ToGrayFloat(
        features::ResizeForDetector(image, detector_.options().ResizeTarget()));
    pair.original[v] = image.size();
    view.image = cv::Mat();
  }
  return pair;
}

EndToEndFeatureSource::Prepared EndToEndFeatureSource::Prepare(const std::vector<size_t>& indices,
                                                               WorkerPool* workers,
                                                               bool pin) const {
  std::vector<LoadedPair> pairs(indices.size());
  ParallelFor(workers, indices.size(), [&](size_t i) { pairs[i] = Load(indices[i]); });
  std::map<std::pair<int, int>, std::vector<size_t>> by_size;
  for (size_t slot = 0; slot < 2 * pairs.size(); ++slot) {
    const cv::Mat& gray = pairs[slot / 2].gray[slot % 2];
    by_size[{gray.cols, gray.rows}].push_back(slot);
  }
  auto batch = std::make_shared<LoadedBatch>();
  for (const auto& [size, slots] : by_size) {
    std::vector<cv::Mat> gray;
    std::vector<cv::Size> originals;
    for (size_t slot : slots) {
      gray.push_back(pairs[slot / 2].gray[slot % 2]);
      originals.push_back(pairs[slot / 2].original[slot % 2]);
    }
    batch->stacks.push_back(TrainableSuperPoint::StackImages(gray, originals, pin));
    batch->slots.push_back(slots);
  }
  for (LoadedPair& pair : pairs) batch->samples.push_back(std::move(pair.sample));
  return {{}, [this, batch] { return Detect(*batch); }};
}

// One SuperPoint forward per detection size.
std::vector<PairFeatures> EndToEndFeatureSource::Detect(const LoadedBatch& batch) const {
  std::vector<Features> found(2 * batch.samples.size());
  for (size_t s = 0; s < batch.stacks.size(); ++s) {
    std::vector<Features> f = detector_.Detect(batch.stacks[s]);
    for (size_t k = 0; k < f.size(); ++k) found[batch.slots[s][k]] = std::move(f[k]);
  }
  std::vector<PairFeatures> out;
  for (size_t i = 0; i < batch.samples.size(); ++i) {
    const Features &f0 = found[2 * i], &f1 = found[2 * i + 1];
    SRPOSE_CHECK(f0.size() > 0 && f1.size() > 0, "pair ", batch.samples[i].id,
                 ": the detector found no keypoints in view ", f0.size() == 0 ? 0 : 1);
    out.push_back(MakePairFeatures(batch.samples[i], f0.keypoints, f0.descriptors, f1.keypoints,
                                   f1.descriptors));
  }
  return out;
}

std::unique_ptr<FeatureSource> MakeEndToEndSource(const DataOptions& data, const std::string& split,
                                                  const TrainableSuperPoint& detector) {
  SRPOSE_CHECK(data.HasImages(), "detector.trainable needs images; data.name ", data.name,
               " has none");
  auto dataset = MakeDataset(data, split);
  const int per_subset = split == "train" ? dataset->SamplesPerSubset() : 0;
  return std::make_unique<EndToEndFeatureSource>(std::move(dataset), detector, per_subset,
                                                 data.augmentation);
}

std::unique_ptr<FeatureSource> MakeFeatureSource(const DataOptions& data, const std::string& split,
                                                 const Detector* detector,
                                                 const std::string& cache_dir) {
  const PairContent content = DatasetNamed(data.name).content;
  if (content == PairContent::kKeypoints) {
    return std::make_unique<SyntheticKeypointSource>(data.keypoints, split);
  }
  if (content == PairContent::kFeatures) {
    return std::make_unique<GivenFeatureSource>(MakeDataset(data, split));
  }
  SRPOSE_CHECK(detector, "data.name ", data.name, " needs a detector");
  auto dataset = MakeDataset(data, split);
  const int per_subset = split == "train" ? dataset->SamplesPerSubset() : 0;
  return std::make_unique<DetectedFeatureSource>(std::move(dataset), *detector, cache_dir,
                                                 per_subset, data.augmentation);
}

}  // namespace srpose
