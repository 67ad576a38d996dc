// srpose bench: timings of the regressor forward, a reference sgemm, the training step and
// the detectors / whole-pair pipelines (docs/PERFORMANCE.md). One JSON object with --json,
// a readable table otherwise.
#include "srpose/model/bench.h"

#include <torch/torch.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <iostream>
#include <nlohmann/json.hpp>
#include <opencv2/calib3d.hpp>
#include <opencv2/features2d.hpp>
#include <opencv2/imgproc.hpp>
#include <tuple>

#include "datasets/pair.h"
#include "srpose/cli/app_config.h"
#include "srpose/cli/args.h"
#include "srpose/cli/commands.h"
#include "srpose/core/error.h"
#include "srpose/core/runtime.h"
#include "srpose/features/aliked.h"
#include "srpose/features/detector.h"
#include "srpose/features/disk.h"
#include "srpose/features/superpoint.h"

namespace srpose::cli {
namespace {

constexpr const char* kWhat =
    "regressor, sgemm, train-step, superpoint, sift, disk, aliked, pair, ransac, render";

// A textured 640 x 480 8-bit image (blurred noise) and a view of it through a small
// homography, so that detectors find keypoints and matching finds inliers.
std::pair<cv::Mat, cv::Mat> SyntheticPair(uint64_t seed) {
  cv::RNG rng(seed);
  cv::Mat noise(480, 640, CV_8UC1), image0, image1;
  rng.fill(noise, cv::RNG::UNIFORM, 0, 256);
  cv::GaussianBlur(noise, image0, cv::Size(0, 0), 2.0);
  cv::normalize(image0, image0, 0, 255, cv::NORM_MINMAX);
  const cv::Matx33d H(0.98, 0.03, 8.0, -0.02, 0.99, 5.0, 2e-5, -1e-5, 1.0);
  cv::warpPerspective(image0, image1, H, image0.size(), cv::INTER_LINEAR, cv::BORDER_REFLECT);
  return {image0, image1};
}

// SuperPoint weights of the SPEC shapes, random (timing only), unless --checkpoint is given.
TensorMap SuperPointWeights(const std::string& checkpoint) {
  if (!checkpoint.empty()) return LoadExtractorWeights(checkpoint);
  const std::vector<std::tuple<const char*, int64_t, int64_t, int64_t>> convs = {
      {"conv1a", 1, 64, 3},    {"conv1b", 64, 64, 3},   {"conv2a", 64, 64, 3},
      {"conv2b", 64, 64, 3},   {"conv3a", 64, 128, 3},  {"conv3b", 128, 128, 3},
      {"conv4a", 128, 128, 3}, {"conv4b", 128, 128, 3}, {"convPa", 128, 256, 3},
      {"convPb", 256, 65, 1},  {"convDa", 128, 256, 3}, {"convDb", 256, 256, 1}};
  torch::manual_seed(0);
  TensorMap w;
  for (const auto& [name, in, out, k] : convs) {
    w[std::string(name) + ".weight"] =
        torch::randn({out, in, k, k}) / std::sqrt(double(in * k * k));
    w[std::string(name) + ".bias"] = torch::zeros({out});
  }
  return w;
}

// A network's freshly initialised (seeded) parameters and buffers by name.
TensorMap StateOf(const torch::nn::Module& net) {
  TensorMap w;
  for (const auto& item : net.named_parameters()) w[item.key()] = item.value().detach();
  for (const auto& item : net.named_buffers()) w[item.key()] = item.value();
  return w;
}

// The detector's weights from --checkpoint, else random ones of its shapes (timing only).
TensorMap DetectorWeights(const DetectorOptions& detector, const std::string& checkpoint) {
  if (!checkpoint.empty() || detector.name == "superpoint") return SuperPointWeights(checkpoint);
  torch::manual_seed(0);
  if (detector.name == "disk") return StateOf(*DiskNet());
  if (detector.name == "aliked") return StateOf(*AlikedNet(detector.aliked_model));
  return {};
}

// Convolution FLOPs of one detection on a 640 x 480 image (0 for SIFT).
double DetectorFlops(const DetectorOptions& detector, int64_t keypoints) {
  if (detector.name == "superpoint") return superpoint::ForwardFlops(640, 480);
  if (detector.name == "disk") return disk::ForwardFlops(640, 480);
  if (detector.name == "aliked") {
    return aliked::ForwardFlops(detector.aliked_model, 640, 480, keypoints);
  }
  return 0;
}

// SIFT on both images, ratio-test matches, essential matrix by RANSAC and the pose.
void RansacPair(const Detector& sift, const cv::Mat& image0, const cv::Mat& image1) {
  const auto f = sift.Detect({image0, image1});
  const auto desc = [](const Features& x) {
    const auto d = x.descriptors.contiguous();
    return cv::Mat(static_cast<int>(d.size(0)), static_cast<int>(d.size(1)), CV_32F,
                   d.data_ptr<float>())
        .clone();
  };
  std::vector<std::vector<cv::DMatch>> knn;
  cv::BFMatcher(cv::NORM_L2).knnMatch(desc(f[0]), desc(f[1]), knn, 2);
  std::vector<cv::Point2f> p0, p1;
  const auto k0 = f[0].keypoints.accessor<float, 2>(), k1 = f[1].keypoints.accessor<float, 2>();
  for (const auto& m : knn) {
    if (m.size() == 2 && m[0].distance < 0.8f * m[1].distance) {
      p0.emplace_back(k0[m[0].queryIdx][0], k0[m[0].queryIdx][1]);
      p1.emplace_back(k1[m[0].trainIdx][0], k1[m[0].trainIdx][1]);
    }
  }
  SRPOSE_CHECK(p0.size() >= 5, "bench ransac: only ", p0.size(), " matches on the synthetic pair");
  const cv::Matx33d K(500, 0, 320, 0, 500, 240, 0, 0, 1);
  cv::Mat inliers, R, t;
  const cv::Mat E = cv::findEssentialMat(p0, p1, K, cv::RANSAC, 0.999, 1.0, inliers);
  if (E.rows == 3) cv::recoverPose(E, p0, p1, K, R, t, inliers);
}

void PrintTable(const nlohmann::json& r) {
  std::printf("%-16s %s\n", "field", "value");
  for (const auto& [key, value] : r.items()) {
    if (key == "runs_ms") continue;
    if (value.is_number_float()) {
      std::printf("%-16s %.3f\n", key.c_str(), value.get<double>());
    } else if (value.is_string()) {
      std::printf("%-16s %s\n", key.c_str(), value.get<std::string>().c_str());
    } else {
      std::printf("%-16s %s\n", key.c_str(), value.dump().c_str());
    }
  }
}

}  // namespace

int RunBench(int argc, char** argv) {
  Args args;
  args.Flag("what", std::string("what to time: ") + kWhat)
      .Flag("keypoints", "keypoints per view / image (default 2048; train-step 1024)")
      .Flag("layers", "model layers (default 6, or the config's model.n_layers)")
      .Flag("batch", "pairs per forward (regressor: 1, train-step: 32)")
      .Flag("size", "sgemm: the matrices are size x size (default 2048)")
      .Flag("threads", "intra-op threads (default: all cores)")
      .Flag("runs", "timed runs (default 5)")
      .Flag("warmup", "untimed runs before them (default 1)")
      .Flag("device", "cpu, cuda or cuda:N")
      .Flag("checkpoint",
            "superpoint / disk / aliked / pair: detector weights from this checkpoint "
            "(default random)")
      .Flag("json", "print one JSON object on stdout", true)
      .Flag("config", "YAML config (section model)")
      .Repeated("set", "key=value config overrides");
  args.Parse(argc, argv, 2);
  const std::string what = args.Require("what");
  AppConfig config = ResolveConfig(args.Get("config"), args.All("set"), nullptr);
  SetThreads(args.GetInt("threads", 0));
  WarnIfReferenceBlas();
  TimingOptions timing;
  timing.device = ParseDevice(args.Get("device", "cpu"));
  timing.runs = args.GetInt("runs", 5);
  timing.warmup = args.GetInt("warmup", 1);
  if (timing.runs < 1) throw UsageError("--runs must be >= 1");
  if (timing.warmup < 0) throw UsageError("--warmup must be >= 0");
  ModelOptions model = config.model;
  if (args.Has("layers")) model.n_layers = args.GetInt("layers", model.n_layers);
  model.Check();
  const int descriptor_dim = model.descriptor_dim > 0 ? model.descriptor_dim : 256;
  const int model_layers = model.n_layers;
  const auto model_options_for = [&](int dim) {
    ModelOptions o = model;
    o.descriptor_dim = dim;
    return o;
  };
  const bool train = what == "train-step";
  const int64_t keypoints = args.GetInt("keypoints", train ? 1024 : 2048);
  const int64_t batch = args.GetInt("batch", train ? 32 : 1);
  if (keypoints < 1 || batch < 1) throw UsageError("--keypoints and --batch must be >= 1");

  BenchResult r;
  nlohmann::json j = {{"what", what}};
  if (train && timing.runs == 5 && !args.Has("runs")) timing.runs = 3;  // ~a minute a step
  if (what == "regressor" || train) {
    r = train ? BenchTrainStep(model, descriptor_dim, batch, keypoints, timing, /*seed=*/0,
                               config.trainer.recompute_layers)
              : BenchRegressor(model, descriptor_dim, batch, keypoints, timing);
    if (train) j["recompute_layers"] = config.trainer.recompute_layers;
    j["keypoints"] = keypoints;
    j["layers"] = model.n_layers;
    j["batch"] = batch;
    j["pairs_per_s"] = r.items_per_s;
  } else if (what == "sgemm") {
    const int64_t size = args.GetInt("size", 2048);
    if (size < 1) throw UsageError("--size must be >= 1");
    r = BenchSgemm(size, timing);
    j["size"] = size;
  } else if (what == "superpoint" || what == "sift" || what == "disk" || what == "aliked" ||
             what == "pair" || what == "ransac") {
    DetectorOptions detector = config.detector;
    detector.name = what == "ransac" ? "sift" : what == "pair" ? "superpoint" : what;
    detector.max_keypoints = static_cast<int>(keypoints);
    detector.device = timing.device.str();
    const auto detect = MakeDetector(detector, DetectorWeights(detector, args.Get("checkpoint")));
    // Named members, not a structured binding: lambdas may not capture those before C++20
    // (clang refuses them).
    const auto images = SyntheticPair(0);
    const cv::Mat& image0 = images.first;
    const cv::Mat& image1 = images.second;
    std::function<void()> fn;
    SRPose model{nullptr};
    if (what == "pair") {
      model = SRPose(model_options_for(detector.DescriptorDim()), detector.DescriptorDim());
      model->eval();
      model->to(timing.device);
    }
    const torch::Tensor K =
        torch::tensor({500.0f, 0.0f, 320.0f, 0.0f, 500.0f, 240.0f, 0.0f, 0.0f, 1.0f})
            .view({1, 3, 3})
            .to(timing.device);
    if (what == "pair") {
      fn = [&] {
        torch::NoGradGuard no_grad;
        const auto f = detect->Detect({image0, image1});
        PoseInput in;
        in.keypoints0 = f[0].keypoints.unsqueeze(0).to(timing.device);
        in.descriptors0 = f[0].descriptors.unsqueeze(0).to(timing.device);
        in.keypoints1 = f[1].keypoints.unsqueeze(0).to(timing.device);
        in.descriptors1 = f[1].descriptors.unsqueeze(0).to(timing.device);
        in.intrinsics0 = K;
        in.intrinsics1 = K;
        model->forward(in);
      };
    } else if (what == "ransac") {
      fn = [&] { RansacPair(*detect, image0, image1); };
    } else {
      fn = [&] { detect->Detect({image0}); };
      r.flops = DetectorFlops(detector, keypoints);
    }
    r.timing = TimeRuns(fn, timing);
    r.items_per_s = 1e3 / r.timing.median_ms;
    r.gflops = r.flops / (r.timing.median_ms * 1e6);
    if (what == "aliked") j["model"] = detector.aliked_model;
    j["keypoints"] = keypoints;
    j["image"] = "640x480";
    if (what == "pair") j["layers"] = model_layers;
  } else if (what == "render") {
    // The built-in renderer: one pair of data.synthetic (task, sizes) per run, new pairs
    // each time, on the calling thread.
    DataOptions data = config.data;
    data.name = "synthetic";
    const auto dataset = MakeDataset(data, "train");
    size_t next = 0;
    r.timing = TimeRuns([&] { dataset->Get(next++ % dataset->Size()); }, timing);
    r.items_per_s = 1e3 / r.timing.median_ms;
    j["task"] = data.synthetic.task;
    j["pairs_per_s"] = r.items_per_s;
  } else {
    throw UsageError("--what " + what + ": expected one of " + kWhat);
  }
  j["device"] = timing.device.str();
  j["threads"] = Threads();
  j["blas"] = BlasLibrary();
  j["runs"] = timing.runs;
  j["median_ms"] = r.timing.median_ms;
  j["min_ms"] = r.timing.min_ms;
  j["max_ms"] = r.timing.max_ms;
  j["runs_ms"] = r.timing.ms;
  j["cpu_median_ms"] = r.timing.cpu_median_ms;
  j["gflop"] = r.flops / 1e9;
  j["gflops"] = r.gflops;
  j["peak_rss_mb"] = r.timing.peak_rss_mb;
  j["peak_delta_mb"] = r.timing.peak_delta_mb;
  j["peak_reset"] = r.timing.peak_reset;
  if (args.Has("json")) {
    std::cout << j.dump() << std::endl;
  } else {
    PrintTable(j);
  }
  return 0;
}

}  // namespace srpose::cli
