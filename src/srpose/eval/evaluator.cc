#include "srpose/eval/evaluator.h"

#include <spdlog/spdlog.h>
#include <torch/torch.h>

#include <chrono>
#include <opencv2/imgcodecs.hpp>

#include "srpose/api/public_types.h"
#include "srpose/core/error.h"
#include "srpose/core/progress.h"
#include "srpose/eval/qualitative.h"
#include "srpose/model/pose_input.h"
#include "srpose/model/regressor.h"
#include "srpose/srpose.h"

namespace srpose::eval {
namespace {

using Clock = std::chrono::steady_clock;

double Ms(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

PairResult NewResult(const std::string& method, const PairSample& sample) {
  PairResult r;
  r.method = method;
  r.id = sample.id;
  r.scene = sample.scene;
  const std::string& name = sample.view1.image_path;
  // The submission names queries by their last two path components (seq1/frame_XXXXX.jpg).
  const auto slash = name.rfind('/');
  const auto prev =
      slash == std::string::npos || slash == 0 ? std::string::npos : name.rfind('/', slash - 1);
  r.query_name = prev == std::string::npos ? name : name.substr(prev + 1);
  return r;
}

// A view's precomputed features (data.name features), or an Error naming the pair.
Features GivenFeatures(const PairView& view, const std::string& id) {
  SRPOSE_CHECK(view.keypoints.defined() && view.descriptors.defined(), "pair ", id,
               ": the view has no features (this method runs on data.name features)");
  Features f;
  f.keypoints = view.keypoints;
  f.descriptors = view.descriptors;
  f.width = view.camera.width, f.height = view.camera.height;
  return f;
}

// SRPose through the C++ API's one inference path (PoseEstimator::EstimateBatch), so eval
// scores what `infer` and the API return.
class SrposeMethod : public Method {
 public:
  explicit SrposeMethod(std::shared_ptr<const PoseEstimator> estimator)
      : estimator_(std::move(estimator)) {}
  std::string name() const override { return "srpose"; }
  bool is_baseline() const override { return false; }

  PairResult Run(const PairSample& sample, uint64_t, MethodTrace* trace) override {
    PairResult r = NewResult(name(), sample);
    PairRequest request;
    request.pixels0 = ViewImage(sample.view0), request.pixels1 = ViewImage(sample.view1);
    request.K0 = ToMatx(sample.view0.camera.K), request.K1 = ToMatx(sample.view1.camera.K);
    if (sample.bbox0 && estimator_->object_task()) {
      const Eigen::Vector4d& b = *sample.bbox0;
      request.box0 = Box{b[0], b[1], b[2], b[3]};
    }
    request.name = "pair " + sample.id;
    BatchOptions options;
    options.lookahead = 0;  // one pair: nothing to overlap, and the stages timed alone
    options.attention = trace != nullptr;
    const PoseResult p = estimator_->EstimateBatch({request}, options).front();
    SRPOSE_CHECK(p.valid, "pair ", sample.id, ": ", p.reason);
    r.keypoints0 = p.num_keypoints0, r.keypoints1 = p.num_keypoints1;
    r.detect_ms = p.detect_ms, r.regress_ms = p.regress_ms;
    r.pose = PoseOf(p);
    if (trace) {
      trace->keypoints0 = p.keypoints0, trace->keypoints1 = p.keypoints1;
      trace->attention01 =
          torch::from_blob(p.attention01.data, {p.attention01.rows, p.attention01.cols},
                           torch::kFloat32)
              .clone();
      trace->index0 = torch::tensor(std::vector<int64_t>(p.used0.begin(), p.used0.end()));
    }
    return r;
  }

 private:
  std::shared_ptr<const PoseEstimator> estimator_;
};

// SRPose on the pair's own features (data.name features): the regressor alone, on the input
// PoseEstimator::EstimateFromFeatures builds from the same features.
class RegressorMethod : public Method {
 public:
  RegressorMethod(SRPose model, Precision precision) : regressor_(std::move(model), precision) {}
  std::string name() const override { return "srpose"; }
  bool is_baseline() const override { return false; }

  PairResult Run(const PairSample& sample, uint64_t, MethodTrace* trace) override {
    PairResult r = NewResult(name(), sample);
    const Features f0 = GivenFeatures(sample.view0, sample.id),
                   f1 = GivenFeatures(sample.view1, sample.id);
    r.keypoints0 = static_cast<int>(f0.size()), r.keypoints1 = static_cast<int>(f1.size());
    SRPOSE_CHECK(r.keypoints0 > 0 && r.keypoints1 > 0, "pair ", sample.id, ": no keypoints in ",
                 r.keypoints0 == 0 ? "view 0" : "view 1");
    RegressorPair pair;
    pair.view0 = {f0.keypoints, f0.descriptors, sample.view0.camera};
    pair.view1 = {f1.keypoints, f1.descriptors, sample.view1.camera};
    if (regressor_.model()->options().object_task()) pair.box0 = sample.bbox0;
    const Regression regression = regressor_.Run({pair}, trace != nullptr);
    const RegressedPose& p = regression.poses.front();
    r.regress_ms = regression.regress_ms;
    r.pose = p.T_0to1;
    if (trace) {
      trace->keypoints0 = features::ToPoints(f0), trace->keypoints1 = features::ToPoints(f1);
      trace->attention01 = p.attention01;
      trace->index0 = torch::tensor(p.used0, torch::kInt64);
    }
    return r;
  }

 private:
  Regressor regressor_;
};

class MatcherMethod : public Method {
 public:
  MatcherMethod(std::string name, std::shared_ptr<const Detector> detector, MatcherOptions options)
      : name_(std::move(name)), detector_(std::move(detector)), options_(options) {}
  std::string name() const override { return name_; }
  bool is_baseline() const override { return true; }

  PairResult Run(const PairSample& sample, uint64_t seed, MethodTrace* trace) override {
    PairResult r = NewResult(name_, sample);
    const auto t0 = Clock::now();
    const Features f0 = ViewFeatures(sample.view0, sample.id);
    const Features f1 = ViewFeatures(sample.view1, sample.id);
    const auto t1 = Clock::now();
    r.keypoints0 = static_cast<int>(f0.size()), r.keypoints1 = static_cast<int>(f1.size());
    const auto matches = Match(f0, f1, sample);
    const auto t2 = Clock::now();
    r.matches = static_cast<int>(matches.size());
    const PoseEstimate e = Recover(f0, f1, matches, sample, seed, &r.metric_translation);
    const auto t3 = Clock::now();
    r.detect_ms = Ms(t0, t1), r.match_ms = Ms(t1, t2), r.recover_ms = Ms(t2, t3);
    r.inliers = e.inliers;
    if (e.ok) {
      r.pose = e.pose;
    } else {
      r.failed = true;
      r.failure = "too few matches or degenerate (" + std::to_string(matches.size()) + " matches)";
    }
    if (trace)
      trace->keypoints0 = features::ToPoints(f0), trace->keypoints1 = features::ToPoints(f1);
    return r;
  }

 private:
  // The view's own features (data.name features), else the detector's on its image.
  Features ViewFeatures(const PairView& view, const std::string& id) const {
    if (view.keypoints.defined() || !detector_) return GivenFeatures(view, id);
    return detector_->DetectOne(ViewImage(view));
  }

  // Mutual NN; for the object task only view-0 keypoints inside the box take part.
  std::vector<std::pair<int, int>> Match(const Features& f0, const Features& f1,
                                         const PairSample& sample) const {
    auto matches = MutualNearestNeighbours(f0.descriptors, f1.descriptors, options_.ratio);
    if (!sample.bbox0) return matches;
    const auto k = f0.keypoints.contiguous();
    const Eigen::Vector4d& b = *sample.bbox0;
    std::vector<std::pair<int, int>> inside;
    for (const auto& m : matches) {
      const float x = k[m.first][0].item<float>(), y = k[m.first][1].item<float>();
      if (x >= b[0] && x <= b[2] && y >= b[1] && y <= b[3]) inside.push_back(m);
    }
    return inside;
  }

  PoseEstimate Recover(const Features& f0, const Features& f1,
                       const std::vector<std::pair<int, int>>& matches, const PairSample& sample,
                       uint64_t seed, bool* metric) const {
    const auto k0 = f0.keypoints.to(torch::kFloat64).contiguous();
    const auto k1 = f1.keypoints.to(torch::kFloat64).contiguous();
    std::vector<Eigen::Vector2d> p0, p1;
    for (const auto& [i, j] : matches) {
      p0.emplace_back(k0[i][0].item<double>(), k0[i][1].item<double>());
      p1.emplace_back(k1[j][0].item<double>(), k1[j][1].item<double>());
    }
    const bool depth = options_.depth_procrustes && sample.bbox0 && !sample.view0.depth.empty() &&
                       !sample.view1.depth.empty();
    *metric = depth;
    if (!depth) {
      EssentialOptions o = options_.essential;
      o.seed = seed;
      return EstimateEssentialPose(p0, p1, sample.view0.camera.K, sample.view1.camera.K, o);
    }
    std::vector<Eigen::Vector3d> X0, X1;
    for (size_t m = 0; m < p0.size(); ++m) {
      Eigen::Vector3d a, b;
      if (Backproject(sample.view0.depth, sample.view0.camera.K, p0[m], &a) &&
          Backproject(sample.view1.depth, sample.view1.camera.K, p1[m], &b)) {
        X0.push_back(a), X1.push_back(b);
      }
    }
    ProcrustesOptions o = options_.procrustes;
    o.seed = seed;
    return EstimateProcrustesPose(X0, X1, o);
  }

  std::string name_;
  std::shared_ptr<const Detector> detector_;
  MatcherOptions options_;
};

// Runs one method on one pair, turning an exception into a failed record.
PairResult RunSafely(Method& method, const PairSample& sample, uint64_t seed, MethodTrace* trace) {
  try {
    return method.Run(sample, seed, trace);
  } catch (const std::exception& e) {
    PairResult r = NewResult(method.name(), sample);
    r.failed = true;
    r.failure = e.what();
    r.metric_translation = !method.is_baseline();
    spdlog::debug("{} on {}: {}", method.name(), sample.id, r.failure);
    return r;
  }
}

}  // namespace

cv::Mat ViewImage(const PairView& view) {
  if (!view.image.empty()) return view.image;
  SRPOSE_CHECK(!view.image_path.empty(), "pair view has neither an image nor an image path");
  return ReadImage(view.image_path);
}

std::unique_ptr<Method> MakeSrposeMethod(std::shared_ptr<const PoseEstimator> estimator) {
  return std::make_unique<SrposeMethod>(std::move(estimator));
}

std::unique_ptr<Method> MakeRegressorMethod(SRPose model, Precision precision) {
  return std::make_unique<RegressorMethod>(std::move(model), precision);
}

std::unique_ptr<Method> MakeMatcherMethod(const std::string& name,
                                          std::shared_ptr<const Detector> detector,
                                          const MatcherOptions& options) {
  return std::make_unique<MatcherMethod>(name, std::move(detector), options);
}

geometry::ErrorPath PathFor(const Method& method, const EvalOptions& options) {
  if (!options.error_path.empty()) return geometry::ParseErrorPath(options.error_path);
  return method.is_baseline() ? geometry::ErrorPath::kNumpy : geometry::ErrorPath::kLightning;
}

std::vector<PairResult> Evaluate(const PairDataset& dataset,
                                 const std::vector<std::unique_ptr<Method>>& methods,
                                 const EvalSettings& settings) {
  const EvalOptions& o = settings.options;
  size_t n = dataset.Size();
  if (o.limit > 0) n = std::min<size_t>(n, o.limit);
  SRPOSE_CHECK(n > 0, "eval: the ", o.split, " split has no pairs");
  SRPOSE_CHECK(!methods.empty(), "eval: no methods");
  if (o.warmup > 0) {
    const PairSample first = dataset.Get(0);
    for (const auto& m : methods) {
      for (int w = 0; w < o.warmup; ++w) RunSafely(*m, first, o.seed, nullptr);
    }
  }
  std::vector<PairResult> results;
  ProgressBar bar("eval", static_cast<int64_t>(n), "pairs", settings.progress);
  for (size_t i = 0; i < n; ++i) {
    const PairSample sample = dataset.Get(i);
    const bool picture = static_cast<int>(i) < o.qualitative;
    std::vector<std::pair<PairResult, MethodTrace>> pair_results;
    for (const auto& m : methods) {
      MethodTrace trace;
      PairResult r = RunSafely(*m, sample, o.seed * 1000003 + i, picture ? &trace : nullptr);
      ScorePair(sample, settings.benchmark, PathFor(*m, o), m->is_baseline(), &r);
      pair_results.emplace_back(r, std::move(trace));
      results.push_back(r);
    }
    if (picture) WriteQualitative(settings.out_dir, i, sample, pair_results);
    bar.Update(1, sample.id);
  }
  bar.Finish();
  return results;
}

}  // namespace srpose::eval
