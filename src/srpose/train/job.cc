#include "srpose/train/job.h"

#include <spdlog/spdlog.h>

#include <filesystem>
#include <memory>

#include "srpose/core/config.h"
#include "srpose/core/error.h"
#include "srpose/core/precision.h"
#include "srpose/core/runtime.h"
#include "srpose/datasets/registry.h"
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

RunDetector MakeRunDetector(const TrainJob& job, const DetectorOptions& options) {
  RunDetector d;
  if (DatasetNamed(job.data.name).content == PairContent::kKeypoints) return d;
  // Feature pairs were detected elsewhere; the detector's weights, when given, are kept in
  // the checkpoints so that the model serves images.
  if (!job.data.HasImages()) {
    if (options.HasWeights() && !options.weights.empty())
      d.extractor = LoadExtractorWeights(options.weights);
    return d;
  }
  if (options.HasWeights()) {
    SRPOSE_CHECK(!options.weights.empty(), "detector.weights: ", options.name,
                 " needs a checkpoint with extractor weights (scripts/convert_", options.name,
                 ".py; SuperPoint: also convert_official_checkpoint.py)");
    d.extractor = LoadExtractorWeights(options.weights);
  }
  if (options.trainable != "none") {
    d.trainable = std::make_unique<TrainableSuperPoint>(options, d.extractor);
    spdlog::info(
        "detector.trainable={}: the feature cache is bypassed; images go through SuperPoint in "
        "every training step",
        options.trainable);
  } else {
    d.frozen = MakeDetector(options, d.extractor);
  }
  return d;
}

std::unique_ptr<FeatureSource> MakeSource(const TrainJob& job, const RunDetector& d,
                                          const std::string& split) {
  return d.trainable ? MakeEndToEndSource(job.data, split, *d.trainable)
                     : MakeFeatureSource(job.data, split, d.frozen.get(), job.cache_dir);
}

// "cuda" is "cuda:0" in one process; otherwise the names as written.
bool SameDevice(const std::string& a, const std::string& b) {
  const auto normal = [](const std::string& d) { return d == "cuda" ? std::string("cuda:0") : d; };
  return normal(a) == normal(b);
}

}  // namespace

DetectorOptions RunDetectorOptions(const DetectorOptions& detector, const std::string& rank_device,
                                   const DistributedOptions& ranks) {
  DetectorOptions d = detector;
  d.device = d.device.empty() ? rank_device : RankDevice(d.device, ranks);
  SRPOSE_CHECK(d.trainable == "none" || SameDevice(d.device, rank_device), "detector.device ",
               d.device, " differs from trainer.device ", rank_device,
               ": a trainable detector (detector.trainable=", d.trainable,
               ") runs on the trainer's device; leave detector.device unset");
  return d;
}

namespace {

// The job's model with the train source's descriptor width (model.descriptor_dim 0), which
// must fit what the checkpoint will record as its extractor.
ModelOptions ModelFor(const TrainJob& job, const FeatureSource& train) {
  ModelOptions model = job.model;
  if (model.descriptor_dim == 0) model.descriptor_dim = train.descriptor_dim();
  SRPOSE_CHECK(model.descriptor_dim == train.descriptor_dim(), "model.descriptor_dim ",
               model.descriptor_dim, " does not match the detector's ", train.descriptor_dim());
  // The checkpoint records detector.name as the extractor of feature pairs: it must fit.
  SRPOSE_CHECK(DatasetNamed(job.data.name).content != PairContent::kFeatures ||
                   job.detector.DescriptorDim() == model.descriptor_dim,
               "detector.name: the feature pairs' descriptors are ", model.descriptor_dim,
               "-d but ", job.detector.name, " gives ", job.detector.DescriptorDim(),
               "-d; set detector.name to the extractor that made them");
  return model;
}

}  // namespace

TrainResult RunTrainJob(TrainJob job) {
  namespace fs = std::filesystem;
  SRPOSE_CHECK(!job.resume.empty() || !fs::exists(fs::path(job.out_dir) / "last.ckpt"), job.out_dir,
               ": already holds a run (last.ckpt); continue it with --resume ", job.out_dir,
               " or choose another --out");
  DistributedOptions ranks = job.distributed;
  ranks.timeout_s = job.trainer.dist_timeout_s;
  const std::string rank_device = RankDevice(job.trainer.device, ranks);
  // Set before the detector and its cache: a CUDA detector on the loading threads computes
  // at the run's float32 precision (process-wide), and its fingerprint records it.
  const ScopedMatmulPrecision matmul_precision(
      ParsePrecision(job.trainer.precision, "trainer.precision"), ParseDevice(rank_device));
  const RunDetector detector =
      MakeRunDetector(job, RunDetectorOptions(job.detector, rank_device, ranks));
  // No up-front detection: the features of a pair are computed (and cached) when a batch
  // first needs them, on the loading threads, so a start or resume of a large split (and
  // every rank) reaches the rendezvous at once.
  const auto train = MakeSource(job, detector, "train");
  std::unique_ptr<FeatureSource> val;
  try {
    val = MakeSource(job, detector, "val");
  } catch (const Error& e) {
    spdlog::warn("no validation split ({}); training without validation", e.what());
  }
  const ModelOptions model = ModelFor(job, *train);
  const PairContent content = DatasetNamed(job.data.name).content;

  TrainSetup setup;
  setup.trainer = job.trainer;
  setup.trainer.device = rank_device;
  Distributed distributed(ranks, ParseDevice(setup.trainer.device));
  setup.model = model;
  setup.loss = job.loss;
  setup.train = train.get();
  setup.val = val.get();
  setup.out_dir = job.out_dir;
  setup.config_yaml = job.config_yaml;
  setup.detector_yaml = WriteConfigSection("detector", job.detector);
  setup.features = content == PairContent::kKeypoints ? kKeypointLevelFeatures : job.detector.name;
  setup.num_keypoints = job.detector.max_keypoints;
  setup.extractor = detector.extractor;
  setup.detector = detector.trainable.get();
  setup.init = job.init;
  setup.resume = job.resume;
  setup.resumed = std::move(job.resumed);
  setup.distributed = job.distributed.world_size > 1 ? &distributed : nullptr;
  setup.stop = job.stop;
  setup.progress = job.progress && distributed.is_main();
  if (distributed.is_main())
    spdlog::info("run folder {}; resolved config:\n{}", setup.out_dir, job.config_yaml);
  return Train(std::move(setup));
}

}  // namespace srpose
