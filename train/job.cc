#include "train/job.h"

#include <spdlog/spdlog.h>

#include <filesystem>
#include <memory>

#include "srpose/core/config.h"
#include "srpose/core/error.h"
#include "srpose/core/runtime.h"
#include "srpose/features/detector.h"

namespace srpose {
namespace {

// What detects for the run: a frozen detector, or the trainable SuperPoint, or nothing
// for keypoint-level data; `extractor` gets the SuperPoint weights the checkpoints keep.
struct RunDetector {
  std::unique_ptr<Detector> frozen;
  std::unique_ptr<TrainableSuperPoint> trainable;
  TensorMap extractor;
};

RunDetector MakeRunDetector(const TrainJob& job) {
  RunDetector d;
  if (job.data.name == "synthetic_keypoints") return d;
  if (job.detector.HasWeights()) {
    SRPOSE_CHECK(!job.detector.weights.empty(), "detector.weights: ", job.detector.name,
                 " needs a checkpoint with extractor weights (scripts/convert_", job.detector.name,
                 ".py; SuperPoint: also convert_official_checkpoint.py)");
    d.extractor = LoadExtractorWeights(job.detector.weights);
  }
  if (job.detector.trainable != "none") {
    d.trainable = std::make_unique<TrainableSuperPoint>(job.detector, d.extractor);
    spdlog::info(
        "detector.trainable={}: the feature cache is bypassed; images go through SuperPoint in "
        "every training step",
        job.detector.trainable);
  } else {
    d.frozen = MakeDetector(job.detector, d.extractor);
  }
  return d;
}

std::unique_ptr<FeatureSource> MakeSource(const TrainJob& job, const RunDetector& d,
                                          const std::string& split) {
  return d.trainable ? MakeEndToEndSource(job.data, split, *d.trainable)
                     : MakeFeatureSource(job.data, split, d.frozen.get(), job.cache_dir);
}

// Detects every training pair (and the validated ones) up front, with a progress bar.
void WarmSources(const TrainJob& job, const FeatureSource* train, const FeatureSource* val) {
  WorkerPool workers(job.trainer.workers);
  if (const auto* detected = dynamic_cast<const DetectedFeatureSource*>(train)) {
    detected->Warm(&workers, "features (train)");
  }
  if (const auto* detected = dynamic_cast<const DetectedFeatureSource*>(val)) {
    detected->Warm(&workers, "features (val)", static_cast<size_t>(job.trainer.val_pairs));
  }
}

}  // namespace

TrainResult RunTrainJob(const TrainJob& job) {
  namespace fs = std::filesystem;
  SRPOSE_CHECK(!job.resume.empty() || !fs::exists(fs::path(job.out_dir) / "last.ckpt"), job.out_dir,
               ": already holds a run (last.ckpt); continue it with --resume ", job.out_dir,
               " or choose another --out");
  const RunDetector detector = MakeRunDetector(job);
  const auto train = MakeSource(job, detector, "train");
  std::unique_ptr<FeatureSource> val;
  try {
    val = MakeSource(job, detector, "val");
  } catch (const Error& e) {
    spdlog::warn("no validation split ({}); training without validation", e.what());
  }
  WarmSources(job, train.get(), val.get());
  ModelOptions model = job.model;
  if (model.descriptor_dim == 0) model.descriptor_dim = train->descriptor_dim();
  SRPOSE_CHECK(model.descriptor_dim == train->descriptor_dim(), "model.descriptor_dim ",
               model.descriptor_dim, " does not match the detector's ", train->descriptor_dim());

  DistributedOptions ranks = job.distributed;
  ranks.timeout_s = job.trainer.dist_timeout_s;
  TrainSetup setup;
  setup.trainer = job.trainer;
  setup.trainer.device = RankDevice(job.trainer.device, ranks);
  Distributed distributed(ranks, ParseDevice(setup.trainer.device));
  setup.model = model;
  setup.loss = job.loss;
  setup.train = train.get();
  setup.val = val.get();
  setup.out_dir = job.out_dir;
  setup.config_yaml = job.config_yaml;
  setup.detector_yaml = WriteConfigSection("detector", job.detector);
  setup.features =
      job.data.name == "synthetic_keypoints" ? kKeypointLevelFeatures : job.detector.name;
  setup.num_keypoints = job.detector.max_keypoints;
  setup.extractor = detector.extractor;
  setup.detector = detector.trainable.get();
  setup.init = job.init;
  setup.resume = job.resume;
  setup.distributed = job.distributed.world_size > 1 ? &distributed : nullptr;
  setup.stop = job.stop;
  setup.progress = job.progress && distributed.is_main();
  if (distributed.is_main())
    spdlog::info("run folder {}; resolved config:\n{}", setup.out_dir, job.config_yaml);
  return Train(setup);
}

}  // namespace srpose
