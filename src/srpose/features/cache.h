// On-disk cache of detector output per image, for training and evaluation loops that see
// the same images many times.
//
// An entry is one npz `<dir>/<hash>.npz`, hash = FNV-1a of (absolute image path, detector
// fingerprint), holding `keypoints` [N, 2], `scores` [N], `descriptors` [N, D] (float32),
// `image_size` [2] (w, h) and `key`: the full key text (path, file size, mtime in ns,
// fingerprint) as uint8. A lookup stats the image first and trusts an entry only when its
// key matches byte for byte and its arrays are well-formed; a stale entry (image touched
// or resized, options or weights changed) or a corrupt one (truncated, unreadable, wrong
// shapes, NaN) is recomputed and replaced. Writes are atomic (core/npz.h), so a crash
// never leaves a half-written entry behind under the final name.
//
// Thread safety: GetOrCompute may be called from several threads; writes of one cache are
// serialised by its mutex (the atomic write's temporary name is per process). Use one
// FeatureCache per folder per process.
#pragma once

#include <functional>
#include <mutex>
#include <string>

#include "srpose/features/detector.h"

namespace srpose {

struct FeatureCacheStats {
  int64_t hits = 0;
  int64_t misses = 0;     // no entry yet
  int64_t stale = 0;      // entry for another mtime / size / detector
  int64_t corrupt = 0;    // unreadable or malformed entry
  double load_ms = 0;     // time spent reading hits
  double compute_ms = 0;  // time spent loading images and detecting on misses
};

class FeatureCache {
 public:
  using ImageLoader = std::function<cv::Mat(const std::string& path)>;

  // `dir` is created if needed (throws naming it when not writable). `detector` must
  // outlive the cache.
  FeatureCache(std::string dir, const Detector& detector);

  // The image's features, from the cache when a valid entry exists, else computed by
  // detector.Detect(loader(path)) and stored. Throws when the image file is missing.
  Features GetOrCompute(const std::string& image_path, const ImageLoader& loader = ReadImage);
  // Where the entry of `image_path` lives (whether or not it exists).
  std::string EntryPath(const std::string& image_path) const;
  FeatureCacheStats stats() const;

 private:
  std::string KeyText(const std::string& absolute_path) const;
  bool TryLoad(const std::string& entry, const std::string& key, Features* out);
  void Store(const std::string& entry, const std::string& key, const Features& features);

  std::string dir_;
  const Detector& detector_;
  std::string fingerprint_;
  mutable std::mutex mutex_;
  FeatureCacheStats stats_;
};

}  // namespace srpose
