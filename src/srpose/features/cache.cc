#include "srpose/features/cache.h"

#include <torch/torch.h>

#include <chrono>
#include <filesystem>

#include "srpose/core/error.h"
#include "srpose/core/file_io.h"
#include "srpose/core/npz.h"

namespace srpose {
namespace {

namespace fs = std::filesystem;

double MsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
      .count();
}

std::string AbsolutePath(const std::string& path) {
  return fs::absolute(path).lexically_normal().string();
}

NpyArray BytesArray(const std::string& text) {
  NpyArray a;
  a.type = NpyType::kUInt8;
  a.shape = {static_cast<int64_t>(text.size())};
  a.data.assign(text.begin(), text.end());
  return a;
}

// A float32 member of the expected rank whose values are all finite, else undefined.
torch::Tensor FloatMember(const NpzArrays& arrays, const std::string& key, int64_t rank) {
  const auto it = arrays.find(key);
  if (it == arrays.end() || it->second.type != NpyType::kFloat32) return {};
  auto t = ToTensor(it->second, key);
  if (t.dim() != rank || !torch::isfinite(t).all().item<bool>()) return {};
  return t;
}

}  // namespace

FeatureCache::FeatureCache(std::string dir, const Detector& detector)
    : dir_(std::move(dir)), detector_(detector), fingerprint_(detector.fingerprint()) {
  EnsureWritableDir(dir_);
}

std::string FeatureCache::EntryPath(const std::string& image_path) const {
  const std::string name = features::HashHex(AbsolutePath(image_path) + "\n" + fingerprint_);
  return (fs::path(dir_) / (name + ".npz")).string();
}

std::string FeatureCache::KeyText(const std::string& absolute_path) const {
  std::error_code ec;
  const auto size = fs::file_size(absolute_path, ec);
  SRPOSE_CHECK(!ec, absolute_path, ": cannot stat image (", ec.message(), ")");
  const auto mtime = fs::last_write_time(absolute_path, ec).time_since_epoch().count();
  SRPOSE_CHECK(!ec, absolute_path, ": cannot stat image (", ec.message(), ")");
  return internal::Concat("srpose feature cache v1\n", absolute_path, "\nsize ", size, "\nmtime ",
                          mtime, "\n", fingerprint_);
}

bool FeatureCache::TryLoad(const std::string& entry, const std::string& key, Features* out) {
  NpzArrays arrays;
  try {
    arrays = ReadNpz(entry);
  } catch (const Error&) {
    std::lock_guard<std::mutex> lock(mutex_);
    ++stats_.corrupt;
    return false;
  }
  const auto key_it = arrays.find("key");
  if (key_it == arrays.end() ||
      std::string(key_it->second.data.begin(), key_it->second.data.end()) != key) {
    std::lock_guard<std::mutex> lock(mutex_);
    ++stats_.stale;
    return false;
  }
  Features f;
  f.keypoints = FloatMember(arrays, "keypoints", 2);
  f.scores = FloatMember(arrays, "scores", 1);
  f.descriptors = FloatMember(arrays, "descriptors", 2);
  const auto size_it = arrays.find("image_size");
  const bool ok = f.keypoints.defined() && f.scores.defined() && f.descriptors.defined() &&
                  f.keypoints.size(1) == 2 && f.scores.size(0) == f.keypoints.size(0) &&
                  f.descriptors.size(0) == f.keypoints.size(0) &&
                  f.descriptors.size(1) == detector_.descriptor_dim() && size_it != arrays.end() &&
                  size_it->second.type == NpyType::kInt32 && size_it->second.numel() == 2;
  if (!ok) {
    std::lock_guard<std::mutex> lock(mutex_);
    ++stats_.corrupt;
    return false;
  }
  const auto size = ToTensor(size_it->second, "image_size");
  f.width = size[0].item<int>();
  f.height = size[1].item<int>();
  *out = std::move(f);
  return true;
}

void FeatureCache::Store(const std::string& entry, const std::string& key,
                         const Features& features) {
  NpzArrays arrays;
  arrays["keypoints"] = FromTensor(features.keypoints.to(torch::kFloat32).contiguous());
  arrays["scores"] = FromTensor(features.scores.to(torch::kFloat32).contiguous());
  arrays["descriptors"] = FromTensor(features.descriptors.to(torch::kFloat32).contiguous());
  arrays["image_size"] =
      FromTensor(torch::tensor({features.width, features.height}, torch::kInt32));
  arrays["key"] = BytesArray(key);
  std::lock_guard<std::mutex> lock(mutex_);
  WriteNpz(entry, arrays);
}

Features FeatureCache::GetOrCompute(const std::string& image_path, const ImageLoader& loader) {
  const std::string absolute = AbsolutePath(image_path);
  const std::string key = KeyText(absolute);  // stat before loading: a later edit is a miss
  const std::string entry = EntryPath(image_path);
  const auto start = std::chrono::steady_clock::now();
  Features features;
  const bool exists = fs::exists(entry);
  if (exists && TryLoad(entry, key, &features)) {
    std::lock_guard<std::mutex> lock(mutex_);
    ++stats_.hits;
    stats_.load_ms += MsSince(start);
    return features;
  }
  features = detector_.DetectOne(loader(image_path));
  Store(entry, key, features);
  std::lock_guard<std::mutex> lock(mutex_);
  if (!exists) ++stats_.misses;
  stats_.compute_ms += MsSince(start);
  return features;
}

FeatureCacheStats FeatureCache::stats() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return stats_;
}

}  // namespace srpose
