#include "srpose/eval/pipeline.h"

#include <spdlog/spdlog.h>

#include <opencv2/core/utility.hpp>

#include "srpose/api/serving.h"
#include "srpose/core/error.h"
#include "srpose/core/file_io.h"
#include "srpose/core/runtime.h"
#include "srpose/datasets/registry.h"
#include "srpose/eval/evaluator.h"
#include "srpose/eval/report.h"
#include "srpose/model/checkpoint.h"
#include "srpose/srpose.h"

namespace srpose::eval {
namespace {

DetectorOptions TestDetector(const EvalJob& job, const std::string& name) {
  DetectorOptions d = job.detector;
  d.name = name;
  if (!HasBf16(name)) d.precision = "fp32";  // sift: fp32 only
  if (job.options.max_keypoints > 0) d.max_keypoints = job.options.max_keypoints;
  return d;
}

// Detector weights (SuperPoint, DISK, ALIKED): a fine-tuned extractor of the checkpoint,
// else detector.weights if set, else the checkpoint's extractor tensors.
TensorMap SuperPointWeights(const EvalJob& job, const Checkpoint* checkpoint) {
  const TensorMap weights =
      checkpoint                     ? ChooseSuperPointWeights(checkpoint->extractor_state,
                                                               checkpoint->extractor_trainable != "none",
                                                               job.detector.weights, job.checkpoint)
      : job.detector.weights.empty() ? TensorMap{}
                                     : LoadExtractorWeights(job.detector.weights);
  SRPOSE_CHECK(!weights.empty(),
               "eval: the detector needs weights: give --checkpoint with extractor tensors or "
               "detector.weights");
  return weights;
}

// The detector SRPose reads: the one the checkpoint records under what the user set
// (api/serving.h); eval's max_keypoints and device apply to it as to the baselines.
DetectorOptions SrposeDetector(const EvalJob& job, const Checkpoint& checkpoint) {
  DetectorOptions d = ServingDetector(checkpoint, job.checkpoint, job.user_config);
  if (job.options.max_keypoints > 0) d.max_keypoints = job.options.max_keypoints;
  d.device = job.device;
  if (!job.detector_precision.empty() && HasBf16(d.name)) d.precision = job.detector_precision;
  return d;
}

MatcherOptions Matcher(const EvalOptions& o, double ratio) {
  MatcherOptions m;
  m.ratio = ratio;
  m.essential.pixel_threshold = o.ransac_pixel_threshold;
  m.essential.confidence = o.ransac_confidence;
  m.essential.max_iterations = o.ransac_max_iterations;
  m.depth_procrustes = o.depth_procrustes;
  m.procrustes.inlier_m = o.procrustes_inlier_m;
  return m;
}

std::unique_ptr<Method> RegressorOnGivenFeatures(const EvalJob& job, const Checkpoint& checkpoint) {
  const torch::Device device = ParseDevice(job.device);
  CheckPrecision(job.precision, device, "--precision");
  return MakeRegressorMethod(LoadFrozenModel(checkpoint, job.checkpoint, device), job.precision);
}

std::vector<std::unique_ptr<Method>> BuildMethods(const EvalJob& job) {
  std::unique_ptr<Checkpoint> checkpoint;
  if (!job.checkpoint.empty())
    checkpoint = std::make_unique<Checkpoint>(LoadCheckpoint(job.checkpoint));
  std::vector<std::unique_ptr<Method>> methods;
  // Feature pairs carry their features: SRPose is the regressor alone and the baselines
  // match what is given (with their own ratio test), no detector runs.
  const bool given = !job.data.HasImages();
  for (const auto& name : job.options.MethodList()) {
    if (name == "srpose") {
      SRPOSE_CHECK(checkpoint, "eval: method srpose needs --checkpoint");
      methods.push_back(given ? RegressorOnGivenFeatures(job, *checkpoint)
                              : MakeSrposeMethod(std::make_shared<const PoseEstimator>(
                                    *checkpoint, job.checkpoint, SrposeDetector(job, *checkpoint),
                                    job.precision)));
      continue;
    }
    const bool sift = name == "sift-ransac";
    std::shared_ptr<const Detector> detector;
    if (!given) {
      detector = sift ? MakeDetector(TestDetector(job, "sift"), {})
                      : MakeDetector(TestDetector(job, "superpoint"),
                                     SuperPointWeights(job, checkpoint.get()));
    }
    methods.push_back(MakeMatcherMethod(
        name, detector,
        Matcher(job.options, sift ? job.options.sift_ratio : job.options.superpoint_ratio)));
  }
  return methods;
}

}  // namespace

EvalReport RunEvalJob(const EvalJob& job) {
  job.options.Check();
  SetThreads(job.threads);
  cv::setNumThreads(Threads());
  EnsureWritableDir(job.out_dir);
  const auto dataset = MakeDataset(job.data, job.options.split);
  const auto methods = BuildMethods(job);
  EvalSettings settings;
  settings.benchmark =
      ParseBenchmark(job.options.benchmark.empty() ? BenchmarkOf(job.data) : job.options.benchmark);
  settings.options = job.options;
  settings.out_dir = job.out_dir;
  settings.progress = job.progress;
  const auto results = Evaluate(*dataset, methods, settings);

  EvalReport report;
  report.info.dataset = ReportNameOf(job.data);
  report.info.split = job.options.split;
  report.info.checkpoint = job.checkpoint;
  report.info.device = job.device;
  report.info.benchmark = settings.benchmark;
  report.info.threads = Threads();
  report.info.warmup = job.options.warmup;
  report.rows = WriteRunFiles(job.out_dir, report.info, results);
  report.markdown = SummaryMarkdown(report.info, report.rows);
  report.pictures = WritePrecisionCurves(job.out_dir, results, settings.benchmark);
  report.pictures.push_back(WriteTimeBreakdown(job.out_dir, report.rows));
  if (!job.submission.empty()) {
    WriteSubmission(job.submission, MakeSubmission(results, methods.front()->name()));
    spdlog::info("wrote the map-free submission {}", job.submission);
  }
  return report;
}

}  // namespace srpose::eval
