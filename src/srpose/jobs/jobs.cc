#include "srpose/jobs/jobs.h"

#include <filesystem>

#include "srpose/api/serving.h"
#include "srpose/core/error.h"
#include "srpose/model/checkpoint.h"

namespace srpose {

namespace fs = std::filesystem;

Precision ResolvePrecision(const std::optional<std::string>& value, const std::string& what,
                           const ModelOptions& model, DetectorOptions* detector) {
  if (!value) return ParsePrecision(model.precision, "model.precision");
  const Precision precision = ParsePrecision(*value, what);
  if (HasBf16(detector->name))
    detector->precision = precision == Precision::kBf16 ? "bf16" : "fp32";
  return precision;
}

PoseEstimator ServeCheckpoint(const Checkpoint& checkpoint, const std::string& path,
                              const ServingRequest& request) {
  DetectorOptions detector = ServingDetector(checkpoint, path, request.user);
  if (!request.device.empty()) detector.device = request.device;
  if (request.adjust) detector = request.adjust(detector);
  const Precision precision =
      ResolvePrecision(request.precision, request.precision_what, request.model, &detector);
  return PoseEstimator(checkpoint, path, detector, precision);
}

namespace {

// runs/<config stem>, so a fine-tuning config can name its parent's run (init:).
std::string DefaultRunDir(const std::string& config_path) {
  return "runs/" +
         (config_path.empty() ? std::string("run") : fs::path(config_path).stem().string());
}

std::string ResumeCheckpoint(const std::string& resume) {
  if (!resume.empty() && fs::is_directory(resume)) return (fs::path(resume) / "last.ckpt").string();
  return resume;
}

// The run's config: the request's, else (resuming without one) the checkpoint's saved config.
AppConfig LoadRunConfig(const TrainRequest& request, const std::string& resume_ckpt,
                        const Checkpoint* resumed, std::string* yaml) {
  if (resumed && request.config.empty()) {
    SRPOSE_CHECK(!resumed->config.empty(), resume_ckpt, ": has no saved config; pass a config");
    return ResolveConfigText(resumed->config, resume_ckpt + " (saved config)", request.overrides,
                             yaml);
  }
  return ResolveConfig(request.config, request.overrides, yaml);
}

}  // namespace

TrainJob PrepareTrainJob(const TrainRequest& request) {
  TrainJob job;
  job.distributed = request.distributed;
  job.resume = ResumeCheckpoint(request.resume);
  if (!job.resume.empty())
    job.resumed = std::make_shared<const Checkpoint>(LoadCheckpoint(job.resume));
  const AppConfig config = LoadRunConfig(request, job.resume, job.resumed.get(), &job.config_yaml);
  job.model = config.model;
  job.detector = config.detector;
  job.data = config.data;
  job.trainer = config.trainer;
  job.loss = config.loss;
  job.init = request.init.empty() ? config.init : request.init;
  job.cache_dir = config.cache_dir;
  job.out_dir = !request.out_dir.empty() ? request.out_dir
                : job.resume.empty()     ? DefaultRunDir(request.config)
                                         : fs::path(job.resume).parent_path().string();
  job.stop = request.stop;
  job.progress = request.progress;
  return job;
}

eval::EvalJob PrepareEvalJob(const AppConfig& config, const ConfigSource& user,
                             const std::string& checkpoint, const std::string& device,
                             const std::optional<std::string>& precision) {
  eval::EvalJob job;
  job.user_config = user;
  job.data = config.data;
  job.detector = config.detector;
  job.options = config.eval;
  job.checkpoint = checkpoint;
  job.device = device.empty() ? "cpu" : device;
  job.detector.device = job.device;
  DetectorOptions served;  // the precision's detector half: SRPose's detector (HasBf16)
  job.precision = ResolvePrecision(precision, "--precision", config.model, &served);
  if (precision) job.detector_precision = served.precision;
  return job;
}

std::unique_ptr<Detector> MakeStandaloneDetector(const DetectorOptions& options,
                                                 const std::string& checkpoint) {
  TensorMap weights;
  if (options.HasWeights()) {
    const std::string source = options.weights.empty() ? checkpoint : options.weights;
    if (source.empty())
      throw UsageError(options.name +
                       " needs --checkpoint (checkpoint= in Python) or detector.weights");
    weights = LoadExtractorWeights(source);
  }
  return MakeDetector(options, weights);
}

}  // namespace srpose
