#include "train/feature_source.h"

#include <atomic>
#include <exception>
#include <mutex>
#include <thread>

namespace srpose {

SyntheticKeypointSource::SyntheticKeypointSource(SyntheticKeypointOptions options, std::string split)
    : options_(std::move(options)), split_(std::move(split)) {
  options_.Check();
  options_.PairsIn(split_);
}

size_t SyntheticKeypointSource::Size() const { return options_.PairsIn(split_); }

PairFeatures SyntheticKeypointSource::Get(size_t index) const {
  return MakeSyntheticKeypointPair(options_, split_, index);
}

std::vector<PairFeatures> FetchPairs(const FeatureSource& source, const std::vector<size_t>& indices,
                                     int workers) {
  std::vector<PairFeatures> out(indices.size());
  std::atomic<size_t> next{0};
  std::exception_ptr error;
  std::mutex error_mutex;
  auto work = [&] {
    for (size_t i = next++; i < indices.size(); i = next++) {
      try {
        out[i] = source.Get(indices[i]);
      } catch (...) {
        std::lock_guard<std::mutex> lock(error_mutex);
        if (!error) error = std::current_exception();
      }
    }
  };
  const int n = std::max(1, std::min<int>(workers, static_cast<int>(indices.size())));
  std::vector<std::thread> threads;
  for (int t = 1; t < n; ++t) threads.emplace_back(work);
  work();
  for (auto& t : threads) t.join();
  if (error) std::rethrow_exception(error);
  return out;
}

}  // namespace srpose

#include "srpose/core/progress.h"

namespace srpose {

DetectedFeatureSource::DetectedFeatureSource(std::unique_ptr<PairDataset> dataset,
                                             const Detector& detector, const std::string& cache_dir,
                                             int samples_per_subset)
    : dataset_(std::move(dataset)), detector_(detector), cache_(cache_dir, detector),
      samples_per_subset_(samples_per_subset) {}

Features DetectedFeatureSource::ViewFeatures(const PairView& view, size_t index, int which) const {
  if (!view.image_path.empty() && view.image.empty()) return cache_.GetOrCompute(view.image_path);
  SRPOSE_CHECK(!view.image.empty(), "pair ", index, ": view ", which, " has neither an image nor a path");
  return detector_.DetectOne(view.image);
}

PairFeatures DetectedFeatureSource::Get(size_t index) const {
  {
    std::lock_guard<std::mutex> lock(memo_mutex_);
    auto it = memo_.find(index);
    if (it != memo_.end()) return it->second;
  }
  const PairSample sample = dataset_->Get(index);
  const Features f0 = ViewFeatures(sample.view0, index, 0);
  const Features f1 = ViewFeatures(sample.view1, index, 1);
  SRPOSE_CHECK(f0.keypoints.size(0) > 0 && f1.keypoints.size(0) > 0, "pair ", sample.id,
               ": the detector found no keypoints in view ", f0.keypoints.size(0) == 0 ? 0 : 1);
  PairFeatures pair = MakePairFeatures(sample, f0.keypoints, f0.descriptors, f1.keypoints, f1.descriptors);
  // Rendered pairs have no file to cache on disk: keep them (and skip re-rendering).
  if (sample.view0.image_path.empty() || sample.view1.image_path.empty()) {
    std::lock_guard<std::mutex> lock(memo_mutex_);
    memo_[index] = pair;
  }
  return pair;
}

void DetectedFeatureSource::Warm(int workers, const std::string& label, size_t limit) const {
  const size_t n = limit ? std::min(limit, Size()) : Size();
  ProgressBar bar(label, static_cast<int64_t>(n), "pairs");
  const size_t chunk = 16;
  for (size_t begin = 0; begin < n; begin += chunk) {
    std::vector<size_t> indices;
    for (size_t i = begin; i < std::min(n, begin + chunk); ++i) indices.push_back(i);
    FetchPairs(*this, indices, workers);
    bar.Update(static_cast<int64_t>(indices.size()));
  }
}

std::unique_ptr<FeatureSource> MakeFeatureSource(const DataOptions& data, const std::string& split,
                                                 const Detector* detector,
                                                 const std::string& cache_dir) {
  if (data.name == "synthetic_keypoints") {
    return std::make_unique<SyntheticKeypointSource>(data.keypoints, split);
  }
  SRPOSE_CHECK(detector, "data.name ", data.name, " needs a detector");
  auto dataset = MakeDataset(data, split);
  const int per_subset = split == "train" ? dataset->SamplesPerSubset() : 0;
  return std::make_unique<DetectedFeatureSource>(std::move(dataset), *detector, cache_dir, per_subset);
}

}  // namespace srpose
