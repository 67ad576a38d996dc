// The evaluation loop: every method over the same pairs of one split, timed per stage
// (docs/DATA.md 9.7), scored per pair (results.h), with the pictures of report.h.
//
// Timing honesty: `warmup` untimed passes over the first pair run before anything is timed;
// stages are wall-clock with CUDA synchronised at each stamp when the model runs on a GPU;
// the thread count is recorded. Randomness (RANSAC samplers) is seeded from the options'
// seed and the pair index.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "srpose/datasets/pair.h"
#include "srpose/eval/baselines.h"
#include "srpose/eval/options.h"
#include "srpose/eval/results.h"
#include "srpose/features/detector.h"
#include "srpose/model/srpose_model.h"
#include "srpose/srpose.h"

namespace srpose::eval {

// What a method leaves for the qualitative pictures besides its PairResult.
struct MethodTrace {
  std::vector<cv::Point2f> keypoints0, keypoints1;  // original pixels
  torch::Tensor attention01;  // SRPose: [M', N] head-averaged last cross attention
  torch::Tensor index0;       // SRPose: [M'] indices of the view-0 keypoints it used
};

// One method on one pair. Run fills pose, times and counts; scoring happens outside.
class Method {
 public:
  virtual ~Method() = default;
  virtual std::string name() const = 0;
  virtual bool is_baseline() const = 0;
  // trace (optional) asks for the extra outputs of the qualitative pictures (untimed).
  virtual PairResult Run(const PairSample& sample, uint64_t seed, MethodTrace* trace) = 0;
};

// SRPose as the C++ API serves it (PoseEstimator: its detector, then the regressor).
std::unique_ptr<Method> MakeSrposeMethod(std::shared_ptr<const PoseEstimator> estimator);
// SRPose on pairs that carry their features (data.name features): the regressor alone.
std::unique_ptr<Method> MakeRegressorMethod(SRPose model, Precision precision);

struct MatcherOptions {
  double ratio = 0.0;
  EssentialOptions essential;
  bool depth_procrustes = true;  // object task with depth: metric pose
  ProcrustesOptions procrustes;
};
// Detect, mutual-NN match, then essential RANSAC (or depth + Procrustes); on pairs that carry
// their features (data.name features) those are matched, and `detector` may be null.
std::unique_ptr<Method> MakeMatcherMethod(const std::string& name,
                                          std::shared_ptr<const Detector> detector,
                                          const MatcherOptions& options);

// The images of a sample: rendered ones as they are, otherwise read from image_path.
cv::Mat ViewImage(const PairView& view);
struct EvalSettings {
  Benchmark benchmark = Benchmark::kPoseAuc;
  EvalOptions options;
  std::string out_dir;  // pictures go here (qualitative/ subfolder)
  bool progress = true;
};

// Runs every method over the first N pairs (options.limit) and returns one record per
// (pair, method), pairs in dataset order, methods in the given order within a pair.
std::vector<PairResult> Evaluate(const PairDataset& dataset,
                                 const std::vector<std::unique_ptr<Method>>& methods,
                                 const EvalSettings& settings);

// The error path of a method's row: forced by options.error_path or the paper's choice.
geometry::ErrorPath PathFor(const Method& method, const EvalOptions& options);

}  // namespace srpose::eval
